"""leaderboard.md's RL training section is read from the agents' own seed folders: budgets, caps, seeds,
selection scores and training times as train_info.json and config.yaml record them."""
import json
import shutil

from smc_gym.leaderboard import agents_card
from smc_gym.policies import agents as deploy
from smc_gym.rl.config import load_agent_config
from smc_gym.tracks import trained_cap


def _agent(tmp_path, name, seeds, budget=None, score=None):
    src = next(p for p in sorted((deploy.AGENTS_DIR / "sac").glob("seed-*")))
    for k in seeds:
        dst = tmp_path / name / f"seed-{k}"
        shutil.copytree(src, dst)
        info = json.loads((dst / "train_info.json").read_text())
        if budget is not None:
            info["control_periods_trained"] = budget[k]
        info["best_score"] = score[k] if score else info["best_score"]
        info["wall_time_s"], info["eval_time_s"] = 100.0 + k, 40.0
        (dst / "train_info.json").write_text(json.dumps(info))
    return tmp_path / name


def test_the_section_reads_every_seed_folder(tmp_path):
    a = _agent(tmp_path, "a", (0, 1), budget={0: 40_000, 1: 40_000}, score={0: 2.5, 1: 1.25})
    b = _agent(tmp_path, "b", (3,), budget={3: 80_000})
    rows = {r["agent"]: r for r in agents_card.agent_rows({str(a): (0, 1), str(b): (3,)})}
    ra = rows[str(a)]
    assert ra["budget"] == [40_000] and ra["seeds"] == [0, 1] and ra["scores"] == [2.5, 1.25]
    assert ra["train_s"] == [60.0, 61.0]  # wall time minus the validation evaluations
    cfg = load_agent_config(a / "seed-0" / "config.yaml")
    assert ra["decisions"] == [40_000 // cfg.action_repeat] and ra["action_repeat"] == cfg.action_repeat
    assert ra["cap"] == [trained_cap(str(a), 0)[0]]
    text = "\n".join(agents_card.agents_section({str(a): (0, 1), str(b): (3,)}))
    assert text.startswith(agents_card.AGENTS_HEADING)
    assert "different training budgets, the same cap, different numbers of seeds" in text
    assert "| 40,000 |" in text and "| 80,000 |" in text and "| 2.5, 1.25 |" in text
    same = "\n".join(agents_card.agents_section({str(a): (0, 1)}))
    assert "the same training budget, the same cap, 2 seeds each" in same


def test_an_agent_without_its_training_record_is_left_out(tmp_path):
    a = _agent(tmp_path, "a", (0,))
    (a / "seed-0" / "train_info.json").unlink()
    assert agents_card.agent_rows({str(a): (0,)}) == [] and agents_card.agents_section({str(a): (0,)}) == []
