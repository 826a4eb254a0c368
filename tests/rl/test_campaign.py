"""The RL campaign: a tiny campaign end to end (train episodes only in training, validation only in
selection), resume-skip by config hash, stale pieces retrained, the declared budgets, bad input."""
import json
from pathlib import Path

import pytest
import yaml

import smc_gym  # noqa: F401
from smc_gym.protocol import Protocol
from smc_gym.rl import campaign as campaign_mod
from smc_gym.rl import train as train_mod
from smc_gym.rl.campaign import load_campaign, main

TINY_SAC = {"algo": "sac", "scenario": "case1", "train_split": "train", "eval_split": "validation",
            "track": "cap-200", "beta": 1.0, "train_horizon": 0.1, "n_timesteps": 200, "eval_freq": 100,
            "eval_horizon": 0.02, "policy_kwargs": {"net_arch": [8, 8], "activation_fn": "relu"},
            "hyperparams": {"learning_starts": 50, "batch_size": 16, "buffer_size": 500}}


def _campaign(tmp_path: Path, agent=None, **changes) -> Path:
    (tmp_path / "sac-tiny.yaml").write_text(yaml.safe_dump(agent or TINY_SAC))
    data = {"track": "cap-200", "budget": 200, "seeds": [0, 1],
            "search": {"trials": 2, "control_periods": 100, "evaluations": 1},
            "agents": ["sac-tiny.yaml"], "out": "staging", **changes}
    path = tmp_path / "campaign.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _states(text: str) -> list[str]:
    """The campaign's own lines (train's "wrote ..." lines aside)."""
    return [ln for ln in text.splitlines() if ln.split(" ", 1)[0] in ("done", "stale", "missing", "trained")]


@pytest.fixture
def splits_used(monkeypatch):
    """The splits training and selection ask the protocol for: sample() (training) and episodes()."""
    used = {"sample": [], "episodes": [], "drawn": []}
    sample, episodes = Protocol.sample, Protocol.episodes

    def spy_sample(self, split, n, rng):
        used["sample"].append(split)
        out = sample(self, split, n, rng)
        used["drawn"] += [e.split for e in out]
        return out

    def spy_episodes(self, split):
        used["episodes"].append(split)
        return episodes(self, split)

    monkeypatch.setattr(Protocol, "sample", spy_sample)
    monkeypatch.setattr(Protocol, "episodes", spy_episodes)
    return used


