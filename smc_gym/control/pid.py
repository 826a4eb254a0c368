r"""Independent-joint PID control on the tracking error, with anti-windup and optional gravity compensation.

    tau_i = -(Kp_i e_i + Ki_i z_i + Kd_i e_dot_i) [+ G_hat_i(q)],      z_i = integral of e_i dt

per joint i, with the measured e = q - q_d, e_dot = dq - dq_d (Astrom and Hagglund, *Advanced PID Control*,
ISA 2006, Ch. 3). The integrator z [rad s] is the policy state, (n_envs, 2), zero at the start of an episode
and reset per row on ``episode_start``; it is integrated by forward Euler at the control period dt, the
torque using z_k: z_(k+1) = z_k + dt e_k.

Anti-windup (Astrom and Hagglund 2006, Sec. 3.5, conditional integration with clamping): the integrator
holds (z_(k+1) = z_k) on a joint whose unsaturated torque exceeds tau_max and whose integration would push
it further out (e_k tau_k < 0, since z enters the torque as -Ki z), and is clamped to |z| <= z_max with
z_max = ``integral_limit`` (default tau_max / Ki: the integral term alone never exceeds the torque limit).

Tuning rule of the defaults (Kp, Ki, Kd left null): pole placement on the decoupled joint model
J_i e_i'' = tau_i with J_i = max_q M_hat_ii(q) of the nominal model (M11 at q2 = 0, M22 = p2), a triple real
pole at -omega: J s^3 + Kd s^2 + Kp s + Ki = J (s + omega)^3, i.e.

    Kd = 3 J omega,   Kp = 3 J omega^2,   Ki = J omega^3.

omega = 10 rad/s by default, the bandwidth of the computed-torque baseline (omega_n = 10), so the two are
compared at the same closed-loop speed. Why the largest inertia: the loop J' s^3 + Kd s^2 + Kp s + Ki is
stable (Routh-Hurwitz: Kd Kp > J' Ki) for every true inertia J' < 9 J, so J = max M_ii covers every arm
configuration (M_ii(q) <= J) with margin for model error; gravity and the joint coupling are left to the
integrator and the feedback, which is what makes it the independent-joint baseline.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from smc_gym.envs import OBS_E, OBS_EDOT, OBS_Q

from smc_gym.config_io import bounded, check_bounds

from ._util import Gain, gain_array, set_arrays
from .base import ConfiguredPolicy
from .env_access import env_attribute
from .family import FamilyConfig
from .model import NominalModel

__all__ = ["PIDConfig", "PIDPolicy", "pid_law", "pole_placement_gains"]

_W = "pid"


@dataclass(frozen=True)
class PIDConfig(FamilyConfig):
    """Independent-joint PID (module docstring). YAML schema::

        family: pid
        name: pid
        omega: 10.0                 # [rad/s] > 0, pole of the tuning rule (used for gains left null)
        kp: null                    # [N m / rad] > 0, or null: 3 J omega^2
        ki: null                    # [N m / (rad s)] > 0, or null: J omega^3
        kd: null                    # [N m s / rad] >= 0, or null: 3 J omega
        integral_limit: null        # [rad s] > 0, or null: tau_max / ki
        gravity_compensation: false # add G_hat(q) of the nominal model
    """

    family: ClassVar[str] = "pid"
    SEARCH: ClassVar[dict] = {
        "omega": (1.0, 100.0, True, "omega > 0 [rad/s] (pole placement)"),
        "kp": (1.0, 1e5, True, "kp > 0 [N m/rad]"),
        "ki": (1.0, 1e6, True, "ki > 0 [N m/(rad s)]"),
        "kd": (0.1, 1e4, True, "kd >= 0 [N m s/rad]"),
    }

    name: str = "pid"  #: controller name
    description: str = ""  #: one line for tables and plots
    #: triple pole of the tuning rule (gains left None)
    omega: Gain = field(default=10.0, metadata=bounded(0.0, None, "rad/s", lo_open=True, note="pole placement"))
    #: proportional gain; None: 3 J omega^2
    kp: Gain | None = field(default=None, metadata=bounded(0.0, None, "N m/rad", lo_open=True, note="or null"))
    #: integral gain; None: J omega^3
    ki: Gain | None = field(default=None, metadata=bounded(0.0, None, "N m/(rad s)", lo_open=True, note="or null"))
    #: derivative gain; None: 3 J omega
    kd: Gain | None = field(default=None, metadata=bounded(0.0, None, "N m s/rad", note="or null"))
    #: clamp of |z|; None: tau_max / ki
    integral_limit: Gain | None = field(default=None, metadata=bounded(0.0, None, "rad s", lo_open=True, note="or null"))
    gravity_compensation: bool = False  #: add G_hat(q)

    def __post_init__(self) -> None:
        check_bounds(self, _W)
        set_arrays(self, _W, ("omega",))
        for name in ("kp", "ki", "kd", "integral_limit"):
            if getattr(self, name) is not None:
                set_arrays(self, _W, (name,))


def pole_placement_gains(inertia: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Kp, Ki, Kd) placing the three poles of J s^3 + Kd s^2 + Kp s + Ki at -omega (module docstring)."""
    return 3.0 * inertia * omega**2, inertia * omega**3, 3.0 * inertia * omega  # J (s + omega)^3


