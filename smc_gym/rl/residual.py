r"""Residual RL: a fixed policy (any ``make_policy`` controller) as the base of a learned correction.

The wrapped env takes the RL action a_rl in [-1, 1]^2 and applies

    a = clip(a_base(obs) + beta * a_rl, -1, 1),   i.e.   tau = tau_base(obs) + beta * tau_max * a_rl

(up to the torque limit), where a_base is the base policy's normalized action for the current
observation. The base's own memory (for the SMCs, v_hat of the adaptive law Eq. (19)) is carried
inside the wrapper, reset on ``reset()``, and advanced exactly once per control period, so with
beta = 0 the wrapped env reproduces the base's torques bit for bit. With ``include_base_action`` the
observation is the env's 14 values (or, with ``observation="errors"``, only e and e_dot) followed by
a_base (2 values, normalized torque). With
``base=None`` the base is zero and the wrapper only scales the RL action (a = clip(beta a_rl)): pure
RL on a physically sensible torque range (tau_max is 1000 N m, the arm needs tens of N m).

``action_repeat`` (training only) holds a_rl for that many control periods; the base still acts at
every period. The reward of a wrapper step is then the mean of the periods' rewards, and
``metadata["render_fps"]`` the env's divided by ``action_repeat`` (a video of one frame per wrapper
step plays in real time). The deployed agent (:class:`smc_gym.policies.agents.AgentPolicy`) acts at every period.

:class:`TrainingWrapper` (also ``smc_gym.TrainingWrapper``) is the public name of the training aids for
your own SB3 or rl-zoo3 script: this wrapper with the shipped ``ppo``'s settings as defaults, a base
given by name, and the reward clipped from below.

a_base, a_rl and beta as in the symbol table of :mod:`smc_gym.policies.observation`, and

| symbol  | meaning                                                   |
|---------|-----------------------------------------------------------|
| v_hat   | base state (SMC adaptive estimates), (1, 3, 2)            |
"""
from __future__ import annotations

from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..envs.two_link_tracking import steps_per_second
from ..policies.observation import OBSERVATIONS, combine, rl_observation


class PredictPolicy(Protocol):
    def predict(self, observation, state=None, episode_start=None, deterministic=False): ...


class ResidualWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Residual-RL view of a TwoLinkTracking env: see the module docstring.

    Args:
        env: a single (non-vector) TwoLinkTracking env (or a wrapper of one).
        base: the base policy (predict contract) or None for a zero base (pure RL, scaled action).
        beta: residual scale in [0, 1].
        include_base_action: append a_base to the observation (only with a base).
        action_repeat: control periods per RL action (training aid; the base acts every period).
        observation: which env observation entries the RL policy sees, a key of OBSERVATIONS.
    """

    def __init__(self, env: gym.Env, base: PredictPolicy | None = None, beta: float = 0.05,
                 include_base_action: bool = True, action_repeat: int = 1, observation: str = "full"):
        gym.utils.RecordConstructorArgs.__init__(self, base=base, beta=beta, include_base_action=include_base_action,
                                                 action_repeat=action_repeat, observation=observation)
        gym.Wrapper.__init__(self, env)
        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"beta={beta}: allowed 0 <= beta <= 1")
        if not (isinstance(action_repeat, (int, np.integer)) and action_repeat >= 1):
            raise ValueError(f"action_repeat={action_repeat!r}: must be an integer >= 1")
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation={observation!r}: allowed: {', '.join(OBSERVATIONS)}")
        self.observation = observation
        self.base = base
        self.beta = float(beta)
        self.include_base_action = bool(include_base_action and base is not None)
        self.action_repeat = int(action_repeat)
        n = len(range(env.observation_space.shape[0])[OBSERVATIONS[observation]]) + (2 if self.include_base_action else 0)
        self.observation_space = spaces.Box(-np.inf, np.inf, (n,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._base_state: Any = None
        self._a_base = np.zeros(2, np.float32)
        fps = env.metadata.get("render_fps")
        if fps and self.action_repeat > 1:  # one frame per wrapper step: action_repeat control periods
            self.metadata = {**env.metadata, "render_fps": steps_per_second(self.action_repeat / fps)}

    # --- base ------------------------------------------------------------------------------------
    def _advance_base(self, obs: np.ndarray) -> None:
        """The base's action for ``obs`` (advances its state once, as running the base alone would)."""
        if self.base is None:
            return
        a, self._base_state = self.base.predict(obs, self._base_state, None, True)
        self._a_base = np.asarray(a, np.float32).reshape(2)

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        return rl_observation(obs, self._a_base if self.include_base_action else None, self.observation)

    @property
    def base_action(self) -> np.ndarray:
        """The base's action for the current observation (what the next step adds beta a_rl to)."""
        return self._a_base.copy()

    # --- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._base_state = None
        self._a_base = np.zeros(2, np.float32)
        self._advance_base(obs)
        return self._observation(obs), info

    def step(self, action):
        a_rl = np.asarray(action, np.float32)
        if a_rl.shape != (2,):
            raise ValueError(f"action shape {a_rl.shape}: expected (2,) in [-1, 1]")
        total, n = 0.0, 0
        for _ in range(self.action_repeat):
            a = combine(self._a_base, a_rl, self.beta)
            obs, reward, terminated, truncated, info = self.env.step(a)
            total, n = total + reward, n + 1
            info = dict(info, base_action=self._a_base.copy(), residual_action=a_rl.copy())
            self._advance_base(obs)
            if terminated or truncated:
                break
        return self._observation(obs), float(total / n), bool(terminated), bool(truncated), info


