r"""Policies with the stable-baselines3 ``predict`` interface, and the one registry that names them.

``make_policy(name, env, **overrides)`` returns an object with

    predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)

(DESIGN.md section 3), usable wherever an SB3 model is, e.g. ``evaluate_policy(policy, env)``.

Names: every controller config under configs/controllers/ (``proposed``, ``controller2``,
``controller3``, ``controller4``, and any YAML dropped there) is an SMC policy; a path to a controller
YAML works too; other names come from :func:`register_policy` (the RL agents). For the SMCs the
overrides are controller-config overrides (``k1=3.0``, ``mu=[0.01, 0.02]``,
``reaching={"kind": "double_power"}``; see :meth:`smc_gym.control.ControllerConfig.with_overrides`).

The SMC predict contract:

* observation: (14,) or (n_envs, 14) in the env's layout (``smc_gym.envs.OBS_*``); a 1-D observation
  gets a batch axis added for the computation and removed from the action;
* state: the adaptive estimates v_hat, np.ndarray (n_envs, 3, 2), v_hat[:, k, j] = v_(k+1) of joint
  j+1 (a (3, 2) array is accepted with a 1-D observation); ``None`` means initial (zeros);
* episode_start: (n_envs,) booleans (or None); rows where it is true restart from v_hat = 0 before the
  torque is computed;
* returns the action tau / tau_max clipped to [-1, 1] as float32, (n_envs, 2) or (2,), and the new state
  (n_envs, 3, 2) (always with the batch axis, a new array). The policy object keeps no episode state;
  ``deterministic`` is accepted and ignored (the SMCs are deterministic).

Usage::

    env = gym.make("TwoLinkTracking-v0", scenario="case1")
    policy = make_policy("proposed", env)
    obs, _ = env.reset(seed=0)
    state = None                                    # v_hat(0) = 0
    while True:
        action, state = policy.predict(obs, state)
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break

On the native vector env (Gymnasium's NEXT_STEP autoreset: the step after a row ends returns that
row's first observation), flag the rows that were just reset::

    obs, _ = venv.reset(seed=0)
    state, ended = None, np.zeros(venv.num_envs, bool)
    for _ in range(n_steps):
        action, state = policy.predict(obs, state, episode_start=ended)
        obs, reward, terminated, truncated, info = venv.step(action)
        ended = terminated | truncated             # these rows restart on the next step

SB3's ``evaluate_policy`` and VecEnvs pass ``episode_start`` themselves.
"""
from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np

from smc_gym.control import ControllerConfig, SlidingModeController, controller_names, load_controller_config
from smc_gym.dynamics import TwoLinkArm
from smc_gym.envs import OBS_DDQD, OBS_DIM, OBS_DQ, OBS_E, OBS_EDOT, OBS_Q

__all__ = ["PolicyUnavailable", "SMCPolicy", "make_policy", "register_policy", "policy_names", "env_attribute"]


class PolicyUnavailable(FileNotFoundError):
    """A registered policy cannot be built because its files (e.g. a trained agent's model.zip) are
    missing; the evaluator skips it with a notice."""


class Policy(Protocol):
    def predict(self, observation, state=None, episode_start=None, deterministic=True): ...


#: name -> factory(env, **overrides) -> policy
_REGISTRY: dict[str, Callable[..., Policy]] = {}

#: modules imported on the first registry lookup so that their policies are known without an explicit
#: import (each registers itself with :func:`register_policy`); a missing module is skipped.
PLUGIN_MODULES = ("smc_gym.rl.agents",)
_plugins_loaded = False


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for module in PLUGIN_MODULES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:  # the plugin is not installed: its policies are simply absent
            if exc.name is None or not module.startswith(exc.name):
                raise