class PIDPolicy(ConfiguredPolicy):
    """Independent-joint PID as a policy; state: the integrator z (n_envs, 2) [rad s]."""

    state_shape = (2,)
    state_name = "PID integrator z"

    def __init__(self, config: PIDConfig, nominal_arm, tau_max, dt: float):
        if not (isinstance(dt, (int, float, np.floating)) and 0 < float(dt) < np.inf):
            raise ValueError(f"dt={dt!r}: the control period must be a finite number > 0 [s]")
        self.model = NominalModel(nominal_arm)
        self.dt = float(dt)
        self._set_tau_max(tau_max)
        kp, ki, kd = pole_placement_gains(self.model.inertia_diagonal_max(), config._omega)
        self._kp = gain_array(config.kp, "kp", _W) if config.kp is not None else kp
        self._ki = gain_array(config.ki, "ki", _W) if config.ki is not None else ki
        self._kd = gain_array(config.kd, "kd", _W) if config.kd is not None else kd
        limit = config.integral_limit
        self._z_max = gain_array(limit, "integral_limit", _W) if limit is not None else self.tau_max / self._ki
        self._gravity = np.full(2, 1.0 if config.gravity_compensation else 0.0)  # per row with per-row gains
        self.configs = (config,)

    @classmethod
    def from_env(cls, config: PIDConfig, env) -> PIDPolicy:
        return cls(config, env_attribute(env, "nominal_arm"), env_attribute(env, "tau_max"), env_attribute(env, "dt"))

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """The gains in use (after the tuning rule): kp, ki, kd, z_max, per joint."""
        return {"kp": self._kp.copy(), "ki": self._ki.copy(), "kd": self._kd.copy(), "z_max": self._z_max.copy()}

    def _torque(self, obs, z):
        return pid_law(self, obs[:, OBS_E], obs[:, OBS_EDOT], obs[:, OBS_Q], z)


def pid_law(pid, e, e_dot, q, z):
    """(tau [N m], z_next [rad s]) of the PID law with anti-windup (module docstring) for any number of joints;
    ``pid`` has the per-joint arrays _kp, _ki, _kd, _z_max, _gravity, tau_max, the period dt and the
    nominal ``model`` (its gravity G_hat(q))."""
    tau = -(pid._kp * e + pid._ki * z + pid._kd * e_dot)  # PID on e (Astrom and Hagglund 2006, Ch. 3)
    if pid._gravity.any():
        tau = tau + pid._gravity * pid.model.gravity(q)  # optional gravity compensation G_hat(q)
    # conditional integration (Astrom and Hagglund 2006, Sec. 3.5): hold where saturated and winding up
    hold = (np.abs(tau) > pid.tau_max) & (e * tau < 0.0)
    z_next = np.where(hold, z, z + pid.dt * e)  # forward Euler of z_dot = e
    z_next = np.minimum(np.maximum(z_next, -pid._z_max), pid._z_max)  # clamp |z| <= z_max
    return tau, z_next
