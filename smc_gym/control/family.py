r"""Controller families: one YAML schema per family, looked up by the YAML's ``family:`` key.

A controller config under configs/controllers/ names its family (``family: computed_torque``); without
the key it is a sliding-mode controller (``smc``, :class:`~.controller.ControllerConfig`). Each family is
a config type (a frozen dataclass: ``from_dict``, ``to_dict``, ``with_overrides``, ``tunable_parts``) and a
policy type (a :class:`~.base.ConfiguredPolicy`: ``from_env``, ``with_row_gains``):

=================  ==============================================  ===========================================
family             config                                          policy
=================  ==============================================  ===========================================
smc                :class:`~.controller.ControllerConfig`          :class:`~.smc_policy.SMCPolicy`
computed_torque    :class:`~.computed_torque.ComputedTorqueConfig`  :class:`~.computed_torque.ComputedTorquePolicy`
pid                :class:`~.pid.PIDConfig`                        :class:`~.pid.PIDPolicy`
super_twisting     :class:`~.super_twisting.SuperTwistingConfig`   :class:`~.super_twisting.SuperTwistingPolicy`
=================  ==============================================  ===========================================

:class:`FamilyConfig` gives a family's config dataclass the plain-data form and the overrides with the
same rules as the SMC's (flat gain names go to the section that has them, dotted names address a section,
a section takes a mapping).
"""
from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, ClassVar

from smc_gym.config_io import ConfigError, from_mapping, plain

# the loader of any family's YAML lives in smc_gym.control.registry; re-exported here for the old paths
# (pyproject's entry points "smc_gym.control.family:proposed" etc., smc_gym.tuning's imports)
from .registry import (  # noqa: F401
    FAMILIES, ControllerFactory, computed_torque, controller2, controller3, controller4, family_of,
    make_controller_policy, pid, policy_type_of, proposed, split_row_overrides, super_twisting,
)

__all__ = [
    "FAMILIES", "ControllerFactory", "FamilyConfig", "family_of", "make_controller_policy", "policy_type_of",
    "split_row_overrides",
]

class FamilyConfig:
    """Mixin for a family's frozen-dataclass config: fields are top-level gains and options, and
    sections (dataclass-valued fields, e.g. a sliding surface) whose YAML mapping may repeat the part's
    ``kind``. Subclasses set ``family`` and the ``SEARCH`` ranges of their own gains (:mod:`.schema`)."""

    family: ClassVar[str]
    SEARCH: ClassVar[dict] = {}

    @classmethod
    def _sections(cls) -> dict[str, type]:
        hints = typing.get_type_hints(cls)
        return {f.name: hints[f.name] for f in dataclasses.fields(cls) if dataclasses.is_dataclass(hints[f.name])}

    def to_dict(self) -> dict[str, Any]:
        """Plain data (YAML-able) with the ``family`` key; ``type(c).from_dict(c.to_dict()) == c``."""
        out: dict[str, Any] = {"family": self.family}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if dataclasses.is_dataclass(value):
                kind = getattr(value, "kind", None)
                value = {**({"kind": kind} if kind else {}), **plain(dataclasses.asdict(value))}
            out[f.name] = plain(value)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = ""):
        """Build and validate from the YAML schema; errors are prefixed with ``where``."""
        try:
            return cls._from_dict(data)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}" if where else str(exc)) from None

    @classmethod
    def _from_dict(cls, data):
        if not isinstance(data, Mapping):
            raise ConfigError(f"controller config: expected a mapping, got {type(data).__name__}")
        data = dict(data)
        family = data.pop("family", cls.family)
        if family != cls.family:
            raise ConfigError(f"family={family!r}: this config is of family {cls.family!r}")
        for sec, part_type in cls._sections().items():
            if sec not in data:
                continue
            raw = data[sec]
            if not isinstance(raw, Mapping):
                raise ConfigError(f"{sec}: expected a mapping, got {raw!r}")
            raw = dict(raw)
            kind = raw.pop("kind", getattr(part_type, "kind", None))
            if kind != getattr(part_type, "kind", None):
                raise ConfigError(f"{sec}.kind={kind!r}: allowed: {part_type.kind}")
            data[sec] = from_mapping(part_type, raw, sec)
        return from_mapping(cls, data)

    def with_overrides(self, **overrides: Any):
        """A validated copy with gains replaced: flat names (``kp=50.0``; a section's gain by its own name
        when no top-level field has it), dotted names (``"surface.c1"``), or a section mapping."""
        if not overrides:
            return self
        data = self.to_dict()
        sections = self._sections()
        own = [f.name for f in dataclasses.fields(self)]
        for key, value in overrides.items():
            value = plain(value)
            if "." in key:
                key, sub = key.split(".", 1)
                value = {sub: value}
            if key in sections:
                if not isinstance(value, Mapping):
                    raise ConfigError(f"override {key}={value!r}: expected a mapping of gains")
                data[key] = {**data[key], **value}
            elif key in own:
                data[key] = value
            else:
                owners = [sec for sec, t in sections.items() if key in {f.name for f in dataclasses.fields(t)}]
                if not owners:
                    allowed = own + [f"{sec}.{f.name}" for sec, t in sections.items() for f in dataclasses.fields(t)]
                    raise ConfigError(f"override {key}: unknown parameter of controller {self.name!r}; "
                                      f"allowed: {', '.join(allowed)}")
                data[owners[0]][key] = value
        return type(self).from_dict(data, f"controller {self.name!r} override")

    def tunable_parts(self) -> dict[str, Any]:
        """Section name -> part whose ``SEARCH`` ranges are tunable ("" = the config's own fields)."""
        return {"": self, **{sec: getattr(self, sec) for sec in self._sections()}}


