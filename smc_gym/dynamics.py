r"""Rigid-body dynamics of the planar two-link arm, Eq. (3) of Zhang et al. (2022).

.. math::  M(q)\,\ddot q + C(q,\dot q)\,\dot q + G(q) = \tau + \tau_d

written in the *p-form* common to the two-link SMC literature, joint angles measured from the horizontal:

=========  ==========================================================================
symbol     meaning
=========  ==========================================================================
q, dq      joint angles [rad] and rates [rad/s], shape (..., 2)
tau        control torque [N m], shape (..., 2) (never includes the disturbance)
p1 .. p5   lumped inertial parameters: p1, p2, p3 [kg m^2], p4, p5 [kg m]
g          gravitational acceleration [m/s^2]
=========  ==========================================================================

::

    M(q)    = [[p1 + p2 + 2 p3 cos q2,  p2 + p3 cos q2],
               [p2 + p3 cos q2,         p2           ]]
    C(q,dq) = [[-p3 dq2 sin q2,  -p3 (dq1 + dq2) sin q2],
               [ p3 dq1 sin q2,   0                    ]]
    G(q)    = [p4 g cos q1 + p5 g cos(q1 + q2),  p5 g cos(q1 + q2)]

With the potential energy V = g (p4 sin q1 + p5 sin(q1 + q2)), G = dV/dq, and this C makes dM/dt - 2C
skew-symmetric. Every function here is batched over leading axes (numpy broadcasting) and float64.

The single env's hot loop uses :func:`rk4_step_scalar`, the same equations on Python floats (numpy's
per-call overhead would dominate a 2x2 problem); the two are tested to agree to rounding.
"""
from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np

GRAVITY = 9.8  #: [m/s^2] gravitational acceleration used by the paper's arm model


@dataclass(frozen=True)
class ArmParams:
    """Lumped parameters p1..p5 of the two-link arm (see the module docstring) and gravity g."""

    p1: float  #: [kg m^2] m1 lc1^2 + I1 + m2 l1^2
    p2: float  #: [kg m^2] m2 lc2^2 + I2
    p3: float  #: [kg m^2] m2 l1 lc2
    p4: float  #: [kg m]   m1 lc1 + m2 l1
    p5: float  #: [kg m]   m2 lc2
    g: float = GRAVITY  #: [m/s^2]

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ValueError(f"arm parameter {f.name}={v!r}: must be a finite number")
        if self.p1 <= 0 or self.p2 <= 0:
            raise ValueError(f"arm parameters p1={self.p1}, p2={self.p2}: must be > 0")
        # M(q) is positive definite for every q2 iff det = p1 p2 - p3^2 cos^2 q2 > 0 for all q2.
        if self.p1 * self.p2 <= self.p3**2:
            raise ValueError(
                f"arm parameters p1={self.p1}, p2={self.p2}, p3={self.p3}: need p1*p2 > p3^2 "
                "(otherwise M(q) is singular for some q2)"
            )

    @classmethod
    def from_physical(
        cls,
        m1: float,
        m2: float,
        l1: float,
        lc1: float,
        lc2: float,
        I1: float,
        I2: float,
        g: float = GRAVITY,
    ) -> "ArmParams":
        """Lump link masses [kg], lengths [m] and centre-of-mass inertias [kg m^2] into p1..p5."""
        for name, v in dict(m1=m1, m2=m2, l1=l1, lc1=lc1, lc2=lc2, I1=I1, I2=I2).items():
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"arm physical parameter {name}={v!r}: must be finite and >= 0")
        return cls(
            p1=m1 * lc1**2 + I1 + m2 * l1**2,
            p2=m2 * lc2**2 + I2,
            p3=m2 * l1 * lc2,
            p4=m1 * lc1 + m2 * l1,
            p5=m2 * lc2,
            g=g,
        )

    @classmethod
    def preset(cls, name: str) -> "ArmParams":
        """One of :data:`PRESETS` (``heavy``, ``light``)."""
        try:
            return PRESETS[name]
        except KeyError:
            raise ValueError(f"unknown arm preset {name!r}; known: {', '.join(sorted(PRESETS))}") from None

    def as_array(self) -> np.ndarray:
        """np.array([p1, p2, p3, p4, p5])."""
        return np.array(astuple(self)[:5], dtype=np.float64)

    def scaled(self, factor: float) -> "ArmParams":
        """All of p1..p5 times ``factor``: masses and inertias scaled together, geometry kept."""
        return ArmParams(*(factor * v for v in astuple(self)[:5]), g=self.g)


