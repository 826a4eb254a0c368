"""Stable-Baselines3 VecEnv over the native vector env: SB3's autoreset semantics, one compiled step.

    from smc_gym.envs.sb3_vec_env import make_sb3_vec_env
    venv = make_sb3_vec_env("case1", n_envs=8, seed=0, horizon=2.0)   # seeded like make_vec_env
    model = stable_baselines3.PPO("MlpPolicy", venv).learn(100_000)

:class:`TrackingVecEnv` gives what ``DummyVecEnv([lambda: gym.make("TwoLinkTracking-v0", ...)] * n)``
gives (single envs without Monitor), row for row:

- ``step`` returns (obs (N, 14) float64, rewards (N,) float32, dones (N,) bool, infos: a list of N
  dicts). A row whose episode ended (terminated or truncated) is reset inside that step: its
  observation is the new episode's first one, ``infos[i]["terminal_observation"]`` the last one of
  the ended episode, and ``infos[i]["TimeLimit.truncated"]`` is ``truncated and not terminated`` (on
  every row, as DummyVecEnv sets it). The other info keys are the single env's step info
  (``tracking_error``, ``q``, ``dq``, ``torque``, ``disturbance``, ``saturated``, ``failure``, ``t``);
  the new episode's reset info is in ``reset_infos[i]``.
- Seeds: ``seed(s)`` then ``reset()`` resets row i with ``s + i`` (DummyVecEnv's rule); later resets
  continue each row's generator. ``set_options`` applies to the next ``reset()`` only, one dict for
  every row or a list of N dicts with the same keys (stacked into the vector env's per-row options).
- Rows equal the single envs to rounding (tested to 1e-12, tests/envs/test_sb3_vec_env.py); rewards are
  float32 as in DummyVecEnv's buffer.
- ``get_attr`` / ``env_method``: the vector env's attributes and methods, the same object for each
  index (every row shares scenario, arm, dt, tau_max, ...); ``get_attr("plant")`` is row i's p1..p5.
  ``set_attr`` sets the vector env's attribute, for all rows at once only. ``env_is_wrapped`` is
  False (no per-row wrappers: use VecMonitor, VecNormalize, ... on top).
- ``render()``: the rows' frames tiled (``render_mode="rgb_array"``).

Per-env gym wrappers (Monitor, the training aids of :mod:`smc_gym.rl.residual`) cannot sit under it;
``VecMonitor`` gives Monitor's ``episode`` infos.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from ..scenarios import DEFAULT_SCENARIO, Scenario
from .vector import TwoLinkTrackingVectorEnv

#: the registered TimeLimit of TwoLinkTracking-v0 (what gym.make applies; smc_gym/__init__.py)
REGISTERED_MAX_EPISODE_STEPS = 10_000
_STEP_KEYS = ("tracking_error", "q", "dq", "torque", "disturbance")  #: the (N, 2) step infos


class TrackingVecEnv(VecEnv):
    """SB3 VecEnv of N TwoLinkTracking rows stepped by one :class:`TwoLinkTrackingVectorEnv` call.

    Arguments as the vector env's: ``num_envs``, ``scenario``, ``render_mode``, ``max_episode_steps``
    (default: the registered 10,000, as gym.make; None: the scenario's horizon only) and the
    scenario overrides."""

    def __init__(self, num_envs: int = 1, scenario: str | Scenario = DEFAULT_SCENARIO,
                 render_mode: str | None = None, max_episode_steps: int | None = REGISTERED_MAX_EPISODE_STEPS,
                 **overrides: Any):
        self.venv = TwoLinkTrackingVectorEnv(num_envs, scenario, render_mode=render_mode,
                                             max_episode_steps=max_episode_steps, **overrides)
        super().__init__(self.venv.num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self.metadata["render_fps"] = self.venv.metadata["render_fps"]
        self._actions: np.ndarray | None = None

    # --- VecEnv API ------------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else self._seeds
        if seeds is not None and any(s is None for s in seeds):
            raise ValueError(f"seeds {seeds}: give every row a seed or none (seed(s) seeds row i with s + i)")
        obs, _ = self.venv.reset(seed=seeds, options=self._stacked_options())
        self.reset_infos = [self.venv._row_reset_info(i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, reward, terminated, truncated, vinfos = self.venv.step(self._actions)
        dones = terminated | truncated
        infos = self._step_infos(vinfos, terminated, truncated)
        if dones.any():
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = obs[i].copy()
            obs = self.venv._reset_ended_rows(dones)
            for i in np.flatnonzero(dones):
                self.reset_infos[i] = self.venv._row_reset_info(i)
        return obs.copy(), reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return list(self.venv.render())

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        rows = self._get_indices(indices)
        if attr_name == "plant":
            return [self.venv._P[i].copy() for i in rows]
        value = getattr(self.venv, attr_name)
        return [value for _ in rows]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if list(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError(f"set_attr({attr_name!r}, indices={indices!r}): the rows share one vector env; "
                             "set attributes for all rows (indices=None)")
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        rows = list(self._get_indices(indices))
        if method_name == "render":
            frames = self.get_images()
            return [frames[i] for i in rows]
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in rows]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    # --- internals -------------------------------------------------------------------------------
    def _step_infos(self, vinfos: dict, terminated: np.ndarray, truncated: np.ndarray) -> list[dict]:
        """The single env's step info of each row plus ``TimeLimit.truncated``."""
        # each row's arrays are views of one fresh (N, 10) array (no two rows or steps share memory)
        v = np.concatenate([vinfos[key] for key in _STEP_KEYS], axis=1)
        columns = [list(v[:, j:j + 2]) for j in range(0, 10, 2)]
        return [{"tracking_error": e, "q": q, "dq": dq, "torque": u, "disturbance": d, "saturated": s,
                 "failure": f, "t": t, "TimeLimit.truncated": tl}
                for e, q, dq, u, d, s, f, t, tl in zip(*columns, vinfos["saturated"].tolist(), vinfos["failure"],
                                                       vinfos["t"].tolist(), (truncated & ~terminated).tolist(),
                                                       strict=True)]

    def _stacked_options(self) -> dict | None:
        """The pending per-row reset options as the vector env's options (None: none)."""
        opts = self._options
        if not any(opts):
            return None
        keys = set(opts[0])
        if any(set(o) != keys for o in opts):
            raise ValueError("set_options: every row's options need the same keys (got "
                             f"{sorted({k for o in opts for k in o})})")
        if all(_same(o, opts[0]) for o in opts):
            return dict(opts[0])
        return {k: np.stack([np.asarray(o[k]) for o in opts]) for k in keys}


def _same(a: dict, b: dict) -> bool:
    return all(np.array_equal(np.asarray(a[k]), np.asarray(b[k])) for k in a)


def make_sb3_vec_env(scenario: str | Scenario = DEFAULT_SCENARIO, n_envs: int = 1, seed: int | None = None,
                     *, monitor: bool = False, render_mode: str | None = None,
                     max_episode_steps: int | None = REGISTERED_MAX_EPISODE_STEPS, **overrides: Any) -> VecEnv:
    """A seeded :class:`TrackingVecEnv` (``seed(seed)`` as SB3's make_vec_env does; the next reset
    seeds row i with seed + i), wrapped in ``VecMonitor`` when ``monitor`` (make_vec_env's Monitor:
    the ``episode`` infos SB3's logger reads)."""
    venv: VecEnv = TrackingVecEnv(n_envs, scenario, render_mode=render_mode,
                                  max_episode_steps=max_episode_steps, **overrides)
    venv.seed(seed)
    if monitor:
        from stable_baselines3.common.vec_env import VecMonitor

        venv = VecMonitor(venv)
    return venv
