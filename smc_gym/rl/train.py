"""``python -m smc_gym.train``: train an RL agent (optionally residual on a fixed policy), one or many seeds.

Usage::

    python -m smc_gym.train --algo ALGO [--residual BASE] [--scenario NAME] [--config FILE]
                            [--seed N | --seeds 0,1,2 [--jobs J] [--backend local|ray [--address ADDR]]]
                            [--timesteps N] [--out DIR] [--force] [--no-progress]

ALGO is a key of :data:`smc_gym.rl.algorithms.ALGORITHMS` (ppo, sac, td3). The config (default
configs/agents/<agent>.yaml with <agent> = ALGO or residual-ALGO) holds the hyperparameters; the flags
override its algo-independent fields. ``--out`` (default ``agents/<agent>`` under the *current* folder,
never the installed package's agents) is the agent folder: seed k is written to ``<out>/seed-<k>/`` and
``<out>/default_seed.txt`` (the seed ``make_policy`` deploys) is created with the first seed listed when
missing. An existing ``seed-<k>`` is replaced only with ``--force`` (so retraining the shipped agents in
a checkout is a deliberate ``--force``). The run reads top to bottom:

1. config -> :class:`~smc_gym.rl.config.AgentConfig`, every hyperparameter checked (finite, in range)
   before SB3 sees it; ``--out`` checked (bad input: exit 2, one line on stderr, nothing written);
2. seeds and deterministic torch (1 thread);
3. training envs: n_envs x (TwoLinkTracking-v0 on the scenario with the training horizon -> Monitor ->
   :class:`~smc_gym.rl.residual.ResidualWrapper` with the base or a zero base [-> ClipReward]), an SB3
   DummyVecEnv, VecNormalize on observations;
4. the SB3 algorithm learns with a progress bar and the tracking evaluation (RMSE/AAE on the full
   scenarios, deployed agent), which saves the best model as it goes; TensorBoard when installed;
5. the seed folder, built in a temporary folder: the deploy files (agent.json, actor.safetensors,
   normalization.json; see :mod:`smc_gym.policies.agents`), model.zip and vecnormalize.pkl (continued
   training only), config.yaml (resolved), command.txt, seed.txt, versions.txt, learning_curve.csv,
   learning_curve.png, train_info.json (budget, wall time, best metrics); then installed as
   ``<out>/seed-<k>`` through :class:`smc_gym.output.OutputSet` (tool ``train``, the seed folder one
   unit): the old and the new folder swap names in one step, so a SIGKILL at any instant leaves the old
   ``seed-<k>`` or the new one, and the next run (or ``python -m smc_gym.output recover DIR --tool
   train``) completes an interrupted install. Errors and signals: :func:`smc_gym.parallel.cli_main`
   (exit 2 and one line; 128 + N for signal N), nothing installed.

Budget: ``--timesteps`` / ``n_timesteps`` counts control periods (1 ms env steps), summed over the
n_envs training envs. SB3 learns in whole rollouts of n_steps (PPO) or train_freq (SAC, TD3)
decisions per env, each decision held ``action_repeat`` control periods, so the budget is rounded up
to whole rollouts of n_steps x n_envs x action_repeat control periods (train_info.json:
``control_periods_trained``); the progress bar counts the same control periods.

With ``--seeds`` every seed is one task of :func:`smc_gym.parallel.run_tasks` (``--jobs`` at a time,
default min(#seeds, #CPUs); local worker processes, or Ray tasks with ``--backend ray``: a local Ray
instance with ``--jobs`` CPUs, or the cluster at ``--address``). A worker trains into its own
temporary folder and returns the files; this process installs each seed folder as soon as its task
returns (the workers need not share a file system with it), so the seeds that finished stay when
another fails or dies (exit 2, one line naming the seed). Their lines are prefixed ``[seed k]``. The
outputs are the same on either backend (each seed trains with one torch thread and deterministic
algorithms). Ray is optional: without it, ``--backend ray`` is one line and exit 2.

Reproducibility: the same config and seed give the same weights on the same machine and library
versions (CPU, one torch thread, torch.use_deterministic_algorithms). SB3 does not promise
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
import shutil
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import yaml

from ..config_io import ConfigError
from ..output import OutputError, OutputSet, check_out_dir
from ..parallel import WorkerDied
from ..provenance import portable_command, versions
from .algorithms import ALGOS, algo_spec
from .config import AgentConfig, load_agent_config

OUTPUT_FILES = ("agent.json", "actor.safetensors", "model.zip", "config.yaml", "command.txt", "seed.txt",
                "versions.txt", "learning_curve.csv", "learning_curve.png", "train_info.json")
DEFAULT_OUT = "agents"  #: the default --out is DEFAULT_OUT/<agent> under the current folder


# --- command line ------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    from ..cli import Parser, add_jobs, add_out, add_quiet

    p = Parser(prog="python -m smc_gym.train", description="Train an RL (residual) agent on TwoLinkTracking-v0.")
    p.add_argument("--algo", required=True, help=f"RL algorithm: {', '.join(ALGOS)}")
    p.add_argument("--residual", metavar="BASE", help="base policy name (make_policy) for residual RL")
    p.add_argument("--scenario", help="training scenario (configs/scenarios/ name or YAML path)")
    p.add_argument("--config", metavar="FILE", help="agent config (default configs/agents/<agent>.yaml)")
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, help="random seed (overrides the config)")
    seeds.add_argument("--seeds", metavar="LIST", help="comma-separated seeds, trained in parallel, e.g. 0,1,2")
    add_jobs(p, help="with --seeds: seeds trained at once (default min(#seeds, #CPUs))")
    p.add_argument("--backend", default="local",
                   help='with --seeds: where the seeds run: local processes (default) or ray (pip install "smc-gym[ray]")')
    p.add_argument("--address", metavar="ADDR", help="with --backend ray: an existing cluster (e.g. auto, "
                   "ray://HEAD:10001); default: a local Ray instance with --jobs CPUs")
    p.add_argument("--timesteps", type=int, help="training budget in control periods (1 ms env steps, summed over "
                   "the training envs; overrides n_timesteps), rounded up to whole rollouts of "
                   "n_steps (PPO) or train_freq (SAC, TD3) x n_envs x action_repeat control periods")
    add_out(p, help=f"agent folder (default {DEFAULT_OUT}/<agent> under the current folder, "
            "never the installed package's agents); seed k goes to DIR/seed-<k>")
    p.add_argument("--force", action="store_true", help="replace an existing DIR/seed-<k> (default: refuse)")
    add_quiet(p, dest="no_progress", help="no progress bar")
    return p


def parse_seeds(text: str) -> list[int]:
    """'0,1,2' -> [0, 1, 2]; a ConfigError for anything but distinct integers in 0..2**32-1."""
    try:
        seeds = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"--seeds {text!r}: expected comma-separated integers, e.g. 0,1,2") from None
    if not seeds or len(set(seeds)) != len(seeds) or not all(0 <= s < 2**32 for s in seeds):
        raise ConfigError(f"--seeds {text!r}: expected distinct integers in 0..4294967295")
    return seeds


def resolve(args: argparse.Namespace) -> AgentConfig:
    """The AgentConfig of the command line (every check that can fail before training)."""
    if args.algo not in ALGOS:
        raise ConfigError(f"--algo {args.algo!r}: unknown algorithm; allowed: {', '.join(ALGOS)}")
    name = f"residual-{args.algo}" if args.residual else args.algo
    cfg = load_agent_config(args.config if args.config else name)
    if cfg.algo != args.algo:
        raise ConfigError(f"--algo {args.algo}: config {args.config or name} is for algo {cfg.algo!r}")
    changes: dict[str, Any] = {}
    for flag, field in (("residual", "residual"), ("scenario", "scenario"), ("seed", "seed"), ("timesteps", "n_timesteps")):
        if getattr(args, flag) is not None:
            changes[field] = getattr(args, flag)
    if changes:
        cfg = cfg.replace(**changes)
    if cfg.residual:
        from ..policies import policy_names
        from ..policies.agents import agent_names

        known = policy_names()
        if cfg.residual not in known:
            raise ConfigError(f"--residual {cfg.residual!r}: unknown base policy; known: {', '.join(known)}")
        if cfg.residual in agent_names():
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
        phase = [p + w * delta for p, w in zip(ref.phase, ref.omega, strict=True)]
        qd0 = [o + a * _m.sin(p) for o, a, p in zip(ref.offset, ref.amplitude, ref.phase, strict=True)]
        qd_delta = [o + a * _m.sin(p) for o, a, p in zip(ref.offset, ref.amplitude, phase, strict=True)]
        overrides["reference"] = {"phase": phase}
        overrides["q0"] = [q + b - a for q, a, b in zip(sc.q0, qd0, qd_delta, strict=True)]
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
    """The evaluation env of ``scenario``: one row of the native vector env (the closed loop's env)."""
    from ..envs import make_env
    from ..scenarios import load_scenario

    return make_env(load_scenario(scenario, **({"horizon": cfg.eval_horizon} if cfg.eval_horizon else {})), 1)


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
    return versions(("smc-gym", "stable-baselines3", "torch", "gymnasium", "numpy", "PyYAML", "tqdm", "matplotlib",
                     "tensorboard"), platform_name=True)


# --- training ----------------------------------------------------------------------------------------
def rollout_periods(cfg: AgentConfig) -> int:
    """Control periods of one SB3 rollout: n_steps (on-policy) or train_freq (off-policy) decisions per
    env x n_envs x action_repeat control periods per decision (SB3 learns in whole rollouts)."""
    hp = cfg.hyperparams
    per_env = hp.n_steps if hasattr(hp, "n_steps") else hp.train_freq
    return per_env * cfg.n_envs * cfg.action_repeat


def planned_periods(cfg: AgentConfig) -> int:
    """The control periods a run of ``cfg`` trains: n_timesteps rounded up to whole rollouts."""
    r = rollout_periods(cfg)
    return max(1, math.ceil(cfg.n_timesteps / r)) * r


def train(cfg: AgentConfig, workdir: Path, progress: bool = True,
          on_eval: Callable[[dict[str, Any]], bool] | None = None, prefix: str = "") -> dict[str, Any]:
    """Train ``cfg`` for :func:`planned_periods` control periods and write the best model's files (deploy
    files, model.zip, vecnormalize.pkl) and the learning curve into ``workdir``. Returns train_info.
    ``on_eval(row)`` is called after each tracking evaluation; False stops training early
    (``train_info["stopped_early"]``). ``prefix`` starts every line logged."""
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.utils import set_random_seed

    from .callbacks import ProgressBar, TrackingEvalCallback

    set_random_seed(cfg.seed)
    venv = make_train_env(cfg, cfg.seed)
    vecnormalize = venv if cfg.normalize else None
    algo_cls = algo_spec(cfg.algo).model_class()
    tb = importlib.util.find_spec("tensorboard") is not None
    model = algo_cls(cfg.policy, venv, seed=cfg.seed, device="cpu", verbose=0,
                     policy_kwargs=cfg.policy_kwargs.to_sb3(cfg.algo), tensorboard_log=str(workdir / "tb") if tb else None,
                     **cfg.hyperparams.to_sb3(venv.action_space.shape[0]))
    total = planned_periods(cfg)
    bar = ProgressBar(total, cfg.action_repeat, enabled=progress)
    evaluator = TrackingEvalCallback(cfg, lambda name: make_eval_env(cfg, name), lambda env: make_base(cfg, env),
                                     vecnormalize, workdir, log=lambda text: bar.write(prefix + text), on_eval=on_eval)
    if total != cfg.n_timesteps:
        bar.write(f"{prefix}budget: {cfg.n_timesteps} control periods asked, {total} trained (whole rollouts of "
                  f"{rollout_periods(cfg) // (cfg.n_envs * cfg.action_repeat)} decisions x {cfg.n_envs} envs x "
                  f"{cfg.action_repeat} control periods)")
    t0 = time.perf_counter()
    model.learn(total_timesteps=total // cfg.action_repeat, callback=CallbackList([bar, evaluator]),
                tb_log_name=cfg.name, progress_bar=False)
    wall = time.perf_counter() - t0
    venv.close()
    write_learning_curve(evaluator.rows, workdir, evaluator.base_eval, cfg.residual)
    best = next(r for r in evaluator.rows if r["timesteps"] == evaluator.best_step and r["best"])
    info = {
        "agent": cfg.name, "algo": cfg.algo, "residual": cfg.residual, "scenario": cfg.scenario,
        "n_timesteps": cfg.n_timesteps, "control_periods_planned": total,
        "control_periods_trained": int(model.num_timesteps * cfg.action_repeat),
        "seed": cfg.seed, "wall_time_s": round(wall, 1), "eval_time_s": round(evaluator.eval_seconds, 1),
        "steps_per_s": round(model.num_timesteps * cfg.action_repeat / wall, 1),
        "best_timesteps": evaluator.best_step, "best_by": cfg.best_by, "best_score": best["score"],
        "best_eval": {k: v for k, v in best.items() if "/" in k},
        "base_eval": {n: {k: v for k, v in m.items() if k.startswith(("rmse", "aae"))}
                      for n, m in evaluator.base_eval.items()},
        "tensorboard": tb, "stopped_early": evaluator.stopped,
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


def _wrote(cfg: AgentConfig, target: Path, info: dict[str, Any], prefix: str = "") -> None:
    first = cfg.evaluation_scenarios[0]
    print(f"{prefix}wrote {target}: best {first} mean RMSE {info['best_eval'][first + '/rmse_mean']:.4g} deg at "
          f"{info['best_timesteps']} steps; {info['wall_time_s']} s ({info['steps_per_s']} steps/s)", flush=True)


# --- one seed, many seeds ----------------------------------------------------------------------------
def child_argv(args: argparse.Namespace, seed: int, progress: bool) -> list[str]:
    """The single-seed command line (after ``python -m smc_gym.train``) of seed ``seed``, recorded in its
    command.txt: the flags as given (``--out`` only when given, so that the default leaves no machine path)."""
    argv = ["--algo", args.algo]
    for flag in ("residual", "scenario", "config", "timesteps"):
        if getattr(args, flag) is not None:
            argv += [f"--{flag}", str(getattr(args, flag))]
    argv += ["--seed", str(seed)] + (["--out", args.out] if args.out is not None else [])
    return argv + ([] if progress else ["--no-progress"])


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


def run(argv: Sequence[str] | None = None) -> list[Path]:
    """Parse, train and install the seed folders; returns their paths. Raises ConfigError/OutputError on
    bad input (before anything is trained or written) and RunFailed/WorkerDied when a seed fails."""
    from ..parallel import run_tasks
    from ..policies.agents import seed_dir

    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    if args.backend not in BACKENDS:
        raise ConfigError(f"--backend {args.backend!r}: allowed: {', '.join(BACKENDS)}")
    if args.address is not None and args.backend != "ray":
        raise ConfigError("--address: only with --backend ray")
    if args.backend == "ray":
        if args.seeds is None:
            raise ConfigError("--backend ray: only with --seeds")
        if importlib.util.find_spec("ray") is None:  # one line before anything is trained
            from ..parallel import RAY_MISSING

            raise ConfigError(f"--backend ray: {RAY_MISSING}")
    if args.jobs is not None and not 1 <= args.jobs <= 256:
        raise ConfigError(f"--jobs {args.jobs}: allowed 1..256")
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    cfgs = [resolve(argparse.Namespace(**{**vars(args), "seed": s})) for s in (seeds or [args.seed])]
    out = check_out(args.out if args.out is not None else os.path.join(DEFAULT_OUT, cfgs[0].name))
    for line in restore_hidden_seeds(out):
        print(line, file=sys.stderr)
    for c in cfgs:
        if seed_dir(out, c.seed).exists() and not args.force:
            raise OutputError(f"--out {out}: {seed_dir(out, c.seed).name} exists; pass --force to replace it")
    jobs = args.jobs or min(len(cfgs), os.cpu_count() or 1)
    many = seeds is not None
    in_process = args.backend == "local" and (jobs == 1 or len(cfgs) == 1)
    progress = not args.no_progress and in_process
    if many:
        commands = {c.seed: child_argv(args, c.seed, progress=not args.no_progress and jobs == 1) for c in cfgs}
    else:
        commands = {cfgs[0].seed: argv}
    tasks = [(c.to_dict(), portable_command("python -m smc_gym.train", commands[c.seed]), progress,
              f"[seed {c.seed}] " if many else "") for c in cfgs]

    def install(i: int, result: dict[str, Any]) -> None:
        cfg = cfgs[i]
        if "error" in result:
            raise RunFailed(f"seed {cfg.seed}: training failed ({result['error']})")
        target = install_seed_files(result["files"], out, cfg.seed, write_default=cfg.seed == cfgs[0].seed,
                                    force=args.force)
        _wrote(cfg, target, result["info"], prefix=tasks[i][3])

    run_tasks(seed_task if in_process else worker_seed_task, tasks, jobs=jobs, backend=args.backend,
              address=args.address, on_result=install, describe=lambda t: f"seed {t[0]['seed']}")
    return [seed_dir(out, c.seed) for c in cfgs]


#: --backend names (:func:`smc_gym.parallel.run_tasks`: local processes or Ray tasks)
BACKENDS = ("local", "ray")


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI (:func:`smc_gym.parallel.cli_main`): 0 on success, 2 on bad input or a failed seed (one
    line), 128 + N for signal N; nothing is installed for an unfinished seed."""
    from ..parallel import cli_main

    return cli_main(lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    run(argv)  # raises on bad input or a failed seed
    return 0


if __name__ == "__main__":
    sys.exit(main())