def register_policy(name: str, factory: Callable[..., Policy], *, overwrite: bool = False) -> None:
    """Register ``factory(env, **overrides) -> policy`` under ``name``. A name already registered, or the
    name of a controller config, is a ValueError unless ``overwrite`` is true. The factory may raise
    :class:`PolicyUnavailable` when its files are missing."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"policy name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise TypeError(f"factory for policy {name!r} must be callable, got {factory!r}")
    if not overwrite and (name in _REGISTRY or name in controller_names()):
        raise ValueError(f"policy {name!r} is already defined; pass overwrite=True to replace it")
    _REGISTRY[name] = factory


def policy_names() -> list[str]:
    """All known policy names: the controller configs and the registered policies, sorted."""
    _load_plugins()
    return sorted(set(controller_names()) | set(_REGISTRY))


def make_policy(name: str | os.PathLike, env, **overrides: Any) -> Policy:
    """The policy ``name`` for ``env`` (a gymnasium Env, the native vector env or an SB3 VecEnv).

    Unknown names are a ValueError listing the known ones; a bad override or config is a ConfigError;
    a registered agent whose files are missing raises :class:`PolicyUnavailable`.
    """
    key = os.fspath(name)
    _load_plugins()
    if key in _REGISTRY:
        return _REGISTRY[key](env, **overrides)
    if key in controller_names() or (Path(key).suffix in (".yaml", ".yml")):
        return SMCPolicy.from_env(load_controller_config(key, **overrides), env)
    raise ValueError(f"unknown policy {key!r}; known: {', '.join(policy_names())}")


def env_attribute(env, name: str):
    """Attribute ``name`` of a gymnasium Env (via ``unwrapped``), the native vector env, or an SB3
    VecEnv (via ``get_attr(name)[0]``)."""
    base = getattr(env, "unwrapped", env)
    for obj in (base, env):
        try:
            return getattr(obj, name)
        except AttributeError:
            pass
    get_attr = getattr(env, "get_attr", None)
    if get_attr is not None:
        return get_attr(name)[0]
    raise AttributeError(f"{type(env).__name__} has no attribute {name!r} (need a TwoLinkTracking env)")


class SMCPolicy:
    """A sliding-mode controller as a policy (see the module docstring for the predict contract).

    ``SMCPolicy(config, nominal_arm, tau_max, dt)``, or :meth:`from_env`.
    """

    def __init__(self, config: ControllerConfig, nominal_arm: TwoLinkArm, tau_max, dt: float):
        self.controller = SlidingModeController(config, nominal_arm, dt)
        tau_max = np.broadcast_to(np.asarray(tau_max, dtype=np.float64), (2,)).copy()
        if not np.all((tau_max > 0) & np.isfinite(tau_max)):
            raise ValueError(f"tau_max={tau_max.tolist()}: must be finite and > 0 N m")
        self.tau_max = tau_max
        self._inv_tau_max = 1.0 / tau_max

    @classmethod
    def from_env(cls, config: ControllerConfig, env) -> "SMCPolicy":
        """The controller with the env's nominal model, torque limit and control period."""
        return cls(config, env_attribute(env, "nominal_arm"), env_attribute(env, "tau_max"), env_attribute(env, "dt"))

    @property
    def config(self) -> ControllerConfig:
        return self.controller.config

    @property
    def name(self) -> str:
        return self.controller.config.name

    def __repr__(self) -> str:
        return f"SMCPolicy({self.name!r})"

    def initial_state(self, n_envs: int = 1) -> np.ndarray:
        """v_hat(0) = 0, shape (n_envs, 3, 2)."""
        return np.zeros((n_envs, 3, 2))

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """(action, state) for an observation (14,) or (n_envs, 14); see the module docstring."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        if obs.ndim != 2 or obs.shape[1] != OBS_DIM:
            raise ValueError(f"observation of shape {np.shape(observation)}: expected ({OBS_DIM},) or (n_envs, {OBS_DIM})")
        n = obs.shape[0]
        if state is None:
            v_hat = np.zeros((n, 3, 2))
        else:
            v_hat = np.asarray(state, dtype=np.float64)
            if v_hat.shape == (3, 2) and n == 1:
                v_hat = v_hat[None]
            if v_hat.shape != (n, 3, 2):
                raise ValueError(f"state of shape {v_hat.shape}: expected ({n}, 3, 2) (v_hat) or None")
        if episode_start is not None:
            start = np.asarray(episode_start, dtype=bool).reshape(-1)
            if start.shape != (n,):
                start = np.broadcast_to(start, (n,)) if start.size == 1 else None
                if start is None:
                    raise ValueError(f"episode_start of shape {np.shape(episode_start)}: expected ({n},)")
            if start.any():
                v_hat = np.where(start[:, None, None], 0.0, v_hat)
        if n == 1:
            # one row: compute on (2,)-shaped arrays (same code, no broadcasting overhead)
            o = obs[0]
            tau, v_next, _ = self.controller.step(o[OBS_Q], o[OBS_DQ], o[OBS_DDQD], o[OBS_E], o[OBS_EDOT], v_hat[0])
            v_next = v_next[None]
        else:
            tau, v_next, _ = self.controller.step(obs[:, OBS_Q], obs[:, OBS_DQ], obs[:, OBS_DDQD], obs[:, OBS_E],
                                                  obs[:, OBS_EDOT], v_hat)
        # clip to the action space (np.minimum/np.maximum: same result as np.clip, cheaper for 2 values)
        action = np.minimum(np.maximum(tau * self._inv_tau_max, -1.0), 1.0).astype(np.float32)
        if not single and n == 1:
            action = action[None]
        return action, v_next
