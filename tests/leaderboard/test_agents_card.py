"""leaderboard.md's RL training section is read from the agents' own seed folders: budgets, caps, seeds,
selection scores and training times as train_info.json and config.yaml record them."""
import json
import math
import shutil

import pytest

from smc_gym.leaderboard import agents_card
from smc_gym.policies import agents as deploy
from smc_gym.rl.config import load_agent_config
from smc_gym.tracks import trained_cap


def _agent(tmp_path, name, seeds, budget=None, score=None, failed=None):
    src = next(p for p in sorted((deploy.AGENTS_DIR / "sac").glob("seed-*")))
    for k in seeds:
        dst = tmp_path / name / f"seed-{k}"
        shutil.copytree(src, dst)
        info = json.loads((dst / "train_info.json").read_text())
        if budget is not None:
            info["control_periods_trained"] = budget[k]
        info["best_score"] = score[k] if score else info["best_score"]
        split = info["eval_split"]
        info["best_eval"][f"{split}/failed"] = (failed or {}).get(k, 0)
        info["best_eval"][f"{split}/rmse_mean"] = 7.5 + k
        info["wall_time_s"], info["eval_time_s"] = 100.0 + k, 40.0
        (dst / "train_info.json").write_text(json.dumps(info))
    return tmp_path / name


def test_the_section_reads_every_seed_folder(tmp_path):
    a = _agent(tmp_path, "a", (0, 1), budget={0: 40_000, 1: 40_000}, score={0: 2.5, 1: 1.25})
    b = _agent(tmp_path, "b", (3,), budget={3: 80_000}, score={3: float("inf")}, failed={3: 2})
    rows = {r["agent"]: r for r in agents_card.agent_rows({str(a): (0, 1), str(b): (3,)})}
    ra = rows[str(a)]
    assert ra["budget"] == [40_000] and ra["seeds"] == [0, 1] and ra["scores"] == [(2.5, 0), (1.25, 0)]
    # a checkpoint with failed validation episodes: its RMSE over their own steps and the count, not inf
    assert rows[str(b)]["scores"] == [(10.5, 2)]
    assert ra["train_s"] == [60.0, 61.0]  # wall time minus the validation evaluations
    cfg = load_agent_config(a / "seed-0" / "config.yaml")
    assert ra["decisions"] == [40_000 // cfg.action_repeat] and ra["action_repeat"] == cfg.action_repeat
    assert ra["cap"] == [trained_cap(str(a), 0)[0]]
    text = "\n".join(agents_card.agents_section({str(a): (0, 1), str(b): (3,)}))
    assert text.startswith(agents_card.AGENTS_HEADING)
    assert "different training budgets, the same cap, different numbers of seeds" in text
    assert "| 40,000 |" in text and "| 80,000 |" in text and "| 2.5, 1.25 |" in text and "| 10.5 (2 failed) |" in text
    same = "\n".join(agents_card.agents_section({str(a): (0, 1)}))
    assert "the same training budget, the same cap, 2 seeds each" in same


def test_an_agent_without_its_training_record_is_left_out(tmp_path):
    a = _agent(tmp_path, "a", (0,))
    (a / "seed-0" / "train_info.json").unlink()
    assert agents_card.agent_rows({str(a): (0,)}) == [] and agents_card.agents_section({str(a): (0,)}) == []


def _rows(policy, track, test, val, ended=0, train_seeds=(0,)):
    """results.csv rows of ``policy`` on the test and validation splits: 4 episodes per training seed, both
    joints at RMSE ``test`` / ``val``; ``ended`` test episodes of the first seed ended by a limit."""
    out = []
    for ts in train_seeds:
        for split, v in (("test", test), ("validation", val)):
            for ep in range(4):
                for joint in (1, 2):
                    out.append({"scenario": split, "controller": policy, "track": track, "seed": str(ep),
                                "train_seed": str(ts), "joint": str(joint), "family": "sine",
                                "terminated": "1" if split == "test" and ts == train_seeds[0] and ep < ended else "0",
                                **{c: str(v) for c in ("rmse_deg", "rmse_transient_deg", "rmse_steady_deg")}})
    return out


def test_the_verdict_reads_each_agent_under_its_training_track():
    rows = [{"agent": "res", "track": "cap-200", "residual": "base"},
            {"agent": "pure", "track": "cap-200", "residual": None},
            {"agent": "old", "track": "", "residual": None}]
    results = [*_rows("res", "cap-200", 2.0, 2.5, train_seeds=(0, 1)), *_rows("base", "cap-200", 2.5, 2.6),
               *_rows("res", "", 1.0, 1.0), *_rows("pure", "cap-200", 30.0, 15.0, ended=1),
               *_rows("old", "", 4.0, 5.0)]
    verdict = agents_card.test_verdict(rows, results)
    v = {x["agent"]: x for x in verdict}
    assert (v["res"]["test"], v["res"]["validation"], v["res"]["ratio"]) == pytest.approx((2.0, 2.5, 0.8))
    assert (v["res"]["ended"], v["res"]["episodes"], v["res"]["base"]) == (0, 8, "base")  # 2 seeds x 4 episodes
    assert (v["res"]["base_test"], v["res"]["vs_base"]) == pytest.approx((2.5, 0.8))  # the base under cap-200
    assert (v["pure"]["ratio"], v["pure"]["ended"], v["pure"]["base"]) == (2.0, 1, None)
    assert math.isnan(v["pure"]["vs_base"])
    assert (v["old"]["track"], v["old"]["test"], v["old"]["ratio"]) == ("", 4.0, 0.8)  # the main run's rows
    text = "\n".join(agents_card._verdict_lines(rows, results))
    assert "| res | track cap-200 | 2.0000 | 2.5000 | 0.80 | 0/8 | base: 2.5000 | 0.80 |" in text
    assert "| pure | track cap-200 | 30.0000 | 15.0000 | 2.00 | 1/4 |  |  |" in text
    assert "| old | the scenarios' limits | 4.0000 | 5.0000 | 0.80 | 0/4 |  |  |" in text
    summary = agents_card._summary(verdict)
    assert summary.startswith(agents_card.VERDICT_START) and summary in text
    assert "ended by a limit for res, old (2 of 3)" in summary and "at most 1.5 for res, old (2 of 3)" in summary
    assert summary.endswith("better than its base under the same limit: res (0.80).")
