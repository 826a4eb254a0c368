"""Speed benchmark: ratios against Gymnasium's own environments, measured in one process.

    python -m smc_gym.bench [--repeats 5] [--out leaderboard/bench.md]

The table replaces ``--out`` all-or-nothing (:class:`smc_gym.output.OutputSet`, tool "bench"), and
``--out`` is checked before measuring: a bad one is ``error: <one line>`` and exit status 2.

Rows (docs/design.md section 6; the targets are those of issues 2, 3 and 11):

- single env: steps/s of ``gym.make("TwoLinkTracking-v0")`` / steps/s of ``gym.make("Acrobot-v1")``
  (both with gym.make's default wrappers), target >= 3;
- vector env, N = 1024: env-steps/s of our native vector env / those of
  ``gym.make_vec("CartPole-v1", 1024, vectorization_mode="vector_entry_point")``, target >= 0.6
  (issue 23; every robustness feature off);
- the same with one robustness feature on each (per-row plants, friction, a 3-step delay, a torque
  rate limit, encoder quantization, measurement noise), without a target: what the feature costs;
- closed loop: time of 10,000 Acrobot-v1 steps / time of a 10 s case1 episode (10,000 steps) of the
  ``proposed`` controller on the single env, target >= 1/3 (the closed loop costs at most 3x);
- batched predict: env-steps/s of ``proposed`` on the vector env (N = 1024, predict included)
  / CartPole's vector env, reported without a target;
- randomized closed loop: the same with 1,024 different plants (``reset(options={"p": (1024, 5)})``,
  p = heavy's p1..p5 times per-parameter factors log-uniform in 0.5-2), target >= 0.15 (issue 11);
- tuning: trials/s of a fresh ``python -m smc_gym.tune`` study of ``proposed`` on light-arm (the
  starting config and two batches of 32 candidates as rows of one vector env, one worker, TPE and its
  SQLite study included); the ratio is its env-steps/s over CartPole's vector env's, without a target
  (best of at most 2 runs: a run takes tens of seconds);
- batched tuning: the same with ``--sampler nsga2`` (the starting config and 2 NSGA-II generations of 128,
  study.db written once per generation), target >= 0.2 (issue 23);
- PPO training: control periods/s of ``PPO.learn`` (3 rollouts of n_envs = 8 x n_steps = 128,
  updates included, MlpPolicy 128x128, one torch thread) on :class:`smc_gym.envs.sb3_vec_env.TrackingVecEnv`
  against DummyVecEnv of single envs (what smc_gym.train builds, without its wrappers) and against
  PPO on CartPole-v1 with the same n_envs and n_steps, without a target;
- memory: peak RSS [MB] (largest process) of the default leaderboard run and of the tuning row's
  study, each run once in a child process (issue 23; the 1,000-trial study is too slow for the bench).
- the n-DOF arms' rows of smc_gym.arms.bench (ArmTracking-v0 Panda, single and N = 1,024 vector env /
  Pusher-v5, targets 2 and 15).

Each measurement alternates ours and the reference ``--repeats`` times and keeps the best of each,
which makes the ratio robust to other load on the machine. Absolute numbers are printed for scale
only; the ratios are what the project tracks.
"""
from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import smc_gym  # noqa: F401  (registers the env)

from .output import OutputError, OutputSet
from .cli import Parser, add_out, add_quiet
from .parallel import cli_main

N_SINGLE = 10_000
N_VEC = 1024


def _time_single(env_id: str, action, n: int, **kw) -> float:
    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    step, reset = env.step, env.reset
    t = time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = step(action)
        if term or trunc:
            reset()
    return time.perf_counter() - t


def _time_vector(env_id: str, action, n_steps: int, options: dict | None = None, **kw) -> float:
    venv = gym.make_vec(env_id, num_envs=N_VEC, vectorization_mode="vector_entry_point", **kw)
    venv.reset(seed=0, options=options)
    step = venv.step
    t = time.perf_counter()
    for _ in range(n_steps):
        step(action)
    return time.perf_counter() - t


