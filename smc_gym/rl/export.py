"""``python -m smc_gym.rl.export SRC_DIR DEST_DIR``: an SB3 run folder -> an agent seed folder.

SRC_DIR may also be an rl-zoo3 run (``logs/<algo>/TwoLinkTracking-v0_<n>/``, see :mod:`smc_gym.rl.zoo`):
its final model ``<env>.zip`` (``--best``: ``best_model.zip``), ``<env>/config.yml``, ``<env>/args.yml`` and
``<env>/vecnormalize.pkl`` become the run folder below, then an agent seed folder. The other way,
``python -m smc_gym.rl.export --to-zoo SEED_DIR LOGS`` writes an agent's seed folder (e.g. agents/ppo/seed-0)
as the zoo run ``LOGS/<algo>/TwoLinkTracking-v0_<n>/`` that ``rl_zoo3.enjoy -f LOGS --exp-id n`` loads.

SRC_DIR is a folder in the layout ``python -m smc_gym.train`` wrote before multi-seed agents (model.zip,
vecnormalize.pkl, config.yaml, command.txt, seed.txt, versions.txt, learning_curve.csv/png,
train_info.json); DEST_DIR is the agent folder (e.g. agents/sac): the run becomes DEST_DIR/seed-<k>/
(k = the config's seed, or ``--seed``) with the deploy files of :mod:`smc_gym.policies.agents` added
(agent.json, actor.safetensors, normalization.json) and every SRC file copied beside them (command.txt
with its ``--out`` set to DEST_DIR when that is relative, else dropped: no machine path is kept). DEST_DIR/
default_seed.txt is written when it does not exist yet. When SRC_DIR already is DEST_DIR/seed-<k>, the
deploy files are added in place. An existing other seed folder is replaced only with ``--force``.

The conversion itself runs no code from SRC_DIR either: the actor weights come from model.zip's
policy.pth through ``torch.load(weights_only=True)``, the statistics from vecnormalize.pkl through an
unpickler that builds inert records for the few classes a VecNormalize pickle names (numpy arrays are
rebuilt by numpy; anything else is refused), the architecture from config.yaml (safe YAML).
Bad input: one line on stderr, exit 2, DEST_DIR unchanged.
"""
from __future__ import annotations

import io
import os
import pickle
import shutil
import sys
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..config_io import ConfigError
from ..provenance import retarget_command
from ..policies.agents import DEFAULT_SEED_FILE, DEPLOY_FILES, DeploySpec, ObsNormalizer, seed_dir, write_deploy_files
from .algorithms import actor_from_state_dict

#: the files of a run folder copied into the seed folder (those present)
RUN_FILES = ("model.zip", "vecnormalize.pkl", "config.yaml", "command.txt", "seed.txt", "versions.txt",
             "learning_curve.csv", "learning_curve.png", "train_info.json")


class _Inert:
    """Stands for every class a VecNormalize pickle names: keeps the pickled attributes, runs nothing."""

    def __init__(self, *args: Any, **kwargs: Any):
        pass

    def __setstate__(self, state: Any) -> None:
        if isinstance(state, dict):
            self.__dict__.update(state)


