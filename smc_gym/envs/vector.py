"""Native batched version of TwoLinkTracking-v0: N arms advanced by one compiled (numba) call per step."""
from __future__ import annotations

import math
from typing import Any, Sequence

import numba

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..disturbances import NOISE_BLOCK
from numba.extending import register_jitable

from ..dynamics import ROTATION_LIMIT, _lumped, euler_step, rk4_step
from ..references import reference_columns
from ..scenarios import DEFAULT_SCENARIO, Scenario
from .render import render_arm
from .two_link_tracking import (FAILURE_ERROR, NON_FINITE_ACTION, NON_FINITE_STATE, OBS_DIM, SPEED_LIMIT,
                                check_reset_options, setup_task, spaces_of_one_env)

# The kernels use numba's numpy error model: no ZeroDivisionError checks (det M > 0 is guaranteed by
# ArmParams' validation), which makes the per-row step about 15% faster.
ADVANCED, BAD_ACTION, BAD_STATE, SPEED, SKIPPED = 0, 1, 2, 3, 4  #: row status codes of a step
FAILURE_NAMES = {BAD_ACTION: NON_FINITE_ACTION, BAD_STATE: NON_FINITE_STATE, SPEED: SPEED_LIMIT}
INFO_KEYS = ("tracking_error", "q", "dq", "torque", "disturbance", "saturated", "failure", "t")


@register_jitable
def _observe_row(obsT, i, q1, q2, dq1, dq2, noise, j, scale, ref):
    """Column i of the observation (the single env's layout): the measured state (plus noise block
    row j of row i; ``noise`` is None when the noise is off, which numba compiles away), the
    reference, the measured errors."""
    if noise is not None:
        q1 += noise[i, j, 0] * scale[0]
        q2 += noise[i, j, 1] * scale[1]
        dq1 += noise[i, j, 2] * scale[2]
        dq2 += noise[i, j, 3] * scale[3]
    r0, r1, r2, r3 = ref[0, i], ref[1, i], ref[2, i], ref[3, i]
    obsT[0, i], obsT[1, i], obsT[2, i], obsT[3, i] = q1, q2, dq1, dq2
    obsT[4, i], obsT[5, i], obsT[6, i], obsT[7, i] = r0, r1, r2, r3
    obsT[8, i], obsT[9, i] = ref[4, i], ref[5, i]
    obsT[10, i], obsT[11, i], obsT[12, i], obsT[13, i] = q1 - r0, q2 - r1, dq1 - r2, dq2 - r3


@numba.njit(cache=True, error_model="numpy")
def _observe_rows(x, noise_row, noise, scale, ref, rows, obsT):  # pragma: no cover - compiled
    """Observation columns of ``rows``; noise_row[i] is row i's noise block row."""
    for i in range(x.shape[1]):
        if rows[i]:
            _observe_row(obsT, i, x[0, i], x[1, i], x[2, i], x[3, i], noise, noise_row[i], scale, ref)


