r"""Computed-torque control (inverse dynamics of the nominal model plus PD), the textbook manipulator
controller (Spong, Hutchinson, Vidyasagar, *Robot Modeling and Control*, 2006, Sec. 8.3; Siciliano et al.,
*Robotics: Modelling, Planning and Control*, 2009, Sec. 8.5.2).

    tau = M_hat(q) (ddq_d - Kd e_dot - Kp e) + C_hat(q, dq) dq + G_hat(q)

with the measured q, dq and the nominal model M_hat, C_hat, G_hat (the env's ``nominal_arm``). With an exact
model and no disturbance the error obeys the linear dynamics e'' + Kd e' + Kp e = 0 per joint; the defaults
Kp = 100 s^-2, Kd = 20 s^-1 make it critically damped with omega_n = sqrt(Kp) = 10 rad/s, zeta = Kd / (2
omega_n) = 1. A disturbance tau_d enters as e'' + Kd e' + Kp e = M^-1 tau_d: a bounded error, not zero.

Symbols: e = q - q_d [rad], e_dot = dq - dq_d [rad/s] (from the observation), Kp [1/s^2], Kd [1/s] per joint.
Stateless: predict returns ``None`` as the state.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from smc_gym.envs import OBS_DDQD, OBS_DQ, OBS_E, OBS_EDOT, OBS_Q

from smc_gym.config_io import bounded, check_bounds

from ._util import Gain, set_arrays
from .base import ConfiguredPolicy
from .env_access import env_attribute
from .family import FamilyConfig
from .model import NominalModel

__all__ = ["ComputedTorqueConfig", "ComputedTorquePolicy"]

_W = "computed_torque"
_HURWITZ = "Hurwitz: e'' + kd e' + kp e = 0"  #: where the gains' ranges come from


@dataclass(frozen=True)
class ComputedTorqueConfig(FamilyConfig):
    """Computed-torque control: the PD gains of the linearised error dynamics. YAML schema::

        family: computed_torque
        name: computed-torque
        kp: 100.0      # [1/s^2] > 0, a number or [joint 1, joint 2]
        kd: 20.0       # [1/s]   > 0
    """

    family: ClassVar[str] = "computed_torque"
    SEARCH: ClassVar[dict] = {
        "kp": (1.0, 1e4, True, "kp > 0 [1/s^2] (Hurwitz: e'' + kd e' + kp e = 0)"),
        "kd": (0.1, 500.0, True, "kd > 0 [1/s] (Hurwitz: e'' + kd e' + kp e = 0)"),
    }

    name: str = "computed-torque"  #: controller name
    description: str = ""  #: one line for tables and plots
    #: proportional gain, omega_n^2
    kp: Gain = field(default=100.0, metadata=bounded(0.0, None, "1/s^2", lo_open=True, note=_HURWITZ))
    #: derivative gain, 2 zeta omega_n
    kd: Gain = field(default=20.0, metadata=bounded(0.0, None, "1/s", lo_open=True, note=_HURWITZ))

    def __post_init__(self) -> None:
        # e'' + kd e' + kp e = 0 is exponentially stable iff kp > 0 and kd > 0 (Routh-Hurwitz, 2nd order)
        check_bounds(self, _W)
        set_arrays(self, _W, ("kp", "kd"))


class ComputedTorquePolicy(ConfiguredPolicy):
    """Computed-torque control as a policy (module docstring); ``from_env(config, env)``."""

    def __init__(self, config: ComputedTorqueConfig, nominal_arm, tau_max):
        self.model = NominalModel(nominal_arm)
        self._kp, self._kd = config._kp, config._kd
        self._set_tau_max(tau_max)
        self.configs = (config,)

    @classmethod
    def from_env(cls, config: ComputedTorqueConfig, env) -> ComputedTorquePolicy:
        return cls(config, env_attribute(env, "nominal_arm"), env_attribute(env, "tau_max"))

    def _torque(self, obs, state):
        q, dq = obs[:, OBS_Q], obs[:, OBS_DQ]
        u = obs[:, OBS_DDQD] - self._kd * obs[:, OBS_EDOT] - self._kp * obs[:, OBS_E]  # ddq_d - Kd e_dot - Kp e
        return self.model.torque(q, dq, u), None  # M_hat u + C_hat dq + G_hat (Spong et al. 2006, Sec. 8.3)
