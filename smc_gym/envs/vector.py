"""Native batched version of TwoLinkTracking-v0: N arms advanced in one numpy call per step."""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..disturbances import NOISE_BLOCK, make_disturbance
from ..dynamics import step_batched
from ..references import make_reference
from ..scenarios import DEFAULT_SCENARIO, Scenario, load_scenario
from .render import render_arm
from .two_link_tracking import FAILURE_ERROR, OBS_DIM

INFO_KEYS = ("tracking_error", "q", "dq", "torque", "disturbance", "saturated", "failure", "t")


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
        self._q = np.tile(sc.q0, (N, 1)).astype(np.float64)
        self._dq = np.tile(sc.dq0, (N, 1)).astype(np.float64)
        self._q0, self._dq0 = self._q.copy(), self._dq.copy()
        self._k = np.zeros(N, np.int64)
        self._autoreset = np.zeros(N, bool)
        self._obs = np.zeros((N, OBS_DIM))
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
        return self._obs.copy(), self._infos_at_reset(self._all)

    def step(self, actions):
        a = np.asarray(actions)
        N = self.num_envs
        if a.shape != (N, 2):
            raise ValueError(f"actions shape {a.shape}: expected ({N}, 2) in [-1, 1]")
        sc = self.scenario
        a = a.astype(np.float64)
        reset_rows = self._autoreset.copy()
        finite_a = np.isfinite(a).all(axis=1)
        saturated = ~((-1.0 < a) & (a < 1.0)).all(axis=1) & finite_a
        a = np.clip(np.where(finite_a[:, None], a, 0.0), -1.0, 1.0)
        tau = a * self.tau_max
        t0 = self._k * self.dt
        h = self.dt / sc.substeps
        q, dq = self._q, self._dq
        for i in range(sc.substeps):
            q, dq = step_batched(self.arm, q, dq, tau, t0 + i * h, h, self.disturbance.batch, sc.integrator)
        finite_x = np.isfinite(q).all(axis=1) & np.isfinite(dq).all(axis=1)
        ok = finite_a & finite_x & ~reset_rows
        self._q = np.where(ok[:, None], q, self._q)
        self._dq = np.where(ok[:, None], dq, self._dq)
        self._k = self._k + ok
        t = self._k * self.dt
        obs_rows = ok | reset_rows
        if reset_rows.any():
            self._reset_rows(reset_rows, observe=False)
        self._observe(obs_rows)

        q, dq = self._q, self._dq
        e = q - self.reference.batch(t)[0]
        w = sc.reward
        rewards = -(w.error_weight * (e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1])
                    + w.torque_weight * (a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1]))
        speed = (np.abs(dq) > sc.max_joint_speed).any(axis=1) & ok
        failed = (~finite_a | ~finite_x | speed) & ~reset_rows
        failure = self._none
        if failed.any():
            failure = np.full(N, None, dtype=object)
            failure[~finite_x] = "non-finite state"
            failure[~finite_a] = "non-finite action"
            failure[speed] = "joint speed limit"
            failure[reset_rows] = None
            steps_left = self.max_steps - self._k + 1
            rewards = np.where(failed, -w.error_weight * FAILURE_ERROR * steps_left, rewards)
        rewards = np.where(reset_rows, 0.0, rewards)
        terminated = failed
        truncated = (self._k >= self.max_steps) & ~failed & ~reset_rows
        self._autoreset = terminated | truncated
        tau = np.where(reset_rows[:, None], 0.0, tau)
        infos = {"tracking_error": e, "q": q.copy(), "dq": dq.copy(), "torque": tau,
                 "disturbance": self.disturbance.batch(t), "saturated": saturated & ~reset_rows,
                 "failure": failure, "t": t}
        for key in INFO_KEYS:
            infos["_" + key] = self._all
        return self._obs.copy(), rewards, terminated, truncated, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        q_d = self.reference.batch(self._k * self.dt)[0]
        return tuple(render_arm(self._q[i], q_d[i]) for i in range(self.num_envs))

    # --- internals -------------------------------------------------------------------------------
    def _reset_rows(self, rows: np.ndarray, observe: bool = True) -> None:
        """Initial state, disturbance parameters and noise block for ``rows`` (same draw order as
        the single env's reset)."""
        self._q[rows] = self._q0[rows]
        self._dq[rows] = self._dq0[rows]
        self._k[rows] = 0
        self._autoreset[rows] = False
        for i in np.flatnonzero(rows):
            self._dist_params[i] = self.disturbance.sample(self._rngs[i])
            if self._noise_scale is not None:
                self._noise[i] = self._rngs[i].standard_normal((NOISE_BLOCK, 4))
        self.disturbance.set_params(self._dist_params)
        if observe:
            self._observe(rows)

    def _observe(self, rows: np.ndarray) -> None:
        """Write the observations of ``rows`` into self._obs (with measurement noise if enabled)."""
        q, dq = self._q, self._dq
        if self._noise_scale is not None:
            idx = self._k % NOISE_BLOCK
            for i in np.flatnonzero(rows & (idx == 0) & (self._k > 0)):
                self._noise[i] = self._rngs[i].standard_normal((NOISE_BLOCK, 4))
            n = self._noise[np.arange(self.num_envs), idx] * self._noise_scale
            q, dq = q + n[:, :2], dq + n[:, 2:]
        qd, dqd, ddqd = self.reference.batch(self._k * self.dt)
        obs = np.concatenate([q, dq, qd, dqd, ddqd, q - qd, dq - dqd], axis=1)
        if rows is self._all or rows.all():
            self._obs = obs
        else:
            self._obs[rows] = obs[rows]

    def _infos_at_reset(self, rows: np.ndarray) -> dict:
        infos = {"q": self._q.copy(), "dq": self._dq.copy(), "t": self._k * self.dt}
        for key in list(infos):
            infos["_" + key] = rows.copy()
        return infos
