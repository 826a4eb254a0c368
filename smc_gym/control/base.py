r"""The predict contract, written once: :class:`BasePolicy` (after stable-baselines3's ``BasePolicy.predict``,
which does the shared work and calls ``_predict``) and :class:`TorquePolicy` for controllers that compute a
torque in N m.

``predict(observation, state=None, episode_start=None, deterministic=False) -> (action, state)``, with
stable-baselines3's default: the controllers are deterministic whatever the flag; a trained agent samples
its action unless ``deterministic=True`` (what the leaderboard and every tool of the project pass):

* observation: (OBS_DIM,) or (n_envs, OBS_DIM) in the env's layout (``smc_gym.envs.OBS_*``), any float
  dtype; a 1-D observation gets a batch axis for the computation, removed from the action;
* state: ``None`` (initial) or an array (n_envs, *state_shape); a state of exactly ``state_shape`` is
  accepted with a 1-D observation; stateless policies (``state_shape = None``) return ``None``;
* episode_start: (n_envs,) booleans, a single boolean, or None; rows where it is true restart from
  :meth:`BasePolicy.initial_state` before the action is computed;
* returns the action clipped to the action space [-1, 1], float32, (n_envs, 2) or (2,), and the new state
  (always with the batch axis, a new array). The policy object keeps no episode state.

Writing a policy family (also how ``smc_gym.rl``'s AgentPolicy adopts it): subclass :class:`BasePolicy`,
set ``state_shape`` (per-row shape of the memory, or None), and implement

    _predict(obs, state, deterministic) -> (action, new_state)

with ``obs`` float64 (n, OBS_DIM), ``state`` (n, *state_shape) or None, ``action`` (n, 2) in action units
(the normalized torque tau / tau_max; the base class clips and casts it); override
:meth:`BasePolicy.initial_state` when the initial memory is not zeros. A controller that computes a torque
subclasses :class:`TorquePolicy` instead and implements ``_torque(obs, state) -> (tau [N m], new_state)``;
one built from a controller config subclasses :class:`ConfiguredPolicy` (adds ``from_env``, ``config`` and
per-row gains, :meth:`ConfiguredPolicy.with_row_gains`).
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from smc_gym.config_io import ConfigError
from smc_gym.envs import OBS_DIM

from ._util import stack_rows

__all__ = ["BasePolicy", "ConfiguredPolicy", "TorquePolicy", "check_tau_max", "row_configs"]


class BasePolicy:
    """The shared predict contract (module docstring); subclasses implement :meth:`_predict`."""

    #: per-row shape of the policy state (e.g. (3, 2) for the SMC's v_hat), or None for a stateless policy
    state_shape: tuple[int, ...] | None = None
    #: what the state holds, for error messages
    state_name: str = "state"
    #: rows the policy is built for (per-row gains), or None for any number of rows
    n_rows: int | None = None
    #: length of one observation (TwoLinkTracking's OBS_DIM; 7 n for an n-joint arm, smc_gym.control.arm)
    obs_dim: int = OBS_DIM
    #: the state is worth a time series in the evaluator's figures (the SMC's adaptive estimates)
    state_trace: bool = False

    def fixed_time_bound(self):
        """(T1, T2) [s] per joint, each (2,), where the policy guarantees convergence within T1 + T2
        whatever the initial state (a finite bound); None otherwise (the default)."""
        return None

    def initial_state(self, n_envs: int = 1) -> np.ndarray | None:
        """The state of a fresh episode, (n_envs, *state_shape) zeros (None for a stateless policy)."""
        if self.state_shape is None:
            return None
        return np.zeros((n_envs, *self.state_shape))

    def _predict(self, obs: np.ndarray, state, deterministic: bool):
        """(action (n, 2) in action units, new state) for float64 observations (n, OBS_DIM)."""
        raise NotImplementedError

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        """(action, state) for an observation (OBS_DIM,) or (n_envs, OBS_DIM); see the module docstring."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(f"observation of shape {np.shape(observation)}: expected ({self.obs_dim},) or "
                             f"(n_envs, {self.obs_dim})")
        n = obs.shape[0]
        if self.n_rows is not None and n != self.n_rows:
            raise ValueError(f"observation of {n} rows: this policy has per-row gains for exactly {self.n_rows} rows")
        state = self._check_state(state, n)
        if episode_start is not None and state is not None:
            start = _episode_start(episode_start, n)
            if start.any():
                state = np.where(start.reshape((n,) + (1,) * len(self.state_shape)), self.initial_state(n), state)
        action, new_state = self._predict(obs, state, deterministic)
        # clip to the action space (np.minimum/np.maximum: same result as np.clip, cheaper for 2 values)
        action = np.minimum(np.maximum(action, -1.0), 1.0).astype(np.float32)
        if single:
            action = action.reshape(-1)
        return action, new_state

    def _check_state(self, state, n: int):
        if self.state_shape is None:
            return None
        if state is None:
            return self.initial_state(n)
        arr = np.asarray(state, dtype=np.float64)
        if arr.shape == self.state_shape and n == 1:
            arr = arr[None]
        if arr.shape != (n, *self.state_shape):
            expected = ", ".join(map(str, (n, *self.state_shape)))
            raise ValueError(f"state of shape {arr.shape}: expected ({expected}) ({self.state_name}) or None")
        return arr


