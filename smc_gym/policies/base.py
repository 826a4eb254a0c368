r"""The predict contract, written once: :class:`BasePolicy`, after stable-baselines3's ``BasePolicy.predict``,
which does the shared work and calls ``_predict``; every policy family of the project builds on it.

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

Writing a policy family (also how the trained agents' :class:`~smc_gym.policies.agents.AgentPolicy` adopts
it): subclass :class:`BasePolicy`, set ``state_shape`` (per-row shape of the memory, or None), and implement

    _predict(obs, state, deterministic) -> (action, new_state)

with ``obs`` float64 (n, OBS_DIM), ``state`` (n, *state_shape) or None, ``action`` (n, 2) in action units
(the normalized torque tau / tau_max; the base class clips and casts it); override
:meth:`BasePolicy.initial_state` when the initial memory is not zeros. A controller that computes a torque
subclasses :class:`smc_gym.control.base.TorquePolicy` instead and implements
``_torque(obs, state) -> (tau [N m], new_state)``; one built from a controller config subclasses
:class:`smc_gym.control.base.ConfiguredPolicy` (adds ``from_env``, ``config`` and per-row gains).
"""

import numpy as np

from smc_gym.envs import OBS_DIM

__all__ = ["BasePolicy"]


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
