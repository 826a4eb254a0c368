"""``python -m smc_gym.train``: train a PPO or SAC agent (optionally residual on a fixed policy).

Usage::

    python -m smc_gym.train --algo {ppo,sac} [--residual BASE] [--scenario NAME] [--config FILE]
                            [--seed N] [--timesteps N] [--out DIR] [--no-progress]

The config (default configs/agents/<agent>.yaml with <agent> = ppo, sac or residual-<algo>) holds the
hyperparameters; the flags override its algo-independent fields. The run reads top to bottom:

1. config -> :class:`~smc_gym.rl.config.AgentConfig` (bad input: exit 2, one line on stderr, nothing written);
2. seeds and deterministic torch (1 thread);
3. training envs: n_envs x (TwoLinkTracking-v0 on the scenario with the training horizon -> Monitor ->
   :class:`~smc_gym.rl.residual.ResidualWrapper` with the base or a zero base [-> ClipReward]), an SB3
   DummyVecEnv, VecNormalize on observations;
4. SB3 PPO/SAC learns with a progress bar and the tracking evaluation (RMSE/AAE on the full
   scenarios, deployed agent), which saves the best model as it goes; TensorBoard when installed;
5. the output folder, built in a temporary sibling folder and moved into place with os.replace:
   model.zip (best), vecnormalize.pkl, config.yaml (resolved), command.txt, seed.txt, versions.txt,
   learning_curve.csv, learning_curve.png, train_info.json (budget, wall time, best metrics).

Reproducibility: the same config and seed give the same model.zip weights on the same machine and
library versions (CPU, one torch thread, torch.use_deterministic_algorithms). SB3 does not promise
bit-equality across platforms, library versions or thread counts.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import importlib.util
import json
import math
import os
import platform
import shlex
import shutil
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path
from typing import Any, Sequence

import yaml

from ..config_io import ConfigError
from .config import ALGOS, AgentConfig, load_agent_config

OUTPUT_FILES = ("model.zip", "config.yaml", "command.txt", "seed.txt", "versions.txt", "learning_curve.csv",
                "learning_curve.png", "train_info.json")


# --- command line ------------------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints the whole usage otherwise)
        raise ConfigError(message)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m smc_gym.train", description="Train a PPO/SAC (residual) agent on TwoLinkTracking-v0.")
    p.add_argument("--algo", required=True, help=f"RL algorithm: {', '.join(ALGOS)}")
    p.add_argument("--residual", metavar="BASE", help="base policy name (make_policy) for residual RL")
    p.add_argument("--scenario", help="training scenario (configs/scenarios/ name or YAML path)")
    p.add_argument("--config", metavar="FILE", help="agent config (default configs/agents/<agent>.yaml)")
    p.add_argument("--seed", type=int, help="random seed (overrides the config)")
    p.add_argument("--timesteps", type=int, help="training budget in control periods (overrides n_timesteps)")
    p.add_argument("--out", metavar="DIR", help="output folder (default agents/<agent>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def resolve(args: argparse.Namespace) -> AgentConfig:
    """The AgentConfig of the command line (every check that can fail before training)."""
    if args.algo not in ALGOS:
        raise ConfigError(f"--algo {args.algo!r}: unknown algorithm; allowed: {', '.join(ALGOS)}")
    name = f"residual-{args.algo}" if args.residual else args.algo
    cfg = load_agent_config(args.config if args.config else name)
    if cfg.algo != args.algo:
        raise ConfigError(f"--algo {args.algo}: config {args.config or name} is for algo {cfg.algo!r}")
    changes: dict[str, Any] = {}
    if args.residual is not None:
        changes["residual"] = args.residual
    if args.scenario is not None:
        changes["scenario"] = args.scenario
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.timesteps is not None:
        changes["n_timesteps"] = args.timesteps
    if changes:
        cfg = cfg.replace(**changes)
    if cfg.residual:
        from ..policies import policy_names

        known = policy_names()
        if cfg.residual not in known:
            raise ConfigError(f"--residual {cfg.residual!r}: unknown base policy; known: {', '.join(known)}")
        if cfg.residual in ("ppo", "sac") or cfg.residual.startswith("residual-"):
            raise ConfigError(f"--residual {cfg.residual!r}: the base must be a fixed policy, not a trained agent")
    return cfg


# --- environments ------------------------------------------------------------------------------------
def make_base(cfg: AgentConfig, env: Any):
    if not cfg.residual:
        return None
    from ..policies import make_policy

    return make_policy(cfg.residual, env)


def shifted_reference_overrides(cfg: AgentConfig, rank: int) -> dict[str, Any]:
    """Scenario overrides of training env ``rank``: the training horizon and, with
    ``train_time_shifts = k > 1``, the sine reference started (rank mod k)/k of its period later,
    q_d(t) -> q_d(t + delta), with q0 = q_d(delta) + the scenario's initial error q0 - q_d(0)."""
    import math as _m

    from ..scenarios import load_scenario

    overrides: dict[str, Any] = {"horizon": cfg.train_horizon} if cfg.train_horizon else {}
    k = cfg.train_time_shifts
    if k > 1 and rank % k:
        sc = load_scenario(cfg.scenario)
        ref = sc.reference
        if ref.kind != "sine":
            raise ConfigError(f"train_time_shifts={k}: needs a sine reference, scenario {sc.name!r} has {ref.kind!r}")
        delta = (rank % k) / k * 2 * _m.pi / ref.omega[0]
        phase = [p + w * delta for p, w in zip(ref.phase, ref.omega)]
        qd0 = [o + a * _m.sin(p) for o, a, p in zip(ref.offset, ref.amplitude, ref.phase)]
        qd_delta = [o + a * _m.sin(p) for o, a, p in zip(ref.offset, ref.amplitude, phase)]
        overrides["reference"] = {"phase": phase}
        overrides["q0"] = [q + b - a for q, a, b in zip(sc.q0, qd0, qd_delta)]
    return overrides