@numba.njit(cache=True, error_model="numpy")
def _step_rows(c, x, a, tau_max, d, h, n_sub, rk4, speed_limit, k, max_steps, skip,
               noise_row, noise, scale, ref_old, ref_new, obs_old, w_e, w_u, fail_per_step,
               x_new, obsT, info, reward, status, saturated, truncated):  # pragma: no cover - compiled
    """One control period of every row: the single env's step() compiled. Action check and clipping,
    zero-order-hold torque, ``n_sub`` integrator steps (the schemes of smc_gym.dynamics), failure
    checks, observation, reward, info columns (e1, e2, q1, q2, dq1, dq2, tau1, tau2, d1, d2).
    Rows in ``skip`` (autoreset) are left for the caller."""
    j_last = 6 * (n_sub - 1)
    for i in range(x.shape[1]):
        q1, q2, dq1, dq2 = x[0, i], x[1, i], x[2, i], x[3, i]
        a1, a2 = float(a[i, 0]), float(a[i, 1])
        t1 = t2 = 0.0
        sat = False
        if skip[i]:
            st = SKIPPED
        elif not (math.isfinite(a1) and math.isfinite(a2)):
            st = BAD_ACTION
        else:
            sat = not (-1.0 < a1 < 1.0 and -1.0 < a2 < 1.0)
            a1, a2 = min(max(a1, -1.0), 1.0), min(max(a2, -1.0), 1.0)
            t1, t2 = a1 * tau_max[0], a2 * tau_max[1]
            n1, n2, n3, n4 = q1, q2, dq1, dq2
            for j in range(n_sub):
                m = 6 * j
                dj = (d[m, i], d[m + 1, i], d[m + 2, i], d[m + 3, i], d[m + 4, i], d[m + 5, i])
                if rk4:
                    n1, n2, n3, n4 = rk4_step(c, n1, n2, n3, n4, t1, t2, dj, h, ROTATION_LIMIT)
                else:
                    n1, n2, n3, n4 = euler_step(c, n1, n2, n3, n4, t1, t2, dj, h)
            if not (math.isfinite(n1) and math.isfinite(n2) and math.isfinite(n3) and math.isfinite(n4)):
                st = BAD_STATE
            else:
                q1, q2, dq1, dq2 = n1, n2, n3, n4
                st = SPEED if (abs(dq1) > speed_limit or abs(dq2) > speed_limit) else ADVANCED
        status[i] = st
        saturated[i] = sat
        x_new[0, i], x_new[1, i], x_new[2, i], x_new[3, i] = q1, q2, dq1, dq2
        info[2, i], info[3, i], info[4, i], info[5, i] = q1, q2, dq1, dq2
        info[6, i], info[7, i] = t1, t2
        trunc = False
        if st == ADVANCED or st == SPEED:
            kk = k[i] + 1
            _observe_row(obsT, i, q1, q2, dq1, dq2, noise, noise_row[i], scale, ref_new)
            e1, e2 = q1 - ref_new[0, i], q2 - ref_new[1, i]
            info[8, i], info[9, i] = d[j_last + 4, i], d[j_last + 5, i]
            if st == ADVANCED:
                r = -(w_e * (e1 * e1 + e2 * e2) + w_u * (a1 * a1 + a2 * a2))
                trunc = kk >= max_steps
            else:
                r = -fail_per_step * (max_steps - kk + 1)
        else:  # skipped, or failed without advancing: the last state and observation stay
            kk = k[i]
            for row in range(OBS_DIM):
                obsT[row, i] = obs_old[row, i]
            e1, e2 = q1 - ref_old[0, i], q2 - ref_old[1, i]
            info[8, i], info[9, i] = d[0, i], d[1, i]
            r = 0.0 if st == SKIPPED else -fail_per_step * (max_steps - kk + 1)
        info[0, i], info[1, i] = e1, e2
        reward[i] = r
        truncated[i] = trunc


def _broadcast_rows(values, n: int) -> np.ndarray:
    """A read-only (len(values), n) view repeating ``values`` along the columns (stride 0); a cheaper
    np.broadcast_to for the hot loop."""
    v = np.array(values, dtype=np.float64)
    out = np.ndarray((v.shape[0], n), dtype=np.float64, buffer=v, strides=(8, 0))
    out.flags.writeable = False
    return out


