r"""A plugin policy as a tuning target: the search space its factory declares, and its candidates.

A plugin (an entry point of the group ``smc_gym.policies``, or a name given to
:func:`smc_gym.policies.register_policy`) is a factory ``(env, **overrides) -> policy``. It is tunable
when the factory declares a search space as its attribute ``search``: a mapping gain -> ``[low, high]``
(uniform) or ``[low, high, "log"]`` (log-uniform, ``low > 0``)::

    def make_pd_gravity(env, kp=400.0, kd=40.0):
        ...
    make_pd_gravity.search = {"kp": [10.0, 10000.0, "log"], "kd": [1.0, 1000.0, "log"]}

Each searched gain is a keyword argument of the factory whose default, a finite number inside
``[low, high]``, is the starting value (the study's trial 0, and the default effort budget). A candidate
is ``factory(env, **gains)``: one policy per candidate on its own vector env whose rows are the
scenario's seeds (a plugin has no per-row gains, so a batch is evaluated candidate by candidate). A
factory that refuses a candidate (ConfigError, ValueError, TypeError) makes that candidate a failed
trial, never a crash. ``freeze`` names gains that keep their default. The declared space is read
by :func:`smc_gym.tuning.space.plugin_space`.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from smc_gym.config_io import ConfigError


__all__ = ["PluginConfig", "factory_of"]



@dataclass(frozen=True)
class PluginConfig:
    """A plugin policy with gain overrides: what a tuning trial evaluates (plain data, it pickles)."""

    policy: str  #: the plugin's policy name
    gains: dict[str, float] = field(default_factory=dict)  #: keyword overrides of the factory
    name: str = ""  #: the tuned config's name (best.yaml)

    def with_overrides(self, **over: Any) -> PluginConfig:
        name = over.pop("name", self.name)
        unknown = sorted(set(over) - set(self.gains))
        if unknown:
            raise ConfigError(f"plugin {self.policy!r}: unknown gains {', '.join(unknown)}; known: {', '.join(self.gains)}")
        return replace(self, gains={**self.gains, **{k: float(v) for k, v in over.items()}}, name=name)

    def to_dict(self) -> dict[str, Any]:
        """``{"plugin": policy, "name": ..., "overrides": {gain: value}}``: ``make_policy(plugin, env, **overrides)``."""
        return {"plugin": self.policy, "name": self.name, "overrides": dict(self.gains)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PluginConfig:
        return cls(str(data["plugin"]), dict(data.get("overrides", {})), str(data.get("name", "")))

    def make(self, env):
        """The candidate's policy for ``env`` (a ConfigError if the factory refuses the gains)."""
        try:
            return _factory(self.policy)(env, **self.gains)
        except (ConfigError, ValueError, TypeError) as exc:
            raise ConfigError(f"plugin {self.policy!r} refused {self.gains}: {' '.join(str(exc).split())}") from None


def factory_of(name: str) -> Callable[..., Any] | None:
    """The factory of plugin policy ``name`` (registered or an entry point), or None."""
    from smc_gym import policies

    return policies._REGISTRY.get(name) or policies._plugins().get(name)


def _factory(name: str) -> Callable[..., Any]:
    f = factory_of(name)
    if f is None:
        raise ConfigError(f"plugin policy {name!r} is not installed here")
    return f