#: [x heavy's p1..p5] per-row plant factors of the randomized closed loop, log-uniform 0.5-2 (seeded)
PLANT_SCALES = np.exp(np.random.default_rng(0).uniform(np.log(0.5), np.log(2.0), (N_VEC, 5)))


def _feature_cases() -> dict[str, tuple[dict | None, dict]]:
    """The vector env rows with one robustness feature on: name -> (reset options, overrides)."""
    from .dynamics import PRESETS

    return {"per-row plants": ({"p": PRESETS["heavy"].as_array() * PLANT_SCALES}, {}),
            "friction": (None, {"friction": {"viscous": [0.5, 0.5], "coulomb": [1.0, 1.0]}}),
            "delay 3 steps": (None, {"delay_steps": 3}),
            "rate limit": (None, {"torque_rate_limit": [5000.0, 5000.0]}),
            "quantization": (None, {"encoder_resolution": [0.001, 0.001]}),
            "noise": (None, {"noise": {"sigma_q": [0.001, 0.001], "sigma_dq": [0.01, 0.01]}})}


def _time_closed_loop(policy_name: str, vector: bool, plants: bool = False) -> float:
    from .dynamics import PRESETS
    from .policies import make_policy

    options = None
    if vector:
        env = gym.make_vec("TwoLinkTracking-v0", num_envs=N_VEC, vectorization_mode="vector_entry_point")
        n = 200
        if plants:  # one plant per row (per-parameter scales keep p1 p2 > p3^2 for these factors)
            options = {"p": PRESETS["heavy"].as_array() * PLANT_SCALES}
    else:
        env = gym.make("TwoLinkTracking-v0")
        n = env.unwrapped.max_steps
    policy = make_policy(policy_name, env)
    obs, _ = env.reset(seed=0, options=options)
    state = None
    t = time.perf_counter()
    for _ in range(n):
        action, state = policy.predict(obs, state=state, deterministic=True)
        obs, *_ = env.step(action)
    return time.perf_counter() - t


_TICK = None  #: called after each measured pair (the progress bar of main)
N_TRIALS = 65  #: the tuning row: the starting config and two batches of 32


N_BATCHED = 257  #: the batched tuning row: the starting config and 2 NSGA-II generations of 128


def _tuning_settings(out: Path, trials: int = N_TRIALS, sampler: str = "tpe"):
    from .tuning.gains import TuneSettings

    return TuneSettings("proposed", ("light-arm",), trials, out, jobs=1, progress=False, sampler=sampler)


def _time_tuning(trials: int = N_TRIALS, sampler: str = "tpe") -> float:
    import tempfile

    from .tuning.gains import run_study

    with tempfile.TemporaryDirectory(prefix="smc-gym-bench-") as d:
        t = time.perf_counter()
        run_study(_tuning_settings(Path(d), trials, sampler))
        return time.perf_counter() - t


def _tuning_steps(trials: int = N_TRIALS) -> int:
    """Env-steps of a tuning row: trials x the seeds the study runs light-arm with x its steps."""
    from .scenarios import load_scenario
    from .tuning.gains import scenario_seeds

    sc = load_scenario("light-arm")
    return trials * len(scenario_seeds(sc, _tuning_settings(Path(".")))) * round(sc.horizon / sc.dt)


def _batched_tuning_row(repeats: int) -> dict:
    """The batched tuning row: ``--sampler nsga2`` (population 32), its env-steps/s over CartPole's vector
    env's, target 0.2 (issue 23)."""
    ac = np.zeros(N_VEC, dtype=np.int64)
    t_ours, t_ref = _best_pair(lambda: _time_tuning(N_BATCHED, "nsga2"), lambda: _time_vector("CartPole-v1", ac, 200),
                               min(repeats, 2))
    return dict(what=f"tuning with --sampler nsga2: proposed on light-arm, trials/s ({N_BATCHED} trials, "
                     "populations of 128, 1 worker; ratio of env-steps/s)", ours=N_BATCHED / t_ours,
                reference="CartPole-v1 vector", ref=N_VEC * 200 / t_ref,
                ratio=(_tuning_steps(N_BATCHED) / t_ours) / (N_VEC * 200 / t_ref), target=0.2)