def make_train_env(cfg: AgentConfig, seed: int):
    """n_envs training envs as an SB3 DummyVecEnv (VecNormalize on top when ``normalize``).

    Built like SB3's make_vec_env (gym.make, action_space.seed(seed + rank), Monitor, wrappers,
    venv.seed(seed)), with per-env scenario overrides (see shifted_reference_overrides)."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from .. import ENV_ID
    from .residual import ResidualWrapper

    def make(rank: int):
        def init() -> gym.Env:
            env = gym.make(ENV_ID, render_mode="rgb_array", scenario=cfg.scenario,
                           **shifted_reference_overrides(cfg, rank))
            env.action_space.seed(seed + rank)
            env = Monitor(env)
            env = ResidualWrapper(env, base=make_base(cfg, env), beta=cfg.beta,
                                  include_base_action=cfg.include_base_action, action_repeat=cfg.action_repeat,
                                  observation=cfg.observation)
            if cfg.reward_clip is not None:
                env = gym.wrappers.ClipReward(env, min_reward=-cfg.reward_clip)
            return env

        return init

    venv = DummyVecEnv([make(i) for i in range(cfg.n_envs)])
    venv.seed(seed)
    if cfg.normalize or cfg.normalize_reward:
        venv = VecNormalize(venv, norm_obs=cfg.normalize, norm_reward=cfg.normalize_reward,
                            clip_obs=cfg.clip_obs, gamma=cfg.hyperparams.gamma)
    return venv


def make_eval_env(cfg: AgentConfig, scenario: str):
    from ..envs import TwoLinkTrackingEnv

    return TwoLinkTrackingEnv(scenario, **({"horizon": cfg.eval_horizon} if cfg.eval_horizon else {}))


# --- reproducibility ---------------------------------------------------------------------------------
@contextlib.contextmanager
def deterministic_torch():
    """One torch thread and deterministic algorithms for the run; restored afterwards."""
    import torch as th

    threads, det = th.get_num_threads(), th.are_deterministic_algorithms_enabled()
    th.set_num_threads(1)
    th.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        th.set_num_threads(threads)
        th.use_deterministic_algorithms(det)


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("smc-gym", "stable-baselines3", "torch", "gymnasium", "numpy", "PyYAML", "tqdm", "matplotlib",
                "tensorboard"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out


# --- training ----------------------------------------------------------------------------------------
def train(cfg: AgentConfig, workdir: Path, progress: bool = True) -> dict[str, Any]:
    """Train ``cfg`` and write model.zip (best), vecnormalize.pkl, learning curve and train_info into
    ``workdir``. Returns train_info."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.utils import set_random_seed

    from .callbacks import ProgressBar, TrackingEvalCallback

    set_random_seed(cfg.seed)
    venv = make_train_env(cfg, cfg.seed)
    vecnormalize = venv if cfg.normalize else None
    algo_cls = {"ppo": PPO, "sac": SAC}[cfg.algo]
    tb = importlib.util.find_spec("tensorboard") is not None
    model = algo_cls(cfg.policy, venv, seed=cfg.seed, device="cpu", verbose=0,
                     policy_kwargs=cfg.policy_kwargs.to_sb3(cfg.algo), tensorboard_log=str(workdir / "tb") if tb else None,
                     **cfg.hyperparams.to_sb3())
    total = cfg.n_timesteps
    bar = ProgressBar(total, cfg.action_repeat, enabled=progress)
    evaluator = TrackingEvalCallback(cfg, lambda name: make_eval_env(cfg, name), lambda env: make_base(cfg, env),
                                     vecnormalize, workdir, log=bar.write)
    t0 = time.perf_counter()
    model.learn(total_timesteps=math.ceil(total / cfg.action_repeat), callback=CallbackList([bar, evaluator]),
                tb_log_name=cfg.name, progress_bar=False)
    wall = time.perf_counter() - t0
    venv.close()
    write_learning_curve(evaluator.rows, workdir, evaluator.base_eval, cfg.residual)
    best = next(r for r in evaluator.rows if r["timesteps"] == evaluator.best_step and r["best"])
    info = {
        "agent": cfg.name, "algo": cfg.algo, "residual": cfg.residual, "scenario": cfg.scenario,
        "n_timesteps": total, "control_periods_trained": int(model.num_timesteps * cfg.action_repeat),
        "seed": cfg.seed, "wall_time_s": round(wall, 1), "eval_time_s": round(evaluator.eval_seconds, 1),
        "steps_per_s": round(model.num_timesteps * cfg.action_repeat / wall, 1),
        "best_timesteps": evaluator.best_step, "best_by": cfg.best_by, "best_score": best["score"],
        "best_eval": {k: v for k, v in best.items() if "/" in k},
        "base_eval": {n: {k: v for k, v in m.items() if k.startswith(("rmse", "aae"))}
                      for n, m in evaluator.base_eval.items()},
        "tensorboard": tb,
    }
    return info


