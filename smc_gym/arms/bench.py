"""Speed rows of ArmTracking-v0 on the Panda against Gymnasium's Pusher-v5 (a 7-joint MuJoCo arm), in one
process, through the envs (observation, reward, reference, info: the whole step).

    python -m smc_gym.bench   # these rows are part of the project's bench

Rows (issue 24, item 5), both against ``gym.make("Pusher-v5")``'s steps/s (gym.make's default wrappers,
a constant zero action; Pusher-v5 advances MuJoCo 5 x 10 ms per step):

- Panda single env: ``gym.make("ArmTracking-v0", arm="panda")`` steps/s (RK4 at dt = 1 ms, a zero action,
  resets when an episode ends), target >= 2;
- Panda vector env, N = 1024: ``gym.make_vec("ArmTracking-v0", num_envs=1024,
  vectorization_mode="vector_entry_point", arm="panda")`` row-steps/s, target >= 15.

Best of ``repeats`` alternating runs of ours and the reference, as in smc_gym.bench; the rows need mujoco
(the dev extra) for Pusher-v5 and are skipped without it.
"""
from __future__ import annotations

import sys
import time

import gymnasium as gym
import numpy as np

N_SINGLE = 10_000
N_ROWS = 1024
ROW_STEPS = 50
PUSHER_STEPS = 5_000
ENV_ID = "ArmTracking-v0"


def _time_vector(rows: int, steps: int) -> float:
    """Seconds for ``steps`` steps of the Panda vector env of ``rows`` rows, a zero action (compiled outside the
    clock by a first step)."""
    venv = gym.make_vec(ENV_ID, num_envs=rows, vectorization_mode="vector_entry_point", arm="panda")
    venv.reset(seed=0)
    a = np.zeros((rows, 7), np.float32)
    step = venv.step
    step(a)
    t = time.perf_counter()
    for _ in range(steps):
        step(a)
    return time.perf_counter() - t


def arm_rows(repeats: int, best_pair, time_single) -> list[dict]:
    """The rows, in smc_gym.bench's format; ``best_pair(ours, ref, repeats)`` -> best times and
    ``time_single(env_id, action, n, **kwargs)`` -> seconds for n steps of a gym.make env (smc_gym.bench's)."""
    try:
        import mujoco  # noqa: F401
    except ImportError as exc:
        print(f"arm rows skipped (Pusher-v5 needs mujoco, the dev extra): {exc}", file=sys.stderr)
        return []
    import smc_gym  # noqa: F401  (registers ArmTracking-v0)

    def _time_pusher() -> float:  # a constant (zero) action, as the bench's other single-env rows
        return time_single("Pusher-v5", np.zeros(7, np.float32), PUSHER_STEPS)

    a7 = np.zeros(7, np.float32)
    time_single(ENV_ID, a7, 10, arm="panda")  # compiled (or loaded from the cache) outside the clock
    t_ours, t_ref = best_pair(lambda: time_single(ENV_ID, a7, N_SINGLE, arm="panda"), _time_pusher, repeats)
    rows = [dict(what="ArmTracking-v0 Panda (7 joints) single env, RK4 at 1 ms, steps/s",
                 ours=N_SINGLE / t_ours, reference="Pusher-v5", ref=PUSHER_STEPS / t_ref,
                 ratio=(N_SINGLE / t_ours) / (PUSHER_STEPS / t_ref), target=2.0)]
    t_ours, t_ref = best_pair(lambda: _time_vector(N_ROWS, ROW_STEPS), _time_pusher, repeats)
    rows.append(dict(what=f"ArmTracking-v0 Panda vector env (N={N_ROWS}), RK4 at 1 ms, row-steps/s",
                     ours=N_ROWS * ROW_STEPS / t_ours, reference="Pusher-v5", ref=PUSHER_STEPS / t_ref,
                     ratio=(N_ROWS * ROW_STEPS / t_ours) / (PUSHER_STEPS / t_ref), target=15.0,
                     why="the vector env runs at its RK4 kernel's own speed (rk4_rows on the same rows as fast); "
                         "it needs a faster forward dynamics (ABA, or RNEA/CRBA sharing the joint transforms; "
                         "docs/arms.md, Speed)"))
    return rows
