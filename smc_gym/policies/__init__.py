r"""Policies with the stable-baselines3 ``predict`` interface, and the one registry that names them.

The bottom layer of the policies: :mod:`smc_gym.policies.base` (the predict contract), this registry,
and the trained agents' family (:mod:`smc_gym.policies.agents`, :mod:`~smc_gym.policies.actor`,
:mod:`~smc_gym.policies.observation`), which needs only numpy and safetensors (never torch or
stable-baselines3). The controller families (:mod:`smc_gym.control`) build on the contract; the
registry reaches them only from inside its functions, so importing this package imports no controller
module and nothing of :mod:`smc_gym.rl` (tests/project/test_layers.py).

``make_policy(name, env, **overrides)`` returns an object with

    predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)

(docs/design.md section 3), usable wherever an SB3 model is, e.g. ``evaluate_policy(policy, env)``.

Names, looked up in this order:

1. :func:`register_policy` (a name registered at run time);
2. the entry-point group ``smc_gym.policies`` of every installed package: entry-point name = policy name,
   value = a factory ``(env, **overrides) -> policy`` (the project's own controllers and agents register
   this way too; a plugin that fails to load is reported in one warning line naming it and skipped);
3. every controller config under configs/controllers/ (and any YAML dropped there), and a path to a
   controller YAML: the YAML's ``family:`` (default ``smc``) picks the policy type
   (:mod:`smc_gym.control.registry`);
4. the trained agents (configs/agents/, agents/<name>/), and a path to an agent folder or a seed folder
   (:func:`smc_gym.policies.agents.load_agent`).

Built-in names win: an entry point of another package named like one of the project's own policies (its
entry points, controller configs and agents) is ignored with one :class:`PluginWarning` line naming it.

For the controllers the overrides are config overrides (``k1=3.0``, ``mu=[0.01, 0.02]``,
``reaching={"kind": "double_power"}``, ``kp=50.0``; see :meth:`smc_gym.control.ControllerConfig.with_overrides`),
and per-row gains (``row_gains=[{...}, ...]`` or a (n_rows, 2) array) give one policy with a gain set per
row of a vector env (:meth:`smc_gym.control.base.ConfiguredPolicy.with_row_gains`).

The predict contract is written once, in :class:`smc_gym.control.base.BasePolicy`; for the SMCs:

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

import os
import warnings
from collections.abc import Callable
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Protocol

from smc_gym.errors import PolicyUnavailable  # re-exported: the registry's error

from .base import BasePolicy

__all__ = [
    "ENTRY_POINT_GROUP", "BasePolicy", "ConfiguredPolicy", "PluginWarning", "PolicyUnavailable", "SMCPolicy",
    "TorquePolicy", "env_attribute", "make_policy", "plugin_errors", "policy_names", "register_policy",
    "reload_plugins", "split_row_overrides",
]

#: names re-exported from the controller families, imported on first use (the registry stays below them)
_CONTROL_EXPORTS = {"ConfiguredPolicy": "base", "TorquePolicy": "base", "SMCPolicy": "smc_policy",
                    "env_attribute": "env_access", "split_row_overrides": "registry"}


def __getattr__(name: str):
    if name in _CONTROL_EXPORTS:
        from importlib import import_module

        return getattr(import_module(f"smc_gym.control.{_CONTROL_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _controller_names() -> list[str]:
    from smc_gym.control.registry import controller_names

    return controller_names()


#: the entry-point group of policy plugins: name = policy name, value = factory(env, **overrides) -> policy
ENTRY_POINT_GROUP = "smc_gym.policies"


class PluginWarning(RuntimeWarning):
    """A ``smc_gym.policies`` entry point could not be loaded (it is skipped)."""


class Policy(Protocol):
    def predict(self, observation, state=None, episode_start=None, deterministic=True): ...


#: name -> factory(env, **overrides) -> policy, registered at run time
_REGISTRY: dict[str, Callable[..., Policy]] = {}
#: name -> factory from the entry points (loaded on the first lookup), and name -> why a plugin failed
_PLUGINS: dict[str, Callable[..., Policy]] | None = None
_PLUGIN_ERRORS: dict[str, str] = {}


def _plugins() -> dict[str, Callable[..., Policy]]:
    global _PLUGINS
    if _PLUGINS is None:
        _PLUGIN_ERRORS.clear()
        found: dict[str, Callable[..., Policy]] = {}
        eps = list(entry_points(group=ENTRY_POINT_GROUP))
        builtin = {ep.name for ep in eps if _own(ep)} | set(_controller_names()) | set(_agent_names())
        for ep in eps:
            where = f"{ep.value}" + (f" from {ep.dist.name}" if getattr(ep, "dist", None) is not None else "")
            if ep.name in found:
                continue  # the first installed package wins (importlib.metadata order), like console scripts
            if ep.name in builtin and not _own(ep):
                warnings.warn(f"{ENTRY_POINT_GROUP} plugin {ep.name!r} ({where}) ignored: {ep.name!r} is a built-in "
                              "policy of smc-gym (built-in names win; rename the entry point)", PluginWarning,
                              stacklevel=3)
                continue
            try:
                factory = ep.load()
                if not callable(factory):
                    raise TypeError(f"{type(factory).__name__} object is not callable")
            except Exception as exc:  # any failure of a third-party import: report it, keep the rest
                message = f"{ENTRY_POINT_GROUP} plugin {ep.name!r} ({where}) skipped: {type(exc).__name__}: {exc}"
                _PLUGIN_ERRORS[ep.name] = message.splitlines()[0]
                warnings.warn(_PLUGIN_ERRORS[ep.name], PluginWarning, stacklevel=3)
                continue
            found[ep.name] = factory
        _PLUGINS = found
    return _PLUGINS


def _own(ep) -> bool:
    """Whether entry point ``ep`` is smc-gym's own (its distribution, or its value in the smc_gym package)."""
    dist = getattr(ep, "dist", None)
    if dist is not None and dist.name is not None:
        return dist.name.lower().replace("_", "-") == "smc-gym"
    return ep.value.split(":")[0].split(".")[0] == "smc_gym"