def write_learning_curve(rows: list[dict[str, Any]], workdir: Path, base_eval: dict | None = None,
                         base_name: str | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(rows[0]) if rows else ["timesteps"]
    with open(workdir / "learning_curve.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys, lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    x = [r["timesteps"] for r in rows]
    for key in keys:
        if key.endswith("/rmse_mean"):
            y = [r[key] if math.isfinite(r[key]) else math.nan for r in rows]
            line, = ax1.plot(x, y, marker="o", ms=3, label=key.split("/")[0])
            base = (base_eval or {}).get(key.split("/")[0])
            if base is not None and math.isfinite(base["rmse_mean"]):
                ax1.axhline(base["rmse_mean"], color=line.get_color(), ls="--", lw=1,
                            label=f"{key.split('/')[0]}: {base_name} alone")
    ax1.set(xlabel="control periods trained", ylabel="mean RMSE over both joints [deg]",
            title="tracking evaluation (deterministic, full scenario)")
    best = [r["timesteps"] for r in rows if r.get("best")]
    if best:
        ax1.axvline(best[-1], color="0.6", ls=":", label="best model")
    if any(math.isfinite(r[k]) for r in rows for k in keys if k.endswith("/rmse_mean")):
        ax1.set_yscale("log")
    ax1.legend(fontsize=8)
    ax2.plot(x, [r["train_episode_return"] for r in rows], marker="o", ms=3)
    ax2.set(xlabel="control periods trained", ylabel="training episode return", title="training episodes (Monitor)")
    fig.savefig(workdir / "learning_curve.png", dpi=90)
    plt.close(fig)


# --- output folder -----------------------------------------------------------------------------------
def install_folder(tmp: Path, out: Path) -> None:
    """Move finished folder ``tmp`` to ``out`` (replacing an existing one only now)."""
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        os.replace(out, old / out.name)
        os.replace(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, out)


def run(argv: Sequence[str] | None = None) -> Path:
    """Parse, train and write the output folder; returns its path. Raises ConfigError on bad input."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    cfg = resolve(args)
    from .deploy import AGENTS_DIR

    out = Path(args.out) if args.out else AGENTS_DIR / cfg.name
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r}: exists and is not a folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)  # mkdtemp makes it 0700; the installed folder gets the usual permissions
    try:
        with deterministic_torch():
            info = train(cfg, tmp, progress=not args.no_progress)
        (tmp / "config.yaml").write_text(
            f"# resolved config of agent {cfg.name!r}; load with smc_gym.rl.load_agent_config\n"
            + yaml.safe_dump(cfg.to_dict(), sort_keys=False))
        (tmp / "command.txt").write_text("python -m smc_gym.train " + shlex.join(argv) + "\n")
        (tmp / "seed.txt").write_text(f"{cfg.seed}\n")
        (tmp / "versions.txt").write_text("".join(f"{k}=={v}\n" for k, v in package_versions().items()))
        (tmp / "train_info.json").write_text(json.dumps(info, indent=2) + "\n")
        missing = [f for f in OUTPUT_FILES if not (tmp / f).is_file()]
        if missing:
            raise RuntimeError(f"training finished without {', '.join(missing)}")
        install_folder(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    first = cfg.evaluation_scenarios[0]
    print(f"wrote {out}: best {first} mean RMSE {info['best_eval'][first + '/rmse_mean']:.4g} deg at "
          f"{info['best_timesteps']} steps; {info['wall_time_s']} s ({info['steps_per_s']} steps/s)")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    try:
        run(argv)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted; nothing written", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
