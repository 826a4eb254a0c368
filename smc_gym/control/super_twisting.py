r"""Super-twisting sliding-mode control (Levant 1993) on a linear surface, with the nominal model's
equivalent control.

Surface (the linear part of :mod:`.surfaces`, Eq. 54): s = e_dot + lam e per joint, lam = ``surface.c1``
[1/s]. Control law:

    tau = M_hat(q) (ddq_d - lam e_dot + v) + C_hat(q, dq) dq + G_hat(q)              (equivalent control)
    v   = -k1 |s|^(1/2) sign(s) + z,     z_dot = -k2 sign(s)                        (Levant 1993)

With the exact model the sliding variable obeys s_dot = v + d, d = M(q)^-1 tau_d, i.e. the super-twisting
loop s_dot = -k1 |s|^(1/2) sign(s) + xi, xi_dot = -k2 sign(s) + d_dot with xi = z + d. If |d_dot| <= L, the
sufficient condition of Levant (1998, Automatica 34(3), the differentiator's error dynamics, which are the
same equations)

    k2 > L,      k1^2 >= 4 L (k2 + L) / (k2 - L)

makes s = s_dot = 0 in finite time; then e decays as e_dot = -lam e. The config states the L it was
designed for and the check enforces the condition (a one-line ConfigError naming k1 or k2).

The disturbance class of case1 (paper: tau_d = 1 + 2 sin(2 pi t) N m on both joints, heavy arm):
d_dot = M^-1 tau_d_dot - M^-1 M_dot M^-1 tau_d with |tau_d| <= 3 N m, |tau_d_dot| <= 4 pi N m/s, and M_dot
linear in dq2 (M_dot = -p3 sin(q2) dq2 [[2, 1], [1, 0]]). Maximised over q2 and |dq2| <= 5 rad/s (the
reference's 3 rad/s plus the transient), |d_dot| <= 0.444 rad/s^3 on joint 1 and 2.604 rad/s^3 on joint 2
(tests/control/test_baselines.py recomputes it). The shipped gains are designed for L = 3 rad/s^3 > 2.604:
k2 = 2 L = 6, and k1 = 7 > sqrt(4 L (k2 + L) / (k2 - L)) = 6. For the light arm the same bound is 36.8
rad/s^3 on joint 2 (9.6 on joint 1), which the shipped gains do not cover, and measured there joint 2 keeps
an error: second-half RMSE 0.758 deg, max 1.30 deg, against 6.8e-5 deg on joint 1 (10 s episode,
``python -m smc_gym.evaluate --scenarios light-arm --controllers super-twisting --seeds 1``).

Discretisation: z is the policy state (n_envs, 2) [rad/s^2], zero at an episode start, integrated by forward
Euler at the control period: z_(k+1) = z_k - dt k2 sign(s_k); the torque uses z_k. sign(0) = 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from smc_gym.envs import OBS_DDQD, OBS_DQ, OBS_E, OBS_EDOT, OBS_Q

from smc_gym.config_io import bounded, check_bounds

from ._util import Gain, check, set_arrays
from .base import ConfiguredPolicy
from .env_access import env_attribute
from .family import FamilyConfig
from .model import NominalModel
from .surfaces import LinearSurface

__all__ = ["SuperTwistingConfig", "SuperTwistingPolicy", "levant_k1_min", "super_twisting_law"]

_W = "super_twisting"


def levant_k1_min(k2, L):
    """sqrt(4 L (k2 + L) / (k2 - L)), the least k1 of Levant's (1998) sufficient condition (needs k2 > L)."""
    k2, L = np.asarray(k2, np.float64), np.asarray(L, np.float64)
    return np.sqrt(4.0 * L * (k2 + L) / (k2 - L))  # Levant (1998): lambda^2 >= 4 C (alpha + C) / (alpha - C)