PPO_ENVS, PPO_STEPS, PPO_ROLLOUTS = 8, 128, 3  #: the PPO rows: configs/agents/ppo.yaml's n_envs and n_steps


def _time_ppo(kind: str) -> float:
    """Time of PPO.learn over PPO_ROLLOUTS rollouts (updates included; MlpPolicy 128x128, batch 256,
    5 epochs, one torch thread) on ``kind``: "native" (TrackingVecEnv), "dummy" (DummyVecEnv of
    single envs, as smc_gym.train builds it today, without wrappers) or "cartpole" (DummyVecEnv of
    CartPole-v1)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from .envs.sb3_vec_env import make_sb3_vec_env

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    if kind == "native":
        venv = make_sb3_vec_env("case1", PPO_ENVS, 0, horizon=1.0)
    else:
        env_id, kw = ("CartPole-v1", {}) if kind == "cartpole" else ("TwoLinkTracking-v0", {"horizon": 1.0})
        venv = DummyVecEnv([lambda: gym.make(env_id, **kw) for _ in range(PPO_ENVS)])
        venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=PPO_STEPS, batch_size=256, n_epochs=5, seed=0, device="cpu",
                policy_kwargs={"net_arch": [128, 128]})
    try:
        t = time.perf_counter()
        model.learn(PPO_ENVS * PPO_STEPS * PPO_ROLLOUTS)
        return time.perf_counter() - t
    finally:
        torch.set_num_threads(threads)


_RSS_PROBE = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL); "
              "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def _peak_rss_mb(module: str, *args: str) -> float:
    """Peak resident set size [MB] of ``python -m module args --out <temp dir>``: the largest of its
    processes (getrusage RUSAGE_CHILDREN of a probe process that runs only that command; ru_maxrss
    in KB on Linux)."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory(prefix="smc-gym-bench-") as d:
        cmd = [sys.executable, "-c", _RSS_PROBE, sys.executable, "-m", module, *args, "--out", d]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return int(out.split()[-1]) / 1024


def _rss_rows() -> list[dict]:
    """Peak RSS of the default leaderboard run and of the tuning row's study (65 trials, not 1,000:
    a 1,000-trial study takes minutes; the study keeps its trials in SQLite, not in memory)."""
    tune = ("--controller", "proposed", "--scenarios", "light-arm", "--trials", str(N_TRIALS), "--jobs", "1",
            "--no-progress")
    return [dict(what="peak RSS [MB], default leaderboard run (python -m smc_gym.evaluate, largest process)",
                 ours=_peak_rss_mb("smc_gym.evaluate", "--quiet"), reference="-", ref=None, ratio=None, target=None),
            dict(what=f"peak RSS [MB], tuning study ({N_TRIALS} trials as the tuning row, largest process)",
                 ours=_peak_rss_mb("smc_gym.tune", *tune), reference="-", ref=None, ratio=None, target=None)]


def _best_of(fns, repeats: int) -> list[float]:
    """Best (minimum) time of each of ``fns`` over ``repeats`` alternating runs."""
    times = [[] for _ in fns]
    for _ in range(repeats):
        for f, t in zip(fns, times, strict=True):
            t.append(f())
    return [min(t) for t in times]


def _best_pair(ours, ref, repeats: int) -> tuple[float, float]:
    """Best (minimum) time of each over ``repeats`` alternating runs."""
    t_ours, t_ref = [], []
    for _ in range(repeats):
        t_ours.append(ours())
        t_ref.append(ref())
        if _TICK is not None:
            _TICK()
    return min(t_ours), min(t_ref)