def _episode_start(episode_start, n: int) -> np.ndarray:
    start = np.asarray(episode_start, dtype=bool).reshape(-1)
    if start.shape == (n,):
        return start
    if start.size == 1:
        return np.broadcast_to(start, (n,))
    raise ValueError(f"episode_start of shape {np.shape(episode_start)}: expected ({n},)")


def check_tau_max(tau_max) -> np.ndarray:
    """tau_max as a float64 (2,) array; a ValueError unless finite and > 0 [N m]."""
    tau_max = np.broadcast_to(np.asarray(tau_max, dtype=np.float64), (2,)).copy()
    if not np.all((tau_max > 0) & np.isfinite(tau_max)):
        raise ValueError(f"tau_max={tau_max.tolist()}: must be finite and > 0 N m")
    return tau_max


class TorquePolicy(BasePolicy):
    """A controller computing a torque [N m]; the action is tau / tau_max. Subclasses implement
    :meth:`_torque` and set ``self.tau_max`` with :meth:`_set_tau_max`."""

    tau_max: np.ndarray  #: [N m] torque limit per joint, (2,)

    def _set_tau_max(self, tau_max) -> None:
        self.tau_max = check_tau_max(tau_max)
        self._inv_tau_max = 1.0 / self.tau_max

    def _torque(self, obs: np.ndarray, state):
        """(tau (n, 2) [N m], new state) for float64 observations (n, OBS_DIM)."""
        raise NotImplementedError

    def _predict(self, obs, state, deterministic):
        tau, new_state = self._torque(obs, state)
        return tau * self._inv_tau_max, new_state


class ConfiguredPolicy(TorquePolicy):
    """A :class:`TorquePolicy` built from a controller config (any family): ``from_env(config, env)``,
    ``config`` / ``configs`` / ``name``, and :meth:`with_row_gains`.

    Subclasses implement ``from_env`` (build from the env's nominal_arm, tau_max and dt) and set
    ``self.configs = (config,)`` in ``__init__``.
    """

    configs: tuple = ()

    @classmethod
    def from_env(cls, config, env):  # pragma: no cover - implemented by every family
        raise NotImplementedError

    @property
    def config(self):
        """The controller config (None for a policy with per-row gains: see ``configs``)."""
        return self.configs[0] if len(self.configs) == 1 else None

    @property
    def name(self) -> str:
        return self.configs[0].name

    def __repr__(self) -> str:
        rows = f", rows={len(self.configs)}" if len(self.configs) > 1 else ""
        return f"{type(self).__name__}({self.name!r}{rows})"

    @classmethod
    def with_row_gains(cls, config, env, rows: Sequence[Mapping[str, Any]]):
        """One policy for ``len(rows)`` rows: row i runs ``config.with_overrides(**rows[i])``.

        Every row must keep the part kinds of row 0. A row that breaks a constraint (coupled ones
        included) is a ConfigError ``row <i>: ... <gain>=<value>: allowed <range>``. Batched predict stays
        one vectorized computation: the gains become (n_rows, 2) arrays broadcast against the batch, and
        the policy accepts exactly n_rows observations.
        """
        configs = row_configs(config, rows)
        policies = [cls.from_env(c, env) for c in configs]
        policy = policies[0]
        if len(policies) > 1:
            policy = stack_rows(policies)
            policy.n_rows = len(policies)
        policy.configs = tuple(configs)
        return policy


def row_configs(config, rows: Sequence[Mapping[str, Any]]) -> list:
    """``[config.with_overrides(**row) for row in rows]``, each error prefixed with ``row <i>: ``; a row whose
    part kinds (dataclass-valued fields) differ from row 0's is a ConfigError."""
    if len(rows) == 0:
        raise ConfigError("row gains: expected at least one row of overrides, got none")
    configs = []
    for i, overrides in enumerate(rows):
        try:
            configs.append(config.with_overrides(**dict(overrides)))
        except ConfigError as exc:
            raise ConfigError(f"row {i}: {exc}") from None
    first = configs[0]
    for i, cfg in enumerate(configs[1:], start=1):
        for f in dataclasses.fields(cfg):
            a, b = getattr(cfg, f.name), getattr(first, f.name)
            if dataclasses.is_dataclass(a) and type(a) is not type(b):
                kind, kind0 = getattr(a, "kind", type(a).__name__), getattr(b, "kind", type(b).__name__)
                raise ConfigError(f"row {i}: {f.name}.kind={kind!r} differs from row 0's {kind0!r}; "
                                  "per-row gains need one kind per part")
    return configs