@dataclass(frozen=True)
class SuperTwistingConfig(FamilyConfig):
    """Super-twisting SMC (module docstring). YAML schema::

        family: super_twisting
        name: super-twisting
        surface: {kind: linear, c1: 10.0}   # s = e_dot + c1 e, c1 = lam [1/s]
        k1: 7.0     # [rad^(1/2)/s^(3/2)] gain of |s|^(1/2) sign(s); k1^2 >= 4 L (k2 + L)/(k2 - L)
        k2: 6.0     # [rad/s^3] gain of the integral term; k2 > L
        L: 3.0      # [rad/s^3] the bound on |d/dt (M^-1 tau_d)| the gains are designed for
    """

    family: ClassVar[str] = "super_twisting"
    SEARCH: ClassVar[dict] = {
        "k1": (0.5, 200.0, True, "k1^2 >= 4 L (k2 + L) / (k2 - L) (Levant 1998)", "k1^2 >= 4 L (k2 + L) / (k2 - L)"),
        "k2": (0.5, 1000.0, True, "k2 > L (Levant 1998)", "k2 > L and k1^2 >= 4 L (k2 + L) / (k2 - L)"),
    }

    name: str = "super-twisting"  #: controller name
    description: str = ""  #: one line for tables and plots
    surface: LinearSurface = field(default_factory=lambda: LinearSurface(c1=10.0))  #: s = e_dot + c1 e
    #: gain of -k1 |s|^(1/2) sign(s); and k1 >= sqrt(4 L (k2 + L) / (k2 - L)) (Levant 1998)
    k1: Gain = field(default=7.0, metadata=bounded(0.0, None, "rad^(1/2)/s^(3/2)", lo_open=True, note="Levant 1998"))
    #: gain of z_dot = -k2 sign(s); and k2 > L (Levant 1998)
    k2: Gain = field(default=6.0, metadata=bounded(0.0, None, "rad/s^3", lo_open=True, note="Levant 1998"))
    #: design bound on |d_dot|, d = M^-1 tau_d
    L: Gain = field(default=3.0, metadata=bounded(0.0, None, "rad/s^3", lo_open=True))

    def __post_init__(self) -> None:
        check_bounds(self, _W)
        a = set_arrays(self, _W, ("k1", "k2", "L"))
        check(_W, "k2", self.k2, a["k2"], lambda v: v > a["L"], f"k2 > L = {_fmt(a['L'])} (Levant 1998)")
        k1_min = levant_k1_min(a["k2"], a["L"])
        check(_W, "k1", self.k1, a["k1"], lambda v: v >= k1_min,
              f"k1 >= sqrt(4 L (k2 + L) / (k2 - L)) = {_fmt(k1_min)} (Levant 1998)")


def _fmt(arr) -> str:
    vals = [f"{v:.6g}" for v in np.atleast_1d(arr)]
    return vals[0] if len(set(vals)) == 1 else "[" + ", ".join(vals) + "]"


class SuperTwistingPolicy(ConfiguredPolicy):
    """Super-twisting SMC as a policy; state: the integral term z (n_envs, 2) [rad/s^2]."""

    state_shape = (2,)
    state_name = "super-twisting z"

    def __init__(self, config: SuperTwistingConfig, nominal_arm, tau_max, dt: float):
        if not (isinstance(dt, (int, float, np.floating)) and 0 < float(dt) < np.inf):
            raise ValueError(f"dt={dt!r}: the control period must be a finite number > 0 [s]")
        self.model = NominalModel(nominal_arm)
        self.surface = config.surface
        self._k1, self._k2 = config._k1, config._k2
        self.dt = float(dt)
        self._set_tau_max(tau_max)
        self.configs = (config,)

    @classmethod
    def from_env(cls, config: SuperTwistingConfig, env) -> SuperTwistingPolicy:
        return cls(config, env_attribute(env, "nominal_arm"), env_attribute(env, "tau_max"), env_attribute(env, "dt"))

    def _torque(self, obs, z):
        s, terms = self.surface(obs[:, OBS_E], obs[:, OBS_EDOT])  # s = e_dot + lam e, terms = lam e_dot (Eq. 54)
        return super_twisting_law(self, s, terms, obs[:, OBS_DDQD], obs[:, OBS_Q], obs[:, OBS_DQ], z)


def super_twisting_law(st, s, terms, ddq_d, q, dq, z):
    """(tau [N m], z_next) of the super-twisting law (module docstring) for any number of joints, from the
    surface s and its derivative terms lam e_dot; ``st`` has the per-joint arrays _k1, _k2, the period dt and
    the nominal ``model``."""
    sgn = np.sign(s)
    v = -st._k1 * np.sqrt(np.abs(s)) * sgn + z  # Levant (1993): -k1 |s|^(1/2) sign(s) + z
    u = ddq_d - terms + v  # equivalent control: s_dot = v with the exact model
    tau = st.model.torque(q, dq, u)  # M_hat u + C_hat dq + G_hat
    return tau, z - st.dt * st._k2 * sgn  # z_dot = -k2 sign(s), forward Euler