def _arm_rows(repeats: int) -> list[dict]:
    """The n-DOF arm rows against Pusher-v5 (smc_gym.arms.bench; skipped without mujoco)."""
    from .arms.bench import arm_rows

    return arm_rows(repeats, _best_pair, _time_single)


def run(repeats: int) -> list[dict]:
    rows = []
    a2 = np.zeros(2, np.float32)
    t_ours, t_ref = _best_pair(lambda: _time_single("TwoLinkTracking-v0", a2, N_SINGLE),
                               lambda: _time_single("Acrobot-v1", 1, N_SINGLE), repeats)
    rows.append(dict(what="single env steps/s", ours=N_SINGLE / t_ours, reference="Acrobot-v1",
                     ref=N_SINGLE / t_ref, ratio=t_ref / t_ours, target=3.0))

    steps = 300
    av = np.zeros((N_VEC, 2), np.float32)
    ac = np.zeros(N_VEC, np.int64)
    t_ours, t_ref = _best_pair(lambda: _time_vector("TwoLinkTracking-v0", av, steps),
                               lambda: _time_vector("CartPole-v1", ac, steps), repeats)
    rows.append(dict(what=f"vector env (N={N_VEC}) env-steps/s", ours=N_VEC * steps / t_ours,
                     reference="CartPole-v1 vector", ref=N_VEC * steps / t_ref, ratio=t_ref / t_ours,
                     target=0.6))
    for name, (options, kw) in _feature_cases().items():
        t_ours, t_ref = _best_pair(lambda o=options, k=kw: _time_vector("TwoLinkTracking-v0", av, steps, o, **k),
                                   lambda: _time_vector("CartPole-v1", ac, steps), repeats)
        rows.append(dict(what=f"vector env (N={N_VEC}), {name} on, env-steps/s", ours=N_VEC * steps / t_ours,
                         reference="CartPole-v1 vector", ref=N_VEC * steps / t_ref, ratio=t_ref / t_ours,
                         target=None))
    rows.extend(_arm_rows(repeats))
    try:
        import smc_gym.policies  # noqa: F401
    except ImportError as exc:  # the controller package is optional for the env rows
        print(f"closed-loop rows skipped: {exc}", file=sys.stderr)
        return rows
    t_ours, t_ref = _best_pair(lambda: _time_closed_loop("proposed", vector=False),
                               lambda: _time_single("Acrobot-v1", 1, N_SINGLE), repeats)
    rows.append(dict(what="closed loop: proposed, 10 s case1 episode, steps/s", ours=N_SINGLE / t_ours,
                     reference="Acrobot-v1 (10,000 steps)", ref=N_SINGLE / t_ref, ratio=t_ref / t_ours,
                     target=1 / 3))
    t_ours, t_ref = _best_pair(lambda: _time_closed_loop("proposed", vector=True),
                               lambda: _time_vector("CartPole-v1", ac, 200), repeats)
    rows.append(dict(what=f"closed loop: proposed + vector env (N={N_VEC}) env-steps/s",
                     ours=N_VEC * 200 / t_ours, reference="CartPole-v1 vector", ref=N_VEC * 200 / t_ref,
                     ratio=t_ref / t_ours, target=None))
    t_ours, t_ref = _best_pair(lambda: _time_closed_loop("proposed", vector=True, plants=True),
                               lambda: _time_vector("CartPole-v1", ac, 200), repeats)
    rows.append(dict(what=f"closed loop: proposed + vector env, {N_VEC} different plants, env-steps/s",
                     ours=N_VEC * 200 / t_ours, reference="CartPole-v1 vector", ref=N_VEC * 200 / t_ref,
                     ratio=t_ref / t_ours, target=0.15))
    t_ours, t_ref = _best_pair(_time_tuning, lambda: _time_vector("CartPole-v1", ac, 200), min(repeats, 2))
    rows.append(dict(what=f"tuning: proposed on light-arm, trials/s ({N_TRIALS} trials, batches of 32, 1 worker; "
                          "ratio of env-steps/s)", ours=N_TRIALS / t_ours, reference="CartPole-v1 vector",
                     ref=N_VEC * 200 / t_ref, ratio=(_tuning_steps() / t_ours) / (N_VEC * 200 / t_ref), target=None))
    rows.append(_batched_tuning_row(repeats))
    rows += _ppo_rows(repeats)
    rows += _rss_rows()
    return rows


