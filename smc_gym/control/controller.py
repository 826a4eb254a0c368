r"""The sliding-mode controller of Zhang et al. (2022), assembled from parts, and its configuration.

A controller is a sliding surface (:mod:`.surfaces`) + a reaching law (:mod:`.reaching`) + the adaptive
law (:mod:`.adaptive`) + the nominal model M_hat, C_hat, G_hat handed to it (the env's
``nominal_arm``, deliberately distinct from the plant). The torque is

    tau = M_hat(q) (ddq_d - terms(e, e_dot) + reaching(s) - (v1_hat + v2_hat|q| + v3_hat|dq|^2) sign(s))
          + C_hat(q, dq) dq + G_hat(q)

which is Eq. (20) (proposed), Eq. (53) (controller 2), Eq. (55) (controller 3) and Eq. (57)
(controller 4) with the corresponding parts, ``terms`` = alpha_dot + c3 phi_dot. The four paper
controllers are the YAML files configs/controllers/{proposed,controller2,controller3,controller4}.yaml;
a variant or an ablation is another YAML file (or keyword overrides), not a class.

Symbols:

=============  ==========================================================================================
symbol         meaning
=============  ==========================================================================================
q, dq          measured joint angles [rad] and rates [rad/s] (from the observation), (..., 2)
q_d .. ddq_d   desired trajectory and its derivatives
e, e_dot       q - q_d, dq - dq_d (from the observation)
s, terms       surface value and its derivative terms (s_dot = e_ddot + terms)
reaching       commanded s_dot of the reaching law
v_hat          adaptive estimates, (..., 3, 2) (see :mod:`.adaptive`)
u              the bracket: commanded joint acceleration ddq_d - terms + reaching - compensation
tau            torque [N m] = M_hat u + C_hat dq + G_hat
=============  ==========================================================================================

Options beyond the paper:

* ``boundary_layer`` (per joint, [rad/s]; 0 = off, the default): Remark 6's saturation. The
  compensation's switching function sign(s) is replaced by sat(s / boundary_layer) = clip(s / bl, -1, 1).
  It is the only discontinuous term of Eq. (20); the reaching laws' |s|^b sign(s) are continuous and
  are left as the paper writes them.
* per-joint gains everywhere (each gain a number or [joint 1, joint 2]).

Time discretisation: the env holds the torque for one control period dt (zero-order hold). At each call
the torque uses the current v_hat_k; the returned state is v_hat_(k+1) = v_hat_k + dt * v_hat_dot(s_k, q_k,
dq_k, v_hat_k) (forward Euler of Eq. 19, v_hat_0 = 0).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar
from collections.abc import Mapping

import numpy as np

from smc_gym.config_io import ConfigError, bounded, check_bounds, from_mapping, plain
from smc_gym.dynamics import TwoLinkArm

from ._util import Gain, gain_array
from .adaptive import AdaptiveLaw
from .model import NominalModel
from .reaching import REACHING_LAWS, ArctanReachingLaw, ReachingLaw
from .surfaces import SURFACES, FixedTimeSurface, Surface

__all__ = ["ControllerConfig", "SlidingModeController"]

_SECTIONS = {"surface": SURFACES, "reaching": REACHING_LAWS}


@dataclass(frozen=True)
class ControllerConfig:
    """A sliding-mode controller: which parts, with which gains. Defaults: the proposed controller.

    YAML schema (configs/controllers/<name>.yaml)::

        name: proposed                  # str
        description: "..."              # str, optional
        surface:                        # one of SURFACES, by kind
          kind: nonsingular_fixed_time  # | nonsingular_terminal | linear
          c1: 1.0                       # each gain: a number or [joint 1, joint 2]
          ...
        reaching:                       # one of REACHING_LAWS, by kind
          kind: arctan                  # | power_rate | variable_rate | double_power
          k1: 2.0
          ...
        adaptive: {p1: 0.008, p2: 0.008, p3: 0.008, m1: 0.01, m2: 0.01, m3: 0.01}
        boundary_layer: 0.0             # Remark 6 saturation width [rad/s]; 0 = sign(s)

    Unknown keys, a gain that does not belong to the chosen kind, or a value outside the paper's range
    are :class:`~smc_gym.config_io.ConfigError` naming the parameter, its value and the allowed range.
    """

    family: ClassVar[str] = "smc"  #: the family of :mod:`.family` (YAML key ``family``, optional for SMCs)

    name: str = "custom"  #: controller name (the YAML file's stem for the shipped ones)
    description: str = ""  #: one line for tables and plots
    surface: Surface = field(default_factory=FixedTimeSurface)  #: sliding surface
    reaching: ReachingLaw = field(default_factory=ArctanReachingLaw)  #: reaching law
    adaptive: AdaptiveLaw = field(default_factory=AdaptiveLaw)  #: Eq. (19)-(20)
    #: 0: sign(s) in the compensation; > 0: sat(s / boundary_layer)
    boundary_layer: Gain = field(default=0.0, metadata=bounded(0.0, None, "rad/s", note="0 = sign(s), Remark 6"))

    #: search range of the top-level gain for tuners (lower, upper, log, constraint); see :mod:`.schema`
    SEARCH: ClassVar[dict] = {"boundary_layer": (0.0, 0.5, False, "boundary_layer >= 0 [rad/s] (Remark 6)")}

    def __post_init__(self) -> None:
        if not isinstance(self.surface, tuple(SURFACES.values())):
            raise ConfigError(f"surface: expected one of {', '.join(SURFACES)}, got {self.surface!r}")
        if not isinstance(self.reaching, tuple(REACHING_LAWS.values())):
            raise ConfigError(f"reaching: expected one of {', '.join(REACHING_LAWS)}, got {self.reaching!r}")
        if not isinstance(self.adaptive, AdaptiveLaw):
            raise ConfigError(f"adaptive: expected an AdaptiveLaw, got {self.adaptive!r}")
        check_bounds(self, "controller")
        gain_array(self.boundary_layer, "boundary_layer", "controller")

    def tunable_parts(self) -> dict[str, Any]:
        """Section name -> part whose ``SEARCH`` ranges are tunable ("" = the config's own fields)."""
        return {"surface": self.surface, "reaching": self.reaching, "adaptive": self.adaptive, "": self}

    # --- plain-data form ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain data (YAML/JSON-able) with ``kind`` keys; ``ControllerConfig.from_dict(c.to_dict()) == c``."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for sec in ("surface", "reaching"):
            part = getattr(self, sec)
            out[sec] = {"kind": part.kind, **plain(dataclasses.asdict(part))}
        out["adaptive"] = plain(dataclasses.asdict(self.adaptive))
        out["boundary_layer"] = plain(self.boundary_layer)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "") -> ControllerConfig:
        """Build and validate from a mapping of the YAML schema; errors are prefixed with ``where``."""
        try:
            return _from_dict(data)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}" if where else str(exc)) from None

    def with_overrides(self, **overrides: Any) -> ControllerConfig:
        """A validated copy with gains replaced.

        * flat gains go to the part that has them: ``k1=3.0``, ``mu=[0.01, 0.02]``, ``p1=0.1``;
        * dotted names address a section: ``**{"reaching.k1": 3.0}``;
        * a section takes a mapping merged into it (``reaching={"k3": 1.0}``) or a kind
          (``reaching="double_power"`` or ``reaching={"kind": "double_power", ...}``); a new kind keeps
          the current gains it shares with the old one (k1, k2, b1, b2, ...) and takes its defaults
          for the rest;
        * top-level fields: ``name``, ``description``, ``boundary_layer``.
        """
        if not overrides:
            return self
        data = self.to_dict()
        for key, value in overrides.items():
            value = plain(value)
            if "." in key:
                sec, sub = key.split(".", 1)
                key, value = sec, {sub: value}
            if key in ("surface", "reaching", "adaptive"):
                if isinstance(value, str):
                    value = {"kind": value}
                if not isinstance(value, Mapping):
                    raise ConfigError(f"override {key}={value!r}: expected a mapping of gains or a kind name")
                _merge_section(data, key, dict(value))
            elif key in ("name", "description", "boundary_layer"):
                data[key] = value
            else:
                owners = [sec for sec in ("surface", "reaching", "adaptive") if key in _fields_of(data, sec)]
                if not owners:
                    allowed = ", ".join(
                        ["name", "description", "boundary_layer"]
                        + [f for sec in ("surface", "reaching", "adaptive") for f in _fields_of(data, sec)]
                    )
                    raise ConfigError(f"override {key}: unknown parameter of controller {self.name!r}; allowed: {allowed}")
                data[owners[0]][key] = value
        return ControllerConfig.from_dict(data, f"controller {self.name!r} override")


