"""Native batched version of TwoLinkTracking-v0: N arms advanced in one numpy call per step."""
from __future__ import annotations

import math
from typing import Any, Sequence

import numba

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..disturbances import NOISE_BLOCK, make_disturbance
from ..dynamics import ROTATION_LIMIT, _lumped, euler_step, rk4_step
from ..references import make_reference, reference_columns
from ..scenarios import DEFAULT_SCENARIO, Scenario, load_scenario
from .render import render_arm
from .two_link_tracking import FAILURE_ERROR, OBS_DIM

ADVANCED, BAD_ACTION, BAD_STATE, SPEED, SKIPPED = 0, 1, 2, 3, 4  #: row status codes of a step
FAILURE_NAMES = {BAD_ACTION: "non-finite action", BAD_STATE: "non-finite state", SPEED: "joint speed limit"}
INFO_KEYS = ("tracking_error", "q", "dq", "torque", "disturbance", "saturated", "failure", "t")


@numba.njit(cache=True)
def _advance(c, x, a, tau_max, d, h, n_sub, rk4, speed_limit, skip, x_new, tau, status, saturated):
    """One control period for every row, the single env's step() logic compiled: action check and
    clipping, zero-order-hold torque, ``n_sub`` integrator steps of the arm (the schemes of
    smc_gym.dynamics), failure checks. Writes x_new (4, N), tau (2, N) [N m], status, saturated."""
    for i in range(x.shape[1]):
        q1, q2, dq1, dq2 = x[0, i], x[1, i], x[2, i], x[3, i]
        x_new[0, i], x_new[1, i], x_new[2, i], x_new[3, i] = q1, q2, dq1, dq2
        tau[0, i] = tau[1, i] = 0.0
        saturated[i] = False
        if skip[i]:  # autoreset row: reset by the caller
            status[i] = SKIPPED
            continue
        a1, a2 = float(a[i, 0]), float(a[i, 1])
        if not (math.isfinite(a1) and math.isfinite(a2)):
            status[i] = BAD_ACTION
            continue
        saturated[i] = not (-1.0 < a1 < 1.0 and -1.0 < a2 < 1.0)
        t1 = min(max(a1, -1.0), 1.0) * tau_max[0]
        t2 = min(max(a2, -1.0), 1.0) * tau_max[1]
        tau[0, i], tau[1, i] = t1, t2
        for j in range(n_sub):
            k = 6 * j
            if rk4:
                dj = (d[k, i], d[k + 1, i], d[k + 2, i], d[k + 3, i], d[k + 4, i], d[k + 5, i])
                q1, q2, dq1, dq2 = rk4_step(c, q1, q2, dq1, dq2, t1, t2, dj, h, ROTATION_LIMIT)
            else:
                dj = (d[k, i], d[k + 1, i], d[k + 2, i], d[k + 3, i], d[k + 4, i], d[k + 5, i])
                q1, q2, dq1, dq2 = euler_step(c, q1, q2, dq1, dq2, t1, t2, dj, h)
        if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(dq1) and math.isfinite(dq2)):
            status[i] = BAD_STATE
            continue
        x_new[0, i], x_new[1, i], x_new[2, i], x_new[3, i] = q1, q2, dq1, dq2
        status[i] = SPEED if (abs(dq1) > speed_limit or abs(dq2) > speed_limit) else ADVANCED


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
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: allowed: None, 'rgb_array'")
        self.num_envs = N = num_envs
        self.render_mode = render_mode
        self.scenario = sc = load_scenario(scenario, **overrides)
        self.arm = sc.plant()
        nominal = sc.nominal()
        self.nominal_arm = self.arm if nominal == self.arm else nominal
        self.dt = sc.dt
        self.max_steps = sc.max_steps
        self.tau_max = np.array(sc.tau_max)
        self.reference = make_reference(sc.reference)
        self.disturbance = make_disturbance(sc.disturbance)
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float64)
        self.action_space = batch_space(self.single_action_space, N)
        self.observation_space = batch_space(self.single_observation_space, N)
        self._noise_scale = sc.noise.scale() if sc.noise.enabled else None
        self._rngs = [seeding.np_random()[0] for _ in range(N)]
        self._q0 = np.tile(sc.q0, (N, 1)).astype(np.float64)
        self._dq0 = np.tile(sc.dq0, (N, 1)).astype(np.float64)
        self._x = np.concatenate([self._q0, self._dq0], axis=1).T.copy()  # (4, N): q1, q2, dq1, dq2
        self._k = np.zeros(N, np.int64)
        self._in_step: bool | None = True  #: all rows at the same step (None: unknown)
        self._autoreset = np.zeros(N, bool)
        self._obsT = np.zeros((OBS_DIM, N))
        self._noise = np.zeros((N, NOISE_BLOCK, 4))
        self._dist_params = np.zeros((N, self.disturbance.n_params))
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
            unknown = set(options) - {"q0", "dq0"}
            if unknown:
                raise ValueError(f"reset options: unknown key {sorted(unknown)[0]!r}; allowed: q0, dq0")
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
        sc = self.scenario
        reset_rows = self._autoreset.copy()
        any_reset = bool(reset_rows.any())
        t0 = self._time()
        h = self.dt / sc.substeps
        d = np.concatenate([self._stage_disturbance(t0 + i * h, h) for i in range(sc.substeps)]) \
            if sc.substeps > 1 else self._stage_disturbance(t0, h)
        x_new = np.empty_like(self._x)
        tau = np.empty((2, N))
        status = np.empty(N, np.int8)
        saturated = np.empty(N, bool)
        _advance(_lumped(self.arm.params), self._x, a, self.tau_max, d, h, sc.substeps,
                 sc.integrator == "rk4", sc.max_joint_speed, reset_rows, x_new, tau, status, saturated)
        self._x = x_new
        all_ok = not status.any()
        advanced = self._all if all_ok else (status == ADVANCED) | (status == SPEED)
        self._k = self._k + advanced
        if not (all_ok and self._in_step):
            self._in_step = None  # recomputed on demand by _time()
        if any_reset:
            self._reset_rows(reset_rows, observe=False)
        t = self._time()
        ref = self._observe(advanced if all_ok else advanced | reset_rows)

        q1, q2 = x_new[0], x_new[1]
        e1, e2 = q1 - ref[0], q2 - ref[1]
        w = sc.reward
        a1, a2 = tau[0] / self.tau_max[0], tau[1] / self.tau_max[1]
        rewards = -(w.error_weight * (e1 * e1 + e2 * e2) + w.torque_weight * (a1 * a1 + a2 * a2))
        failure = self._none
        if all_ok:
            terminated = np.zeros(N, bool)
            truncated = self._k >= self.max_steps
        else:
            failed = (status == BAD_ACTION) | (status == BAD_STATE) | (status == SPEED)
            if failed.any():
                failure = np.array([FAILURE_NAMES.get(int(s_)) for s_ in status], dtype=object)
                steps_left = self.max_steps - self._k + 1
                rewards = np.where(failed, -w.error_weight * FAILURE_ERROR * steps_left, rewards)
            rewards = np.where(reset_rows, 0.0, rewards)
            terminated = failed
            truncated = (self._k >= self.max_steps) & ~failed & ~reset_rows
        self._autoreset = terminated | truncated
        d1, d2 = self.disturbance.columns(t)
        cols = np.empty((10, N))
        cols[0], cols[1], cols[2:6], cols[6:8], cols[8], cols[9] = e1, e2, x_new, tau, d1, d2
        v = cols.T
        infos = {"tracking_error": v[:, 0:2], "q": v[:, 2:4], "dq": v[:, 4:6], "torque": v[:, 6:8],
                 "disturbance": v[:, 8:10], "saturated": saturated, "failure": failure,
                 "t": np.full(N, t) if isinstance(t, float) else t}
        for key in INFO_KEYS:
            infos["_" + key] = self._all
        # self._obsT is a fresh array every step (never written in place), so its transpose is safe
        return self._obsT.T, rewards, terminated, truncated, infos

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
            return np.broadcast_to(np.array(cols)[:, None], (6, self.num_envs))
        return np.stack([np.broadcast_to(c, (self.num_envs,)) for c in cols])

    def _time(self):
        """Time of every row [s]: one float while all rows are in step (the common case, which lets
        the reference and disturbance be evaluated once), else an (N,) array."""
        k = self._k
        if self._in_step is None:
            self._in_step = bool(k.min() == k.max())
        return float(k[0] * self.dt) if self._in_step else k * self.dt

    def _reset_rows(self, rows: np.ndarray, observe: bool = True) -> None:
        """Initial state, disturbance parameters and noise block for ``rows`` (same draw order as
        the single env's reset)."""
        self._x[:, rows] = np.concatenate([self._q0, self._dq0], axis=1).T[:, rows]
        self._k[rows] = 0
        self._in_step = None
        self._autoreset[rows] = False
        for i in np.flatnonzero(rows):
            self._dist_params[i] = self.disturbance.sample(self._rngs[i])
            if self._noise_scale is not None:
                self._noise[i] = self._rngs[i].standard_normal((NOISE_BLOCK, 4))
        self.disturbance.set_params(self._dist_params)
        if observe:
            self._observe(rows)

    def _observe(self, rows: np.ndarray):
        """Write the observations of ``rows`` into self._obsT (14, N) (with measurement noise if
        enabled); returns the reference columns (qd1, qd2, dqd1, dqd2, ddqd1, ddqd2)."""
        x = self._x
        if self._noise_scale is not None:
            idx = self._k % NOISE_BLOCK
            for i in np.flatnonzero(rows & (idx == 0) & (self._k > 0)):
                self._noise[i] = self._rngs[i].standard_normal((NOISE_BLOCK, 4))
            x = x + (self._noise[np.arange(self.num_envs), idx] * self._noise_scale).T
        ref = reference_columns(self.reference, self._time())
        obsT = np.empty((OBS_DIM, self.num_envs))
        obsT[0:4] = x
        for j in range(6):
            obsT[4 + j] = ref[j]
        obsT[10] = x[0] - ref[0]
        obsT[11] = x[1] - ref[1]
        obsT[12] = x[2] - ref[2]
        obsT[13] = x[3] - ref[3]
        if rows is self._all or rows.all():
            self._obsT = obsT
        else:
            self._obsT = np.where(rows, obsT, self._obsT)
        return ref

    def _infos_at_reset(self, rows: np.ndarray) -> dict:
        infos = {"q": self._x[0:2].T.copy(), "dq": self._x[2:4].T.copy(), "t": self._k * self.dt}
        for key in list(infos):
            infos["_" + key] = rows.copy()
        return infos