_NUMPY = {("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "_reconstruct"),
          ("numpy._core.multiarray", "scalar"), ("numpy.core.multiarray", "scalar"),
          ("numpy", "ndarray"), ("numpy", "dtype")}
_INERT = {("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"),
          ("stable_baselines3.common.running_mean_std", "RunningMeanStd"),
          ("gymnasium.spaces.box", "Box"), ("numpy.random._pickle", "__generator_ctor"),
          ("numpy.random._pickle", "__bit_generator_ctor"), ("numpy.random._pickle", "__randomstate_ctor"),
          ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"), ("numpy.random._pcg64", "PCG64"),
          ("numpy.random.bit_generator", "SeedSequence"), ("numpy.random._generator", "Generator")}


class _StatsUnpickler(pickle.Unpickler):
    """Unpickler of VecNormalize files that never imports or calls anything outside the allow-lists."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _NUMPY:
            return super().find_class(module, name)
        if (module, name) in _INERT:
            return _Inert
        raise pickle.UnpicklingError(f"refusing global {module}.{name}")


def read_vecnormalize(path: Path) -> ObsNormalizer:
    """The observation statistics of a VecNormalize pickle, without running code from it."""
    try:
        with open(path, "rb") as fh:
            vn = _StatsUnpickler(fh).load()
        return ObsNormalizer(vn.obs_rms.mean, vn.obs_rms.var, vn.clip_obs, vn.epsilon)
    except (OSError, EOFError, pickle.UnpicklingError, AttributeError, TypeError, ValueError, IndexError) as exc:
        raise ConfigError(f"{path}: not a readable VecNormalize file ({str(exc).splitlines()[0][:120]})") from None


def read_policy_state(path: Path) -> dict[str, Any]:
    """policy.pth of an SB3 model.zip, read with ``torch.load(weights_only=True)``."""
    import torch

    try:
        with zipfile.ZipFile(path) as zf:
            data = zf.read("policy.pth")
        return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except (OSError, KeyError, zipfile.BadZipFile, RuntimeError, pickle.UnpicklingError, EOFError, ValueError) as exc:
        raise ConfigError(f"{path}: not a readable SB3 model ({str(exc).splitlines()[0][:120]})") from None


def convert(src: Path, dest: Path, seed: int | None = None, name: str | None = None, force: bool = False,
            best: bool = False) -> Path:
    """Convert run folder ``src`` (or an rl-zoo3 run; ``best``: its best_model.zip) into ``dest/seed-<k>``;
    returns the seed folder. ConfigError on bad input."""
    from .config import AgentConfig
    from .zoo import is_zoo_run
    from ..config_io import load_yaml

    if is_zoo_run(src) or best:
        return _convert_zoo(src, dest, seed, name, force, best)
    if not (src / "config.yaml").is_file() or not (src / "model.zip").is_file():
        raise ConfigError(f"{src}: not a training run folder (needs config.yaml and model.zip) "
                          "nor an rl-zoo3 run (needs TwoLinkTracking-v0/config.yml and a model zip)")
    cfg = AgentConfig.from_dict(load_yaml(src / "config.yaml"), str(src / "config.yaml"))
    if seed is not None:
        cfg = cfg.replace(seed=seed)
    spec = DeploySpec.from_config(cfg, name or dest.name)
    try:
        actor = actor_from_state_dict(cfg.algo, read_policy_state(src / "model.zip"), cfg.policy_kwargs.activation_fn)
    except ValueError as exc:
        raise ConfigError(f"{src / 'model.zip'}: {exc}") from None
    if actor.obs_dim != spec.input_dim:
        raise ConfigError(f"{src / 'model.zip'}: actor input {actor.obs_dim}, config observation "
                          f"{cfg.observation!r} gives {spec.input_dim}")
    normalizer = read_vecnormalize(src / "vecnormalize.pkl") if cfg.normalize else None
    if normalizer is not None and normalizer.mean.shape != (spec.input_dim,):
        raise ConfigError(f"{src / 'vecnormalize.pkl'}: statistics of {normalizer.mean.shape}, expected ({spec.input_dim},)")
    target = seed_dir(dest, cfg.seed)
    dest.mkdir(parents=True, exist_ok=True)
    if target.resolve() == src.resolve():  # in place: add the deploy files
        stage = Path(tempfile.mkdtemp(prefix=".export-", dir=dest))
        try:
            write_deploy_files(stage, spec, actor, normalizer)
            for f in DEPLOY_FILES:
                if (stage / f).is_file():
                    os.replace(stage / f, target / f)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
    else:
        if target.exists() and not force:
            raise ConfigError(f"{target} exists; pass --force to replace it")
        stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=dest))
        try:
            for f in RUN_FILES:
                if (src / f).is_file():
                    shutil.copy2(src / f, stage / f)
            (stage / "seed.txt").write_text(f"{cfg.seed}\n")
            if (src / "command.txt").is_file():
                (stage / "command.txt").write_text(retarget_command((src / "command.txt").read_text(), dest) + "\n")
            write_deploy_files(stage, spec, actor, normalizer)
            stage.chmod(0o755)
            from .train import install_seed

            install_seed(stage, dest, cfg.seed, write_default=False)  # the default seed is written below
        finally:
            shutil.rmtree(stage, ignore_errors=True)
    if not (dest / DEFAULT_SEED_FILE).exists():
        (dest / DEFAULT_SEED_FILE).write_text(f"{cfg.seed}\n")
    return target


def _convert_zoo(src: Path, dest: Path, seed: int | None, name: str | None, force: bool, best: bool) -> Path:
    """An rl-zoo3 run staged in the run-folder layout (smc_gym.rl.zoo), then converted."""
    from .zoo import is_zoo_run, stage_zoo_run

    if not is_zoo_run(src):
        raise ConfigError(f"{src}: --best reads an rl-zoo3 run's best_model.zip; this is not an rl-zoo3 run")
    with tempfile.TemporaryDirectory(prefix=".zoo-export-") as tmp:
        stage_zoo_run(src, Path(tmp), seed=seed, best=best)
        return convert(Path(tmp), dest, seed=seed, name=name, force=force)


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI under :func:`smc_gym.parallel.cli_main`: 0 ok, 2 bad input (one line), 130 / 128 + N."""
    from ..parallel import cli_main

    return cli_main(lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    from ..cli import Parser

    p = Parser(prog="python -m smc_gym.rl.export", description=__doc__.splitlines()[0])
    p.add_argument("src", metavar="SRC_DIR", help="SB3 run folder (model.zip, vecnormalize.pkl, config.yaml, ...)")
    p.add_argument("dest", metavar="DEST_DIR", help="agent folder, e.g. agents/sac (the run goes to DEST_DIR/seed-<k>)")
    p.add_argument("--seed", type=int, help="training seed k (default: the config's seed)")
    p.add_argument("--name", help="agent name in agent.json (default: DEST_DIR's name)")
    p.add_argument("--force", action="store_true", help="replace an existing DEST_DIR/seed-<k>")
    p.add_argument("--best", action="store_true", help="an rl-zoo3 SRC_DIR: export best_model.zip, not the final model")
    p.add_argument("--to-zoo", action="store_true",
                   help="the other way: SRC_DIR an agent seed folder, DEST_DIR rl-zoo3's log folder (-f of rl_zoo3.enjoy)")
    args = p.parse_args(argv)
    try:
        if args.to_zoo:
            from .zoo import write_zoo_run

            out = write_zoo_run(Path(args.src), Path(args.dest))
        else:
            out = convert(Path(args.src), Path(args.dest), seed=args.seed, name=args.name, force=args.force,
                          best=args.best)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