def _fields_of(data: dict, sec: str) -> list[str]:
    if sec == "adaptive":
        return [f.name for f in dataclasses.fields(AdaptiveLaw)]
    return [f.name for f in dataclasses.fields(_SECTIONS[sec][data[sec]["kind"]])]


def _merge_section(data: dict, sec: str, value: dict) -> None:
    base = dict(data[sec])
    if sec in _SECTIONS and "kind" in value and value["kind"] != base.get("kind"):
        registry = _SECTIONS[sec]
        if value["kind"] not in registry:
            raise ConfigError(f"{sec}.kind={value['kind']!r}: allowed: {', '.join(registry)}")
        names = {f.name for f in dataclasses.fields(registry[value["kind"]])}
        base = {k: v for k, v in base.items() if k in names}
    base.update(value)
    data[sec] = base


def _from_dict(data: Mapping[str, Any]) -> ControllerConfig:
    if not isinstance(data, Mapping):
        raise ConfigError(f"controller config: expected a mapping, got {type(data).__name__}")
    data = dict(data)
    parts: dict[str, Any] = {}
    for sec, registry in _SECTIONS.items():
        if sec not in data:
            continue
        raw = data.pop(sec)
        if not isinstance(raw, Mapping):
            raise ConfigError(f"{sec}: expected a mapping with a 'kind' key, got {raw!r}")
        raw = dict(raw)
        kind = raw.pop("kind", None)
        if kind is None:
            raise ConfigError(f"{sec}.kind: missing; allowed: {', '.join(registry)}")
        if kind not in registry:
            raise ConfigError(f"{sec}.kind={kind!r}: allowed: {', '.join(registry)}")
        parts[sec] = from_mapping(registry[kind], raw, sec)
    if "adaptive" in data:
        raw = data.pop("adaptive")
        if not isinstance(raw, Mapping):
            raise ConfigError(f"adaptive: expected a mapping, got {raw!r}")
        parts["adaptive"] = from_mapping(AdaptiveLaw, raw, "adaptive")
    return from_mapping(ControllerConfig, {**data, **parts})