class TrainingWrapper(ResidualWrapper):
    """The training aids that make RL work on this env, for your own SB3 or rl-zoo3 script.

    Pure RL by default (a = clip(beta a_rl): beta = 0.2 gives torques up to 200 N m, where tau_max is
    1000 N m and the arm needs tens of N m), the RL action held ``action_repeat`` control periods (20 ms
    decisions: the gamma of a decision covers 20 times more time), and the reward clipped at
    ``-reward_clip`` (a failure, e.g. the arm spun beyond the speed limit, is rewarded up to -6e5 in one
    step; unclipped, PPO's value loss explodes). Short episodes come from the env: ``gym.make(...,
    horizon=1.0)``. The defaults are the shipped ``ppo``'s (configs/agents/ppo.yaml). To evaluate or
    deploy the trained model on the standard task, wrap the full-horizon env with the same ``beta``,
    ``action_repeat=1`` and ``reward_clip=None``.

    Args:
        env: a single TwoLinkTracking env (or a wrapper of one).
        base: None (pure RL), a policy name for :func:`smc_gym.make_policy` (residual RL on that
            controller, built for ``env``), or a policy object with the predict contract.
        beta: action scale in [0, 1] (fraction of tau_max added to the base's action).
        action_repeat: control periods per RL action (an integer >= 1).
        reward_clip: the lowest reward of a step is ``-reward_clip`` (> 0), or None: no clipping.
        include_base_action, observation: as :class:`ResidualWrapper`.
    """

    def __init__(self, env: gym.Env, base: str | PredictPolicy | None = None, beta: float = 0.2,
                 action_repeat: int = 20, reward_clip: float | None = 1000.0, include_base_action: bool = True,
                 observation: str = "full"):
        gym.utils.RecordConstructorArgs.__init__(self, base=base, beta=beta, action_repeat=action_repeat,
                                                 reward_clip=reward_clip, include_base_action=include_base_action,
                                                 observation=observation)
        if reward_clip is not None and not (isinstance(reward_clip, (int, float)) and not isinstance(reward_clip, bool)
                                            and 0.0 < reward_clip < np.inf):
            raise ValueError(f"reward_clip={reward_clip!r}: must be a finite number > 0, or None (no clipping)")
        if isinstance(base, str):
            from ..policies import make_policy

            base = make_policy(base, env)
        super().__init__(env, base, beta=beta, include_base_action=include_base_action,
                         action_repeat=action_repeat, observation=observation)
        self.reward_clip = None if reward_clip is None else float(reward_clip)

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        if self.reward_clip is not None:
            reward = max(reward, -self.reward_clip)
        return obs, reward, terminated, truncated, info


__all__ = ["OBSERVATIONS", "ResidualWrapper", "TrainingWrapper", "combine", "rl_observation"]
