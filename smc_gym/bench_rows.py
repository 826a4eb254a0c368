"""The speed benchmark's rows: each timing (single env, vector env and its features, closed loop, tuning,
PPO, peak memory) measured against Gymnasium's own environments, alternating ours and the reference and
keeping the best of ``repeats``. The CLI and the rows' meaning: :mod:`smc_gym.bench`.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import smc_gym  # noqa: F401  (registers the env)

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


def _time_closed_loop(policy_name: str) -> float:
    """One 10 s case1 episode of ``policy_name`` on the single env, predict and step per control period."""
    from .policies import make_policy

    env = gym.make("TwoLinkTracking-v0")
    policy = make_policy(policy_name, env)
    obs, _ = env.reset(seed=0)
    state = None
    t = time.perf_counter()
    for _ in range(env.unwrapped.max_steps):
        action, state = policy.predict(obs, state=state, deterministic=True)
        obs, *_ = env.step(action)
    return time.perf_counter() - t


N_BATCH_STEPS = 1000  #: control periods of the batched closed-loop rows (1 s of case1)


def _time_batch(policy_name: str, plants: bool = False) -> float:
    """:func:`smc_gym.closed_loop.closed_loop` of ``policy_name`` on N_VEC case1 rows for N_BATCH_STEPS
    periods, its reset and every metric included (the fused loop where it applies: smc_gym.fused_loop);
    ``plants``: one plant per row."""
    from .closed_loop import closed_loop
    from .dynamics import PRESETS
    from .policies import make_policy

    env = gym.make_vec("TwoLinkTracking-v0", num_envs=N_VEC, vectorization_mode="vector_entry_point")
    # one plant per row (per-parameter scales keep p1 p2 > p3^2 for these factors)
    options = {"p": PRESETS["heavy"].as_array() * PLANT_SCALES} if plants else None
    policy = make_policy(policy_name, env)
    closed_loop(env, policy, seeds=range(N_VEC), options=options, steps=2)  # compiled before the clock
    t = time.perf_counter()
    closed_loop(env, policy, seeds=range(N_VEC), options=options, steps=N_BATCH_STEPS)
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
                ratio=(_tuning_steps(N_BATCHED) / t_ours) / (N_VEC * 200 / t_ref), target=0.2,
                why="the compiled evaluation alone runs near the batched closed loop's own ratio (the rows above); "
                    "the rest is the sampler's and the study's Python (docs/design.md section 6)")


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


_RSS_PROBE = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
              "subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL); "
              "print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def _probe(module: str, *args: str) -> tuple[float, float]:
    """(peak resident set size [MB], wall time [s]) of ``python -m module args --out <temp dir>``: the
    largest of its processes (getrusage RUSAGE_CHILDREN of a probe process that runs only that command;
    ru_maxrss in KB on Linux), its start-up (imports, kernel cache loads) included."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory(prefix="smc-gym-bench-") as d:
        cmd = [sys.executable, "-c", _RSS_PROBE, sys.executable, "-m", module, *args, "--out", d]
        wall, rss = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split()[-2:]
    return int(rss) / 1024, float(wall)


N_STUDY = 1000  #: trials of the study row (issue 23: a 1,000-trial study on light-arm within 60 s on 2 cores)


def _rss_rows() -> list[dict]:
    """Peak RSS of the default leaderboard run and of a 1,000-trial study (``--sampler nsga2 --jobs 2``:
    population 128, the 2 cores), and that study's wall time against its target (run once each)."""
    tune = ("--controller", "proposed", "--scenarios", "light-arm", "--trials", str(N_STUDY), "--sampler", "nsga2",
            "--jobs", "2", "--no-progress")
    rss_study, wall = _probe("smc_gym.tune", *tune)
    what = f"{N_STUDY}-trial study (python -m smc_gym.tune --scenarios light-arm --sampler nsga2 --jobs 2)"
    return [dict(what="peak RSS [MB], default leaderboard run (python -m smc_gym.evaluate, largest process)",
                 ours=_probe("smc_gym.evaluate", "--quiet")[0], reference="-", ref=None, ratio=None, target=None),
            dict(what=f"peak RSS [MB], {what}, largest process", ours=rss_study, reference="-", ref=None,
                 ratio=None, target=None),
            dict(what=f"wall time [s] of the {what}", ours=wall, reference="-", ref=None, ratio=None, target=60.0,
                 at_most=True)]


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
    t_ours, t_ref = _best_pair(lambda: _time_closed_loop("proposed"),
                               lambda: _time_single("Acrobot-v1", 1, N_SINGLE), repeats)
    rows.append(dict(what="closed loop: proposed, 10 s case1 episode, steps/s", ours=N_SINGLE / t_ours,
                     reference="Acrobot-v1 (10,000 steps)", ref=N_SINGLE / t_ref, ratio=t_ref / t_ours,
                     target=1 / 3))
    rows += _batch_rows(repeats, ac)
    t_ours, t_ref = _best_pair(_time_tuning, lambda: _time_vector("CartPole-v1", ac, 200), min(repeats, 2))
    rows.append(dict(what=f"tuning: proposed on light-arm, trials/s ({N_TRIALS} trials, batches of 32, 1 worker; "
                          "ratio of env-steps/s)", ours=N_TRIALS / t_ours, reference="CartPole-v1 vector",
                     ref=N_VEC * 200 / t_ref, ratio=(_tuning_steps() / t_ours) / (N_VEC * 200 / t_ref), target=None))
    rows.append(_batched_tuning_row(repeats))
    rows += _ppo_rows(repeats)
    rows += _rss_rows()
    return rows


def _batch_rows(repeats: int, ac) -> list[dict]:
    """The batched closed loop (closed_loop(), reset and metrics included) against CartPole's vector env
    over as many env-steps: proposed on one plant and on N_VEC plants (target 0.45, issue 23), computed
    torque on N_VEC plants (a law of a few multiplies: what the fused loop costs beside the plant)."""
    rows, n = [], N_VEC * N_BATCH_STEPS
    why = ("libm-bound: the proposed law costs about 20 libm calls a row and step (five powers and an arctan2 per "
           "joint, the nominal model's trigonometry), about twice the plant's RK4 step (docs/design.md section 6)")
    for name, plants, target in (("proposed", False, None), ("proposed", True, 0.45), ("computed-torque", True, None)):
        t_ours, t_ref = _best_pair(lambda p=name, pl=plants: _time_batch(p, pl),
                                   lambda: _time_vector("CartPole-v1", ac, N_BATCH_STEPS), repeats)
        where = f"{N_VEC} different plants" if plants else f"N={N_VEC}"
        rows.append(dict(what=f"closed loop (closed_loop(), {N_BATCH_STEPS} steps, metrics included): {name} + "
                              f"vector env, {where}, env-steps/s", ours=n / t_ours, reference="CartPole-v1 vector",
                         ref=n / t_ref, ratio=t_ref / t_ours, target=target, why=why if target else ""))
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