class SlidingModeController:
    """Torque of the configured SMC from measured states, batched over leading axes.

    ``SlidingModeController(config, nominal_arm, dt)``; :meth:`step` maps (q, dq, ddq_d, e, e_dot, v_hat)
    to (tau, v_hat_next, s). Stateless: the adaptive estimates are passed in and returned.
    """

    #: per-row gains stack this object's arrays (see ``_util.stack_rows``)
    STACKABLE: ClassVar[bool] = True

    def __init__(self, config: ControllerConfig, nominal_arm: TwoLinkArm, dt: float):
        if not isinstance(config, ControllerConfig):
            raise TypeError(f"config must be a ControllerConfig, got {type(config).__name__}")
        if not (isinstance(dt, (int, float, np.floating)) and 0 < float(dt) < np.inf):
            raise ValueError(f"dt={dt!r}: the control period must be a finite number > 0 [s]")
        self.config = config
        self.surface = config.surface
        self.reaching = config.reaching
        self.adaptive = config.adaptive
        self.nominal_arm = nominal_arm
        self.dt = float(dt)
        bl = gain_array(config.boundary_layer, "boundary_layer", "controller")
        self._use_sat = bool(np.any(bl > 0))
        self._bl_on = bl > 0
        self._inv_bl = np.where(bl > 0, 1.0 / np.where(bl > 0, bl, 1.0), 0.0)
        self.model = NominalModel(nominal_arm)

    def __repr__(self) -> str:
        return f"SlidingModeController({self.config.name!r}, dt={self.dt})"

    def switch(self, s: np.ndarray, sgn_s: np.ndarray) -> np.ndarray:
        """sign(s), or sat(s / boundary_layer) on joints with a boundary layer (Remark 6)."""
        if not self._use_sat:
            return sgn_s
        return np.where(self._bl_on, np.clip(s * self._inv_bl, -1.0, 1.0), sgn_s)  # Remark 6

    def step(self, q, dq, ddq_d, e, e_dot, v_hat):
        """(tau, v_hat_next, s) for measured q, dq, desired ddq_d, errors e, e_dot (all (..., 2)) and
        estimates v_hat (..., 3, 2). Implements Eq. (20) / (53) / (55) / (57) with the configured parts."""
        s, terms = self.surface(e, e_dot)  # Eq. (4) / (50) / (54) and their derivative terms
        abs_s = np.abs(s)
        sgn_s = np.sign(s)
        reach = self.reaching.rate(s, abs_s, sgn_s)  # Eq. (15) / (52) / (55) / (57)
        comp = self.adaptive.compensation(v_hat, q, dq, self.switch(s, sgn_s))  # Eq. (20)
        u = ddq_d - terms + reach - comp  # Eq. (20): the bracket multiplied by M_hat
        tau = self.model_torque(q, dq, u)  # Eq. (20): M_hat u + C_hat dq + G_hat
        v_next = self.adaptive.step(v_hat, abs_s, q, dq, self.dt)  # Eq. (19), forward Euler
        return tau, v_next, s

    def model_torque(self, q, dq, u):
        """M_hat(q) u + C_hat(q, dq) dq + G_hat(q) of the nominal model (:class:`~.model.NominalModel`)."""
        return self.model.torque(q, dq, u)