class TwoLinkTrackingVectorEnv(VectorEnv):
    """N independent copies of :class:`~smc_gym.envs.TwoLinkTrackingEnv`, stepped as one batch.

    ``gym.make_vec("TwoLinkTracking-v0", num_envs=N, vectorization_mode="vector_entry_point",
    scenario="case1", **overrides)``. Everything the single env documents holds row by row: for the
    same seeds and actions, row i equals a single env reset with ``seed + i`` to rounding (tested to
    1e-12).

    - Seeds: ``reset(seed=s)`` seeds row i with ``s + i``; ``reset(seed=[s0, s1, ...])`` row by row.
      Each row has its own generator (disturbance parameters and measurement noise).
    - Initial states: ``reset(options={"q0": q0, "dq0": dq0})`` with shape (2,) for all rows or (N, 2).
    - Autoreset: Gymnasium's ``AutoresetMode.NEXT_STEP``: the step after a row ends resets that row
      (its action is ignored, reward 0, both flags False) and returns its first observation.
    - Infos: the single env's keys with a leading (N,) axis, each with Gymnasium's ``_key`` mask.
    - Attributes: ``arm``, ``nominal_arm``, ``tau_max``, ``dt``, ``scenario``, ``max_steps``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, scenario: str | Scenario = DEFAULT_SCENARIO,
                 render_mode: str | None = None, **overrides: Any):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        self.num_envs = N = num_envs
        sc = setup_task(self, scenario, render_mode, overrides)
        self.single_action_space, self.single_observation_space = spaces_of_one_env()
        self.action_space = batch_space(self.single_action_space, N)
        self.observation_space = batch_space(self.single_observation_space, N)
        # measurement noise blocks (N, NOISE_BLOCK, 4) and their scale; a (1, 1, 4) zero block when off
        self._noise_scale = sc.noise.scale() if sc.noise.enabled else np.zeros(4)
        self._noise = np.zeros((N, NOISE_BLOCK, 4) if sc.noise.enabled else (1, 1, 4))
        self._rngs = [seeding.np_random()[0] for _ in range(N)]
        self._q0 = np.tile(sc.q0, (N, 1)).astype(np.float64)
        self._dq0 = np.tile(sc.dq0, (N, 1)).astype(np.float64)
        self._x = np.concatenate([self._q0, self._dq0], axis=1).T.copy()  # (4, N): q1, q2, dq1, dq2
        self._k = np.zeros(N, np.int64)
        self._in_step: bool | None = True  #: all rows at the same step (None: unknown)
        self._autoreset = np.zeros(N, bool)
        self._obsT = np.zeros((OBS_DIM, N))
        self._dist_params = np.zeros((N, self.disturbance.n_params))
        self._no_noise = np.full(N, -1, np.int64)
        self._all = np.ones(N, bool)
        self._all.flags.writeable = False
        self._none = np.full(N, None, dtype=object)
        self._none.flags.writeable = False

    # --- Gymnasium VectorEnv API -----------------------------------------------------------------
    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict | None = None):
        N = self.num_envs
        if seed is not None:
            seeds = [seed + i for i in range(N)] if isinstance(seed, (int, np.integer)) else list(seed)
            if len(seeds) != N:
                raise ValueError(f"reset(seed=...): got {len(seeds)} seeds for num_envs={N}")
            self._rngs = [seeding.np_random(int(s))[0] for s in seeds]
        if options:
            check_reset_options(options)
            for name in ("q0", "dq0"):
                if name in options:
                    v = np.broadcast_to(np.asarray(options[name], np.float64), (N, 2)) \
                        if np.shape(options[name]) in ((2,), (N, 2)) else None
                    if v is None or not np.all(np.isfinite(v)):
                        raise ValueError(f"reset option {name}: expected finite values of shape (2,) or ({N}, 2), "
                                         f"got shape {np.shape(options[name])}")
                    setattr(self, f"_{name}", v.copy())
        else:
            self._q0 = np.tile(self.scenario.q0, (N, 1)).astype(np.float64)
            self._dq0 = np.tile(self.scenario.dq0, (N, 1)).astype(np.float64)
        self._reset_rows(self._all)
        return self._obsT.T, self._infos_at_reset(self._all)

    def step(self, actions):
        a = np.asarray(actions)
        N = self.num_envs
        if a.shape != (N, 2):
            raise ValueError(f"actions shape {a.shape}: expected ({N}, 2) in [-1, 1]")
        sc, w = self.scenario, self.scenario.reward
        reset_rows = self._autoreset.copy()
        any_reset = bool(reset_rows.any())
        t0 = self._time()
        h = self.dt / sc.substeps
        d = np.concatenate([self._stage_disturbance(t0 + i * h, h) for i in range(sc.substeps)]) \
            if sc.substeps > 1 else self._stage_disturbance(t0, h)
        x_new, obsT, info = np.empty((4, N)), np.empty((OBS_DIM, N)), np.empty((10, N))
        reward, status = np.empty(N), np.empty(N, np.int8)
        saturated, truncated = np.empty(N, bool), np.empty(N, bool)
        _step_rows(_lumped(self.arm.params), self._x, a, self.tau_max, d, h, sc.substeps,
                   sc.integrator == "rk4", sc.max_joint_speed, self._k, self.max_steps, reset_rows,
                   self._noise_rows(1), self._noise_or_none, self._noise_scale, self._reference_rows(t0), self._reference_rows(
                       t0 + self.dt if isinstance(t0, float) else (self._k + 1) * self.dt),
                   self._obsT, w.error_weight, w.torque_weight, w.error_weight * FAILURE_ERROR,
                   x_new, obsT, info, reward, status, saturated, truncated)
        self._x, self._obsT = x_new, obsT
        failure = self._none
        if not status.any():  # every row advanced normally (the common case)
            self._k += 1
            terminated = np.zeros(N, bool)
        else:
            advanced = (status == ADVANCED) | (status == SPEED)
            self._k += advanced
            self._in_step = None  # recomputed on demand by _time()
            terminated = (status == BAD_ACTION) | (status == BAD_STATE) | (status == SPEED)
            if terminated.any():
                failure = np.array([FAILURE_NAMES.get(int(s_)) for s_ in status], dtype=object)
            if any_reset:
                self._reset_rows(reset_rows)
        if self._noise.shape[1] > 1:  # after using a block's last row, draw the next block
            for i in np.flatnonzero(self._k % NOISE_BLOCK == NOISE_BLOCK - 1):
                if status[i] in (ADVANCED, SPEED):
                    self._noise[i] = self._rngs[i].standard_normal((NOISE_BLOCK, 4))
        self._autoreset = terminated | truncated
        v = info.T
        infos = {"tracking_error": v[:, 0:2], "q": v[:, 2:4], "dq": v[:, 4:6], "torque": v[:, 6:8],
                 "disturbance": v[:, 8:10], "saturated": saturated, "failure": failure,
                 "t": self._k * self.dt}
        for key in INFO_KEYS:
            infos["_" + key] = self._all
        # self._obsT is a fresh array every step (never written in place later): its transpose is safe
        return self._obsT.T, reward, terminated, truncated, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        q_d = self.reference.batch(self._k * self.dt)[0]
        return tuple(render_arm(self._x[0:2, i], q_d[i]) for i in range(self.num_envs))

    # --- internals -------------------------------------------------------------------------------
    def _stage_disturbance(self, t, h: float) -> np.ndarray:
        """tau_d at the stage times t, t + h/2, t + h as (6, N) rows (d1, d2 at each)."""
        cols = [c for tt in (t, t + 0.5 * h, t + h) for c in self.disturbance.columns(tt)]
        if isinstance(cols[0], float):  # one time for all rows: evaluate once, broadcast
            return _broadcast_rows(cols, self.num_envs)
        return np.stack([np.broadcast_to(c, (self.num_envs,)) for c in cols])

    @property
    def _noise_or_none(self):
        return self._noise if self._noise.shape[1] > 1 else None

    def _noise_rows(self, ahead: int) -> np.ndarray:
        """Each row's noise block row for the observation at step k + ahead (unused: noise off)."""
        if self._noise.shape[1] == 1:
            return self._no_noise
        return (self._k + ahead) % NOISE_BLOCK

    def _reference_rows(self, t) -> np.ndarray:
        """(qd1, qd2, dqd1, dqd2, ddqd1, ddqd2) at time(s) t as (6, N) rows (a broadcast view when t
        is one float)."""
        cols = reference_columns(self.reference, t)
        if isinstance(t, float):
            return _broadcast_rows(cols, self.num_envs)
        return np.stack(cols)

    def _time(self):
        """Time of every row [s]: one float while all rows are in step (the common case, which lets
        the reference and disturbance be evaluated once), else an (N,) array."""
        k = self._k
        if self._in_step is None:
            self._in_step = bool(k.min() == k.max())
        return float(k[0] * self.dt) if self._in_step else k * self.dt

    def _reset_rows(self, rows: np.ndarray) -> None:
        """Initial state, disturbance parameters, noise block and first observation of ``rows``
        (the single env's reset, with the same draw order)."""
        self._x[:, rows] = np.concatenate([self._q0, self._dq0], axis=1).T[:, rows]
        self._k[rows] = 0
        self._in_step = None
        self._autoreset[rows] = False
        for i in np.flatnonzero(rows):
            self._dist_params[i] = self.disturbance.sample(self._rngs[i])
            if self._noise.shape[1] > 1:
                self._noise[i] = self._rngs[i].standard_normal((NOISE_BLOCK, 4))
        self.disturbance.set_params(self._dist_params)
        obsT = self._obsT.copy()
        _observe_rows(self._x, self._noise_rows(0), self._noise_or_none, self._noise_scale,
                      self._reference_rows(self._time()), rows, obsT)
        self._obsT = obsT

    def _infos_at_reset(self, rows: np.ndarray) -> dict:
        infos = {"q": self._x[0:2].T.copy(), "dq": self._x[2:4].T.copy(), "t": self._k * self.dt}
        for key in list(infos):
            infos["_" + key] = rows.copy()
        return infos
