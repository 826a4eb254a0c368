"""The agent folder's seed folders: one seed trained into a temporary folder with every file of
:data:`OUTPUT_FILES`, then installed as ``<out>/seed-<k>`` in one step (:class:`smc_gym.output.OutputSet`);
the tasks :func:`smc_gym.parallel.run_tasks` runs per seed. The CLI is :mod:`smc_gym.rl.train`.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import traceback
from pathlib import Path
from typing import Any

import yaml

from ..output import OutputError, OutputSet, check_out_dir
from ..parallel import WorkerDied
from .config import AgentConfig
from .learner import deterministic_torch, package_versions, train

OUTPUT_FILES = ("agent.json", "actor.safetensors", "model.zip", "config.yaml", "command.txt", "seed.txt",
                "versions.txt", "learning_curve.csv", "learning_curve.png", "train_info.json")


class RunFailed(WorkerDied):
    """A seed of ``--seeds`` failed in its worker; the message is one line naming the seed."""


def check_out(text: str) -> Path:
    """The agent folder named by ``--out``, checked before anything is trained (:func:`smc_gym.output.
    check_out_dir`; not the current, parent or root folder): a one-line OutputError."""
    out = check_out_dir(text, flag="--out")
    if out.name in ("", ".", ".."):
        raise OutputError(f"--out {text!r}: name an agent folder, not the current, parent or root folder")
    return out


def restore_hidden_seeds(out: Path) -> list[str]:
    """Finish installs of the earlier two-rename scheme (``.seed-<k>.old-*/seed-<k>``, the old folder
    hidden before the new one moved in): a hidden folder with no ``seed-<k>`` beside it is put back,
    one beside a ``seed-<k>`` is deleted. Returns one line per folder handled."""
    lines = []
    for hidden in sorted(out.glob(".seed-*.old-*")) if out.is_dir() else []:
        name = hidden.name[1:].split(".old-", 1)[0]
        old = hidden / name
        if old.is_dir() and not old.is_symlink() and not os.path.lexists(out / name):
            os.rename(old, out / name)
            lines.append(f"restored {out / name} from {hidden.name}")
        shutil.rmtree(hidden, ignore_errors=True)
    return lines


def install_seed_files(files: dict[str, bytes], out: Path, seed: int, write_default: bool = True,
                       force: bool = True) -> Path:
    """Install the seed folder ``files`` ({relative name: bytes}) as ``out/seed-<seed>`` in one step (an
    :class:`~smc_gym.output.OutputSet` unit); ``default_seed.txt`` = seed when missing and
    ``write_default``; an existing seed folder is replaced only if ``force``. Returns the seed folder."""
    from ..policies.agents import DEFAULT_SEED_FILE, seed_dir

    target = seed_dir(out, seed)
    with OutputSet(out, tool="train", targets=[f"{target.name}/"], units=[target.name], manifest=False) as o:
        if target.exists() and not force:
            raise OutputError(f"--out {out}: {target.name} exists; pass --force to replace it")
        for rel, data in files.items():
            o.write_bytes(f"{target.name}/{rel}", data)  # names checked: relative, inside the folder
        if write_default and not (out / DEFAULT_SEED_FILE).exists():
            o.write_text(DEFAULT_SEED_FILE, f"{seed}\n")
        o.commit()
    return target


def _read_tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def install_seed(tmp: Path, out: Path, seed: int, write_default: bool = True, force: bool = True) -> Path:
    """Install the finished folder ``tmp`` as ``out/seed-<seed>`` (see :func:`install_seed_files`)."""
    return install_seed_files(_read_tree(tmp), out, seed, write_default, force)


def build_seed(cfg: AgentConfig, workdir: Path, command: str, progress: bool = True, prefix: str = "") -> dict[str, Any]:
    """Train ``cfg`` (its seed, deterministic torch) and write every file of its seed folder into the
    empty folder ``workdir``; returns train_info."""
    with deterministic_torch():
        info = train(cfg, workdir, progress=progress, prefix=prefix)
    (workdir / "config.yaml").write_text(
        f"# resolved config of agent {cfg.name!r}; load with smc_gym.rl.load_agent_config\n"
        + yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    (workdir / "command.txt").write_text(command + "\n")
    (workdir / "seed.txt").write_text(f"{cfg.seed}\n")
    (workdir / "versions.txt").write_text("".join(f"{k}=={v}\n" for k, v in package_versions().items()))
    (workdir / "train_info.json").write_text(json.dumps(info, indent=2) + "\n")
    missing = [f for f in OUTPUT_FILES if not (workdir / f).is_file()]
    if missing:
        raise RuntimeError(f"training finished without {', '.join(missing)}")
    return info


def print_installed(cfg: AgentConfig, target: Path, info: dict[str, Any], prefix: str = "") -> None:
    first = cfg.evaluation_scenarios[0]
    print(f"{prefix}wrote {target}: best {first} mean RMSE {info['best_eval'][first + '/rmse_mean']:.4g} deg at "
          f"{info['best_timesteps']} steps; {info['wall_time_s']} s ({info['steps_per_s']} steps/s)", flush=True)



def seed_task(task: tuple[dict, str, bool, str]) -> dict[str, Any]:
    """Train config ``task[0]`` (AgentConfig.to_dict(), seed included) with command line ``task[1]``,
    progress bar ``task[2]`` and line prefix ``task[3]`` in a temporary folder; returns {"info", "files":
    {relative name: bytes}} (the caller installs the seed folder)."""
    cfg = AgentConfig.from_dict(task[0])
    tmp = Path(tempfile.mkdtemp(prefix=f"smc-gym-seed-{cfg.seed}-"))
    try:
        info = build_seed(cfg, tmp, task[1], progress=task[2], prefix=task[3])
        return {"info": info, "files": _read_tree(tmp)}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def worker_seed_task(task: tuple[dict, str, bool, str]) -> dict[str, Any]:
    """:func:`seed_task` in a worker process or Ray task: a failure is returned as {"error": one line}
    (its traceback printed to this worker's stderr). Module level, so that Ray can import it."""
    try:
        return seed_task(task)
    except Exception as exc:
        traceback.print_exc()
        return {"error": " ".join(f"{type(exc).__name__}: {exc}".split())[:300]}
