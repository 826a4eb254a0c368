"""``python -m smc_gym.rl.export``: an SB3 run folder (the pre-seed layout) becomes a seed folder whose deploy
files equal the shipped ones; the conversion runs no code from the folder; bad input exits 2 with one line."""
import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file

from smc_gym.policies.agents import AGENTS_DIR, seed_dir
from smc_gym.provenance import retarget_command as portable_command
from smc_gym.rl.export import RUN_FILES, main


def _run_folder(tmp_path: Path, agent: str) -> Path:
    """agents/<agent>/seed-0 as the old training CLI wrote it (no deploy files)."""
    src = tmp_path / f"{agent}-run"
    src.mkdir()
    for f in RUN_FILES:
        shutil.copy(seed_dir(AGENTS_DIR / agent, 0) / f, src / f)
    (src / "command.txt").write_text(f"python -m smc_gym.train --algo sac --seed 0 --out /somewhere/{agent}-run\n")
    return src


@pytest.mark.parametrize("agent", ["ppo", "sac", "residual-sac"])
def test_export_reproduces_the_shipped_deploy_files(tmp_path, capsys, agent):
    src = _run_folder(tmp_path, agent)
    dest = tmp_path / "agents" / agent
    assert main([str(src), str(dest)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {seed_dir(dest, 0)}"
    new, old = seed_dir(dest, 0), seed_dir(AGENTS_DIR / agent, 0)
    card, shipped = (json.loads((d / "agent.json").read_text()) for d in (new, old))
    if "tau_max" not in shipped["agent"]:  # a card written before the training limit was recorded
        from smc_gym.tracks import trained_cap

        assert card["agent"].pop("tau_max") == trained_cap(str(AGENTS_DIR / agent), 0)[1]  # the limit it trained at
    assert card == shipped
    assert json.loads((new / "normalization.json").read_text()) == json.loads((old / "normalization.json").read_text())
    a, b = load_file(str(new / "actor.safetensors")), load_file(str(old / "actor.safetensors"))
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert (dest / "default_seed.txt").read_text() == "0\n"
    assert "/somewhere" not in (new / "command.txt").read_text()
    assert sorted(p.name for p in dest.iterdir()) == ["default_seed.txt", "seed-0"]  # no staging left
    # a second import of the same seed needs --force
    assert main([str(src), str(dest)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert main([str(src), str(dest), "--force", "--seed", "3"]) == 0
    assert json.loads((seed_dir(dest, 3) / "agent.json").read_text())["agent"]["train_seed"] == 3


class _Payload:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _one_line_error(capsys, match):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and match in err, err


def test_malicious_vecnormalize_is_refused_without_running(tmp_path, capsys):
    src = _run_folder(tmp_path, "sac")
    marker = tmp_path / "pwned"
    (src / "vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    assert main([str(src), str(tmp_path / "agents" / "sac")]) == 2
    _one_line_error(capsys, "refusing global")
    assert not marker.exists() and not (tmp_path / "agents" / "sac" / "seed-0").exists()


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")  # torch's note on the hostile file
def test_malicious_policy_pth_is_refused_without_running(tmp_path, capsys):
    import zipfile

    src = _run_folder(tmp_path, "sac")
    marker = tmp_path / "pwned"
    with zipfile.ZipFile(src / "model.zip", "w") as zf:
        zf.writestr("policy.pth", pickle.dumps(_Payload(marker)))
    assert main([str(src), str(tmp_path / "out")]) == 2
    _one_line_error(capsys, "not a readable SB3 model")
    assert not marker.exists()


@pytest.mark.parametrize("damage,match", [
    (lambda s: shutil.copy(seed_dir(AGENTS_DIR / "ppo", 0) / "model.zip", s), "not a sac MlpPolicy"),
    (lambda s: (s / "model.zip").write_bytes((s / "model.zip").read_bytes()[:1000]), "not a readable SB3 model"),
    (lambda s: (s / "vecnormalize.pkl").write_bytes((s / "vecnormalize.pkl").read_bytes()[:100]),
     "not a readable VecNormalize file"),
    (lambda s: (s / "config.yaml").unlink(), "not a training run folder"),
])
def test_broken_run_folder_exits_2(tmp_path, capsys, damage, match):
    src = _run_folder(tmp_path, "sac")
    damage(src)
    assert main([str(src), str(tmp_path / "out")]) == 2
    _one_line_error(capsys, match)
    assert not (tmp_path / "out" / "seed-0").exists()


def test_portable_command():
    cmd = "python -m smc_gym.train --algo sac --seed 2 --out /work/runs/sac-seed2 --no-progress"
    assert portable_command(cmd, Path("agents/sac")) == \
        "python -m smc_gym.train --algo sac --seed 2 --out agents/sac --no-progress"
    assert portable_command(cmd, Path("/abs/agents/sac")) == "python -m smc_gym.train --algo sac --seed 2 --no-progress"