def _ppo_rows(repeats: int) -> list[dict]:
    try:
        import stable_baselines3  # noqa: F401
    except ImportError as exc:  # the RL extra is optional
        print(f"PPO rows skipped: {exc}", file=sys.stderr)
        return []
    n = PPO_ENVS * PPO_STEPS * PPO_ROLLOUTS
    t_native, t_dummy, t_cart = _best_of([lambda: _time_ppo("native"), lambda: _time_ppo("dummy"),
                                          lambda: _time_ppo("cartpole")], repeats)
    what = f"PPO training on TrackingVecEnv (n_envs={PPO_ENVS}, n_steps={PPO_STEPS}), control periods/s"
    return [dict(what=what, ours=n / t_native, reference="DummyVecEnv of single envs", ref=n / t_dummy,
                 ratio=t_dummy / t_native, target=None),
            dict(what=what, ours=n / t_native, reference="CartPole-v1 PPO (DummyVecEnv)", ref=n / t_cart,
                 ratio=t_cart / t_native, target=None)]


def to_markdown(rows: list[dict], repeats: int) -> str:
    lines = [
        "# smc-gym speed benchmark",
        "",
        f"`python -m smc_gym.bench --repeats {repeats}`; ratio = ours / reference in one process "
        f"(best of {repeats} alternating runs); higher is faster.",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"gymnasium {gym.__version__}, numpy {np.__version__}.",
        "",
        "| measurement | ours | reference | reference value | ratio | target | met |",
        "|---|---:|---|---:|---:|---:|:---:|",
    ]
    for r in rows:
        target = "-" if r["target"] is None else f">= {r['target']:.2f}"
        met = "-" if r["target"] is None else ("yes" if r["ratio"] >= r["target"] else "NO")
        ours = f"{r['ours']:,.0f}" if r["ours"] >= 100 else f"{r['ours']:.2f}"
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}" if r["ratio"] >= 0.1 else f"{r['ratio']:.3f}"
        ref = "-" if r["ref"] is None else f"{r['ref']:,.0f}"
        lines.append(f"| {r['what']} | {ours} | {r['reference']} | {ref} | "
                     f"{ratio} | {target} | {met} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """The CLI under :func:`smc_gym.parallel.cli_main`: 0 ok, 2 bad input (one line), 130 / 128 + N."""
    return cli_main(lambda: _main(argv))


def _parser() -> Parser:
    p = Parser(prog="python -m smc_gym.bench", description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=5, help="alternating runs per row (default 5)")
    add_out(p, default="leaderboard/bench.md", metavar="FILE", help="markdown table to write")
    add_quiet(p, help="no progress bar on stderr and no table on stdout")
    return p


def _main(argv: list[str] | None) -> int:
    global _TICK
    parser = _parser()
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats={args.repeats}: must be >= 1")
    if not Path(args.out).name or args.out.endswith(("/", os.sep)):
        raise OutputError(f"--out {args.out!r}: give a file name, e.g. --out leaderboard/bench.md")
    out = Path(args.out)
    # checked before the minutes of measuring; replaced all-or-nothing (smc_gym.output)
    outputs = OutputSet(out.parent, tool="bench", targets=[out.name], legacy=[out.name])
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(desc="bench", unit="pair", file=sys.stderr, dynamic_ncols=True, leave=False)
        _TICK = bar.update
    try:
        text = to_markdown(run(args.repeats), args.repeats)
    finally:
        _TICK = None
        if bar is not None:
            bar.close()
    if not args.quiet:
        print(text)
    with outputs:
        outputs.write_text(out.name, text)
        outputs.commit()
    return 0


if __name__ == "__main__":
    sys.exit(cli_main(main))