#: Arm presets of DESIGN.md section 2.
PRESETS: dict[str, ArmParams] = {
    # m1 = 0.5 kg, m2 = 1.5 kg, l1 = 1 m, l2 = 0.8 m, point masses at the link ends, I1 = I2 = 5 kg m^2
    "heavy": ArmParams.from_physical(m1=0.5, m2=1.5, l1=1.0, lc1=1.0, lc2=0.8, I1=5.0, I2=5.0),
    "light": ArmParams(p1=2.9, p2=0.76, p3=0.87, p4=3.04, p5=0.87),
}


class TwoLinkArm:
    """The two-link arm of Eq. (3) with parameters :class:`ArmParams`; all methods batched, float64."""

    def __init__(self, params: ArmParams):
        self.params = params

    def __repr__(self) -> str:
        return f"TwoLinkArm({self.params!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TwoLinkArm) and other.params == self.params

    def __hash__(self) -> int:
        return hash(self.params)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix M(q) [kg m^2], shape (..., 2, 2)."""
        p = self.params
        q = np.asarray(q, dtype=np.float64)
        c2 = np.cos(q[..., 1])
        m11 = p.p1 + p.p2 + 2.0 * p.p3 * c2
        m12 = p.p2 + p.p3 * c2
        m22 = np.full_like(c2, p.p2)
        return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Centrifugal/Coriolis matrix C(q, dq) [kg m^2/s], shape (..., 2, 2)."""
        p = self.params
        q, dq = np.broadcast_arrays(np.asarray(q, np.float64), np.asarray(dq, np.float64))
        h = p.p3 * np.sin(q[..., 1])
        dq1, dq2 = dq[..., 0], dq[..., 1]
        row1 = np.stack([-h * dq2, -h * (dq1 + dq2)], -1)
        row2 = np.stack([h * dq1, np.zeros_like(h)], -1)
        return np.stack([row1, row2], -2)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque G(q) [N m], shape (..., 2)."""
        p = self.params
        q = np.asarray(q, dtype=np.float64)
        c12 = np.cos(q[..., 0] + q[..., 1])
        g2 = p.p5 * p.g * c12
        return np.stack([p.p4 * p.g * np.cos(q[..., 0]) + g2, g2], -1)

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) dq + G(q) [N m], shape (..., 2)."""
        dq = np.asarray(dq, dtype=np.float64)
        return np.einsum("...ij,...j->...i", self.coriolis(q, dq), dq) + self.gravity(q)

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations ddq = M^-1 (tau - C dq - G) [rad/s^2]; ``tau`` excludes the disturbance."""
        p = self.params
        q, dq, tau = np.broadcast_arrays(
            np.asarray(q, np.float64), np.asarray(dq, np.float64), np.asarray(tau, np.float64)
        )
        return _ddq(p, q[..., 0], q[..., 1], dq[..., 0], dq[..., 1], tau[..., 0], tau[..., 1], np)

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Torque tau = M ddq + C dq + G [N m] that produces ``ddq``, Eq. (3) with tau_d = 0."""
        ddq = np.asarray(ddq, dtype=np.float64)
        return np.einsum("...ij,...j->...i", self.mass_matrix(q), ddq) + self.bias(q, dq)

    def energy(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Total mechanical energy 1/2 dq' M dq + V(q) [J], V = g (p4 sin q1 + p5 sin(q1 + q2))."""
        p = self.params
        q, dq = np.asarray(q, np.float64), np.asarray(dq, np.float64)
        kinetic = 0.5 * np.einsum("...i,...ij,...j->...", dq, self.mass_matrix(q), dq)
        potential = p.g * (p.p4 * np.sin(q[..., 0]) + p.p5 * np.sin(q[..., 0] + q[..., 1]))
        return kinetic + potential


def _ddq(p: ArmParams, q1, q2, dq1, dq2, t1, t2, m):
    """ddq = M^-1 (tau - C dq - G) in closed form, Eq. (3); ``m`` is ``math`` (floats) or ``numpy``."""
    return _ddq_c((p.p1, p.p2, p.p3, p.p4 * p.g, p.p5 * p.g), q1, q2, dq1, dq2, t1, t2, m)


def _ddq_c(c, q1, q2, dq1, dq2, t1, t2, m):
    """:func:`_ddq` with the constants c = (p1, p2, p3, p4 g, p5 g) unpacked once per step."""
    p1, p2, p3, p4g, p5g = c
    s2 = m.sin(q2)
    c2 = m.cos(q2)
    g2 = p5g * m.cos(q1 + q2)
    h = p3 * s2
    # right-hand side tau - C dq - G
    r1 = t1 + h * dq2 * (2.0 * dq1 + dq2) - p4g * m.cos(q1) - g2
    r2 = t2 - h * dq1 * dq1 - g2
    m11 = p1 + p2 + 2.0 * p3 * c2
    m12 = p2 + p3 * c2
    det = m11 * p2 - m12 * m12
    ddq1 = (p2 * r1 - m12 * r2) / det
    ddq2 = (m11 * r2 - m12 * r1) / det
    if m is np:
        return np.stack([ddq1, ddq2], -1)
    return ddq1, ddq2


# --- fixed-step integrators ---------------------------------------------------------------------
# The state is x = (q, dq); the torque tau is held constant over the step (zero-order hold) and the
# disturbance tau_d(t) is evaluated at each stage time.

INTEGRATORS = ("rk4", "euler")


def step_batched(arm: TwoLinkArm, q, dq, tau, t, dt, disturbance, method: str = "rk4"):
    """Advance (q, dq) of shape (N, 2) by ``dt`` [s] under the held torque ``tau`` (N, 2);
    ``disturbance(t) -> (N, 2)`` is evaluated at the stage times, t of shape (N,)."""
    p = arm.params
    c = (p.p1, p.p2, p.p3, p.p4 * p.g, p.p5 * p.g)

    def ddq(qq, dqq, tau_total):
        return _ddq_c(c, qq[..., 0], qq[..., 1], dqq[..., 0], dqq[..., 1],
                      tau_total[..., 0], tau_total[..., 1], np)

    if method == "euler":
        a = ddq(q, dq, tau + disturbance(t))
        return q + dt * dq, dq + dt * a
    half = 0.5 * dt
    k1a = ddq(q, dq, tau + disturbance(t))
    tau_mid = tau + disturbance(t + half)
    k2q = dq + half * k1a
    k2a = ddq(q + half * dq, k2q, tau_mid)
    k3q = dq + half * k2a
    k3a = ddq(q + half * k2q, k3q, tau_mid)
    k4q = dq + dt * k3a
    k4a = ddq(q + dt * k3q, k4q, tau + disturbance(t + dt))
    sixth = dt / 6.0
    q_new = q + sixth * (dq + 2.0 * k2q + 2.0 * k3q + k4q)
    dq_new = dq + sixth * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
    return q_new, dq_new


def step_scalar(p: ArmParams, q1, q2, dq1, dq2, t1, t2, t, dt, disturbance, method: str = "rk4"):
    """One step of one arm on Python floats; ``disturbance(t) -> (d1, d2)``. Same arithmetic as
    :func:`step_batched` (the native vector env matches the single env to rounding)."""
    c = (p.p1, p.p2, p.p3, p.p4 * p.g, p.p5 * p.g)
    if method == "euler":
        d1, d2 = disturbance(t)
        a1, a2 = _ddq_c(c, q1, q2, dq1, dq2, t1 + d1, t2 + d2, math)
        return q1 + dt * dq1, q2 + dt * dq2, dq1 + dt * a1, dq2 + dt * a2
    half = 0.5 * dt
    d1, d2 = disturbance(t)
    k1a1, k1a2 = _ddq_c(c, q1, q2, dq1, dq2, t1 + d1, t2 + d2, math)
    d1, d2 = disturbance(t + half)
    k2q1, k2q2 = dq1 + half * k1a1, dq2 + half * k1a2
    k2a1, k2a2 = _ddq_c(c, q1 + half * dq1, q2 + half * dq2, k2q1, k2q2, t1 + d1, t2 + d2, math)
    k3q1, k3q2 = dq1 + half * k2a1, dq2 + half * k2a2
    k3a1, k3a2 = _ddq_c(c, q1 + half * k2q1, q2 + half * k2q2, k3q1, k3q2, t1 + d1, t2 + d2, math)
    d1, d2 = disturbance(t + dt)
    k4q1, k4q2 = dq1 + dt * k3a1, dq2 + dt * k3a2
    k4a1, k4a2 = _ddq_c(c, q1 + dt * k3q1, q2 + dt * k3q2, k4q1, k4q2, t1 + d1, t2 + d2, math)
    sixth = dt / 6.0
    return (
        q1 + sixth * (dq1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1),
        q2 + sixth * (dq2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2),
        dq1 + sixth * (k1a1 + 2.0 * k2a1 + 2.0 * k3a1 + k4a1),
        dq2 + sixth * (k1a2 + 2.0 * k2a2 + 2.0 * k3a2 + k4a2),
    )