@pytest.mark.slow
def test_a_tiny_campaign_trains_missing_pieces_skips_done_ones_and_retrains_stale_ones(
        tmp_path, monkeypatch, capsys, splits_used):
    monkeypatch.chdir(tmp_path)
    path = _campaign(tmp_path)
    assert main(["--campaign", str(path), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["missing sac seed 0", "missing sac seed 1"]
    assert not (tmp_path / "staging").exists()

    assert main(["--campaign", str(path), "--max-pieces", "1"]) == 0
    out = _states(capsys.readouterr().out)
    assert main(["--campaign", str(path), "--install"]) == 2  # seed 1 is missing: nothing installed
    assert "agent sac: seeds 1 (missing) not trained" in capsys.readouterr().err
    assert not (tmp_path / "sac").exists() and (tmp_path / "staging" / "sac" / "seed-0").is_dir()
    assert out[0].startswith("trained sac seed 0: python -m smc_gym.train --algo sac --config ")
    assert out[1].startswith("missing sac seed 1:")
    piece = tmp_path / "staging" / "sac" / "seed-0"
    info = json.loads((piece / "train_info.json").read_text())
    assert info["train_split"] == "train" and info["eval_split"] == "validation" and info["track"] == "cap-200"
    assert info["tau_max_Nm"] == 200.0 and len(info["config_sha256"]) == 64
    assert set(info["best_eval"]) >= {"validation/rmse_mean", "validation/failed"}
    command = out[0].split(": ", 1)[1]
    assert " --out staging/sac " in command  # runnable as printed
    assert (piece / "command.txt").read_text().strip() == command.replace("--out staging/sac", "--out DIR")
    assert not (tmp_path / "staging" / "sac" / "seed-1").exists()
    from smc_gym.tracks import trained_cap

    assert trained_cap(str(tmp_path / "staging" / "sac"), 0) == (200.0, 200.0, False)  # the track's limit
    # training drew train episodes only; selection ran the validation split only; the test split never
    assert splits_used["sample"] and set(splits_used["sample"]) == {"train"} == set(splits_used["drawn"])
    assert set(splits_used["episodes"]) == {"validation"}

    before = {p.name: p.read_bytes() for p in piece.iterdir() if p.is_file()}
    assert main(["--campaign", str(path)]) == 0
    out = _states(capsys.readouterr().out)
    assert out[0].startswith("done sac seed 0:") and out[1].startswith("trained sac seed 1:")
    assert {p.name: p.read_bytes() for p in piece.iterdir() if p.is_file()} == before  # skipped, untouched

    def no_training(argv):
        raise AssertionError(f"trained {argv}")

    monkeypatch.setattr(train_mod, "run", no_training)
    assert main(["--campaign", str(path)]) == 0
    assert [ln.split(":")[0] for ln in capsys.readouterr().out.splitlines()] == ["done sac seed 0", "done sac seed 1"]

    # --install: the agent folder next to the staging folder, every seed byte for byte, the default seed
    # the best validation score; the staged pieces are gone and the installed ones count as done
    staged = {k: {p.name: p.read_bytes() for p in (tmp_path / "staging" / "sac" / f"seed-{k}").iterdir()} for k in (0, 1)}
    scores = {k: json.loads(staged[k]["train_info.json"])["best_score"] for k in (0, 1)}
    (tmp_path / "sac").mkdir()
    (tmp_path / "sac" / "seed-7").mkdir()  # an earlier agent folder: replaced whole
    assert main(["--campaign", str(path), "--install"]) == 0
    line = capsys.readouterr().out.strip()
    best = min(scores, key=lambda k: (scores[k], k))
    assert line.startswith(f"installed sac: seeds 0, 1 -> sac (default seed {best}:")
    assert sorted(p.name for p in (tmp_path / "sac").iterdir()) == ["default_seed.txt", "seed-0", "seed-1"]
    assert (tmp_path / "sac" / "default_seed.txt").read_text() == f"{best}\n"
    for k in (0, 1):
        assert {p.name: p.read_bytes() for p in (tmp_path / "sac" / f"seed-{k}").iterdir()} == staged[k]
    assert not (tmp_path / "staging").exists()
    assert main(["--campaign", str(path)]) == 0
    assert [ln.split(":")[0] for ln in capsys.readouterr().out.splitlines()] == ["done sac seed 0", "done sac seed 1"]
    piece = tmp_path / "sac" / "seed-0"

    changed = {**TINY_SAC, "hyperparams": {**TINY_SAC["hyperparams"], "learning_rate": 1e-3}}
    path = _campaign(tmp_path, changed)
    assert main(["--campaign", str(path), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["stale sac seed 0", "stale sac seed 1"]
    assert all(ln.endswith("--force") for ln in lines)


@pytest.mark.parametrize("change,match", [
    ({"budget": 400}, "n_timesteps=200: the campaign needs 400"),
    ({"track": "paper-1000"}, "track='cap-200': the campaign needs 'paper-1000'"),
    ({"seeds": [0, 0]}, "seeds=\\[0, 0\\]"),
    ({"search": {"trials": 2}}, "search: expected the keys"),
    ({"track": "nope"}, "track='nope'"),
])
def test_a_campaign_that_does_not_match_its_configs_exits_2(tmp_path, monkeypatch, capsys, change, match):
    monkeypatch.chdir(tmp_path)
    assert main(["--campaign", str(_campaign(tmp_path, **change)), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1
    assert __import__("re").search(match, err), err


def test_an_agent_config_off_the_protocol_exits_2(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = _campaign(tmp_path, {**TINY_SAC, "eval_split": None})
    assert main(["--campaign", str(path), "--dry-run"]) == 2
    assert "eval_split=None: the campaign needs 'validation'" in capsys.readouterr().err


@pytest.mark.parametrize("args,match", [(["--agents", "ppo"], "--agents 'ppo': not in the campaign"),
                                        (["--seeds", "7"], "--seeds 7: not in the campaign"),
                                        (["--max-pieces", "0"], "--max-pieces 0")])
def test_bad_selection_exits_2(tmp_path, monkeypatch, capsys, args, match):
    monkeypatch.chdir(tmp_path)
    assert main(["--campaign", str(_campaign(tmp_path)), *args]) == 2
    assert match in capsys.readouterr().err


def test_the_shipped_campaign_lists_every_piece_with_its_command(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # the staging folder is relative to the current folder: nothing there
    campaign = load_campaign()
    pieces = campaign_mod.pieces(campaign)
    assert len(pieces) == 4 * len(campaign.seeds) >= 20
    assert [p.seed for p in pieces[:4]] == [campaign.seeds[0]] * 4  # seed-major
    assert {p.state for p in pieces} == {"missing"}
    rsac = next(p for p in pieces if p.agent == "residual-sac" and p.seed == 3)
    assert rsac.command == ("python -m smc_gym.train --algo sac --residual proposed --seed 3 "
                            "--out agents/protocol/residual-sac --no-progress")


def test_every_algorithm_searches_at_the_one_search_budget(capsys):
    assert main(["--search-commands"]) == 0
    lines = capsys.readouterr().out.splitlines()
    s = load_campaign().search
    budget = f"--trials {s['trials']} --timesteps {s['control_periods']} --evaluations {s['evaluations']} --seed 0"
    assert len(lines) == 4 and all(budget in ln for ln in lines), lines
    assert lines[3] == ("python -m smc_gym.tune_agent --algo sac --config residual-sac " + budget
                        + " --out agents/protocol/search/residual-sac")


@pytest.mark.slow
def test_selection_keeps_the_checkpoint_with_the_fewest_failed_episodes(tmp_path, monkeypatch):
    """Checkpoints that all fail some validation episode (score inf each) are told apart by how many
    failed, then by their RMSE over their own steps: the first one is not kept by default."""
    from smc_gym.rl import callbacks

    script = iter([(13, 1412.0), (3, 60.0), (5, 10.0), (4, 30.0)])  # (failed episodes, rmse_mean) per evaluation

    def scripted(policy_for, batches):
        failed, rmse = next(script)
        return {"rmse_q1": rmse, "rmse_q2": rmse, "rmse_mean": rmse, "aae_q1": rmse, "aae_q2": rmse,
                "return": -rmse, "episodes": 36, "failed": failed}

    monkeypatch.setattr(callbacks, "run_split", scripted)
    cfg = tmp_path / "sac-tiny.yaml"
    cfg.write_text(yaml.safe_dump({**TINY_SAC, "n_timesteps": 400}))
    train_mod.run(["--algo", "sac", "--config", str(cfg), "--seed", "0", "--out", str(tmp_path / "a"), "--no-progress"])
    info = json.loads((tmp_path / "a" / "seed-0" / "train_info.json").read_text())
    assert info["best_timesteps"] == 200 and info["best_eval"]["validation/failed"] == 3
    assert info["best_score"] == float("inf")  # its score stays inf: it failed episodes


@pytest.mark.slow
def test_a_piece_another_process_finished_meanwhile_is_not_trained_again(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = _campaign(tmp_path)
    real, calls = train_mod.run, []

    def train_and_meanwhile_the_other(argv):  # while seed 0 trains, another process trains seed 1
        calls.append(argv[argv.index("--seed") + 1])
        if len(calls) == 1:
            real([*argv[:argv.index("--seed")], "--seed", "1", *argv[argv.index("--seed") + 2:]])
        return real(argv)

    monkeypatch.setattr(train_mod, "run", train_and_meanwhile_the_other)
    assert main(["--campaign", str(path)]) == 0
    assert calls == ["0"]
    assert [ln.split(":")[0] for ln in _states(capsys.readouterr().out)] == ["trained sac seed 0", "done sac seed 1"]