def reload_plugins() -> None:
    """Forget the loaded entry points; the next lookup reads them again (after installing a package)."""
    global _PLUGINS
    _PLUGINS = None
    _PLUGIN_ERRORS.clear()


def plugin_errors() -> dict[str, str]:
    """Entry points that failed to load: name -> the one-line report."""
    _plugins()
    return dict(_PLUGIN_ERRORS)


def register_policy(name: str, factory: Callable[..., Policy], *, overwrite: bool = False) -> None:
    """Register ``factory(env, **overrides) -> policy`` under ``name``. A name already registered, or the
    name of a controller config, is a ValueError unless ``overwrite`` is true. The factory may raise
    :class:`PolicyUnavailable` when its files are missing."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"policy name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise TypeError(f"factory for policy {name!r} must be callable, got {factory!r}")
    if not overwrite and (name in _REGISTRY or name in _controller_names()):
        raise ValueError(f"policy {name!r} is already defined; pass overwrite=True to replace it")
    _REGISTRY[name] = factory


def _agent_names() -> list[str]:
    """The trained agents (configs/agents/ and agents/ folders; no torch import): the project's agent family."""
    from .agents import agent_names

    return agent_names()


def policy_names() -> list[str]:
    """All known policy names: registered, from entry points, the controller configs and the agents, sorted."""
    return sorted(set(_REGISTRY) | set(_plugins()) | set(_controller_names()) | set(_agent_names()))


def make_policy(name: str | os.PathLike, env, **overrides: Any) -> Policy:
    """The policy ``name`` for ``env`` (a gymnasium Env, the native vector env or an SB3 VecEnv).

    Unknown names are a ValueError listing the known ones; a plugin that failed to load is a ValueError
    with its one-line report; a bad override or config is a ConfigError; a registered agent whose files
    are missing raises :class:`PolicyUnavailable`.
    """
    key = os.fspath(name)
    if key in _REGISTRY:
        return _REGISTRY[key](env, **overrides)
    plugins = _plugins()
    agents = _agent_names()
    if key in plugins and key not in agents:  # the own agents' entry points: below, with their base builder
        return plugins[key](env, **overrides)
    if key in _controller_names() or (Path(key).suffix in (".yaml", ".yml")):
        from smc_gym.control.registry import make_controller_policy

        return make_controller_policy(key, env, **overrides)
    if key in agents:  # a residual agent's base may be any policy: make_policy builds it
        from .agents import make_agent

        return make_agent(key, env, make_base=make_policy, **overrides)
    if Path(key).is_dir():  # an agent folder (seed-<k>/ inside) or a seed folder, by path
        from .agents import load_agent

        return load_agent(key, env, name=key, make_base=make_policy, **overrides)
    if key in _PLUGIN_ERRORS:
        raise ValueError(_PLUGIN_ERRORS[key])
    raise ValueError(f"unknown policy {key!r}; known: {', '.join(policy_names())}")
