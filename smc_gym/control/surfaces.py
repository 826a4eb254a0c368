r"""Sliding surfaces of Zhang et al. (2022): the proposed nonsingular fixed-time surface (Eq. 4-9),
the piecewise nonsingular fast terminal surface of their ref. [24] (controller 2, Eq. 50-51) and the
linear surface (controllers 3 and 4, Eq. 54/56).

Every surface is a frozen dataclass of its gains (per joint: a number or [joint 1, joint 2]) and is
called as ``s, terms = surface(e, e_dot)`` on arrays of shape (..., 2). ``terms`` is the part of the
surface's time derivative other than e_ddot,

    s_dot = e_ddot + terms,      terms = alpha_dot(e) + c3 phi_dot(e)        (Eq. 23)

which is what the controller cancels: tau = M_hat (ddq_d - terms + reaching - compensation) + ...

Symbols (ASCII names used in the code; i indexes the joint, all operations are element-wise):

=============  =====================================================================================
symbol         meaning
=============  =====================================================================================
e              tracking error q - q_d [rad]
e_dot          de/dt = dq - dq_d [rad/s]
sig^a(x)       |x|^a sign(x), computed as |x|^(a-1) x where that is finite
alpha          alpha(e) = c1 e + c2 sig^a1(e)                                       (Eq. 4)
alpha_dot      c1 e_dot + a1 c2 |e|^(a1-1) e_dot                                   (below Eq. 17)
phi            phi(e): sig^a2(e) if |e| >= mu, else n1 e + n2 f(e) sig^a3(e)        (Eq. 5)
f              f(e) = 1 + w1 cos(pi e / (2 mu))                                     (Eq. 5)
n1, n2         coefficients making phi and phi_dot continuous at |e| = mu          (Eq. 7-8)
phi_dot        d phi / dt                                                           (Eq. 9)
s_bar          e_dot + alpha(e) + c3 sig^a2(e), the branch selector of Eq. (5)      (Eq. 6)
s              sliding variable e_dot + alpha(e) + c3 phi(e) [rad/s]                (Eq. 4)
r1, r2         ref. [24]'s inner-branch coefficients (docs/design.md section 2)
=============  =====================================================================================

Departures from the paper, and why:

* Branch condition. Eq. (5) takes the outer branch when "s_bar = 0 or |e| >= mu". The code uses
  |e| >= mu alone. In floating point s_bar is exactly 0 only on a set of states of measure zero, and
  where it is (e.g. e = e_dot = 0) the paper's rule would select sig^a2, whose derivative
  a2 |e|^(a2-1) e_dot is the very singularity the inner branch exists to avoid (docs/design.md section 2).
  :meth:`FixedTimeSurface.s_bar` is still provided for diagnostics.
* The outer branch's |e|^(a2-1) is evaluated at max(|e|, mu), so it is never evaluated at e = 0
  (in a batch with both branches present both are computed and selected with ``np.where``; the clamp
  only affects discarded values).
* Controller 2 (ref. [24]). The paper defers r1, r2 to [24]; the project uses
  r1 = (2 - a2) mu^(a2-1), r2 = (a2 - 1) mu^(a2-2) with exponent 2 in the inner branch, i.e. Eq. (7)-(8)
  with w1 = 0, a3 = 2, which makes phi C1-continuous at |e| = mu. Its s_bar is e_dot + c1 e + c3 sig^a2(e)
  (the paper's text prints c2 there; it only matters for the branch rule, see above).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from smc_gym.config_io import bounded, check_bounds

from ._util import Gain, check, set_arrays
from .reaching import NoBound


@dataclass(frozen=True)
class SlidingBoundInputs:
    """What the sliding-time bound T1 of Eq. (14) needs: the gains of Eq. (11), arrays per joint."""

    c1: np.ndarray
    c2: np.ndarray
    c3: np.ndarray
    a1: np.ndarray
    a2: np.ndarray

__all__ = ["SURFACES", "FixedTimeSurface", "LinearSurface", "NonsingularTerminalSurface", "SlidingBoundInputs", "Surface"]


@dataclass(frozen=True)
class LinearSurface:
    """Linear sliding surface s = e_dot + c1 e, Eq. (54) (controller 3) and Eq. (56) (controller 4)."""

    c1: Gain = field(default=1.0, metadata=bounded(0.0, None, "1/s", lo_open=True, note="Eq. 54"))

    kind: ClassVar[str] = "linear"
    #: search ranges for tuners (lower, upper, log, constraint); see :mod:`.schema`
    SEARCH: ClassVar[dict] = {"c1": (0.1, 50.0, True, "c1 > 0 (Eq. 54)")}

    def __post_init__(self) -> None:
        check_bounds(self, "surface")
        set_arrays(self, "surface", ("c1",))

    def fixed_time_inputs(self) -> NoBound:
        """No fixed-time bound: on s = 0 the error decays exponentially, e_dot = -c1 e."""
        return NoBound("linear surface (Eq. 54): exponential convergence on s = 0, no fixed-time T1 (Eq. 14)")

    def __call__(self, e: np.ndarray, e_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, terms) with s = e_dot + c1 e (Eq. 54/56) and terms = c1 e_dot (the -M c1 e_dot of Eq. 55/57)."""
        s = e_dot + self._c1 * e  # Eq. (54)
        terms = self._c1 * e_dot  # Eq. (55): s_dot - e_ddot = c1 e_dot
        return s, terms


class _Piecewise:
    """The piecewise phi of Eq. (5)/(51) and its derivative Eq. (9), shared by both nonlinear surfaces.

    Subclasses set the arrays _a2, _mu, _n1, _n2, _a3, _w1 (shape (2,)) in ``__post_init__`` via
    :meth:`_init_phi`.
    """

    def _init_phi(self, a2, mu, n1, n2, a3, w1) -> None:
        consts = dict(_a2=a2, _mu=mu, _n1=n1, _n2=n2, _a3=a3, _w1=w1, _a2m1=a2 - 1.0, _a3m1=a3 - 1.0,
                      _k=np.pi / (2.0 * mu), _n2a3=n2 * a3, _n2w1k=n2 * w1 * np.pi / (2.0 * mu))
        for name, value in consts.items():
            object.__setattr__(self, name, np.asarray(value, dtype=np.float64))

    def _phi_pair(self, e: np.ndarray, e_dot: np.ndarray, abs_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(phi, phi_dot) of Eq. (5) and Eq. (9); outer branch where |e| >= mu.

        Only the branch(es) present in the batch are evaluated; with both present, both are computed
        on every element and selected with ``np.where``.
        """
        outer = abs_e >= self._mu
        if outer.all():
            return self._outer(e, e_dot, abs_e)
        if not outer.any():
            return self._inner(e, e_dot, abs_e)
        phi_out, phi_dot_out = self._outer(e, e_dot, abs_e)
        phi_in, phi_dot_in = self._inner(e, e_dot, abs_e)
        return np.where(outer, phi_out, phi_in), np.where(outer, phi_dot_out, phi_dot_in)

    def _outer(self, e, e_dot, abs_e):
        """Outer branch, |e| >= mu: phi = |e|^a2 sign(e) = |e|^(a2-1) e, phi_dot = a2 |e|^(a2-1) e_dot.
        |e| is clamped to mu so that |e|^(a2-1) is never evaluated at e = 0 (such values are discarded)."""
        pa2 = np.maximum(abs_e, self._mu) ** self._a2m1
        return pa2 * e, self._a2 * pa2 * e_dot  # Eq. (5) and Eq. (9), first branch

    def _inner(self, e, e_dot, abs_e):
        """Inner branch, |e| < mu: phi = n1 e + n2 f(e) sig^a3(e) and its derivative; a3 > 1, so
        |e|^(a3-1) is finite (0) at e = 0."""
        pa3 = abs_e ** self._a3m1  # |e|^(a3-1)
        sig_a3 = pa3 * e  # |e|^a3 sign(e)
        ang = self._k * e  # pi e / (2 mu)
        f = 1.0 + self._w1 * np.cos(ang)  # f(e) of Eq. (5)
        phi = self._n1 * e + self._n2 * f * sig_a3  # Eq. (5), second branch
        # Eq. (9): n1 e_dot + n2 a3 f(e) |e|^(a3-1) e_dot - n2 w1 sin(pi e/(2 mu)) sig^a3(e) pi e_dot/(2 mu)
        phi_dot = (self._n1 + self._n2a3 * f * pa3 - self._n2w1k * np.sin(ang) * sig_a3) * e_dot  # Eq. (9)
        return phi, phi_dot

    def phi(self, e: np.ndarray) -> np.ndarray:
        """phi(e) of Eq. (5) (Eq. (51) for the surface of [24])."""
        e = np.asarray(e, dtype=np.float64)
        return self._phi_pair(e, np.zeros_like(e), np.abs(e))[0]

    def phi_dot(self, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        """d phi(e(t)) / dt of Eq. (9)."""
        e, e_dot = np.broadcast_arrays(np.asarray(e, np.float64), np.asarray(e_dot, np.float64))
        return self._phi_pair(e, e_dot, np.abs(e))[1]

    def alpha(self, e: np.ndarray) -> np.ndarray:
        """alpha(e) = c1 e + c2 sig^a1(e) of Eq. (4)."""
        e = np.asarray(e, dtype=np.float64)
        return self._alpha_pair(e, np.zeros_like(e), np.abs(e))[0]

    def alpha_dot(self, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        """alpha_dot = c1 e_dot + a1 c2 |e|^(a1-1) e_dot (below Eq. 17)."""
        e, e_dot = np.broadcast_arrays(np.asarray(e, np.float64), np.asarray(e_dot, np.float64))
        return self._alpha_pair(e, e_dot, np.abs(e))[1]

    def s_bar(self, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        """s_bar = e_dot + alpha(e) + c3 sig^a2(e) of Eq. (6) (diagnostic; see the module docstring)."""
        e, e_dot = np.asarray(e, np.float64), np.asarray(e_dot, np.float64)
        sig_a2 = np.abs(e) ** self._a2 * np.sign(e)
        return e_dot + self.alpha(e) + self._c3 * sig_a2  # Eq. (6)

    def __call__(self, e: np.ndarray, e_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, terms): s = e_dot + alpha(e) + c3 phi(e) (Eq. 4 / Eq. 50) and
        terms = alpha_dot + c3 phi_dot (Eq. 17 / Eq. 53)."""
        abs_e = np.abs(e)
        phi, phi_dot = self._phi_pair(e, e_dot, abs_e)
        alpha, alpha_dot = self._alpha_pair(e, e_dot, abs_e)
        s = e_dot + alpha + self._c3 * phi  # Eq. (4)
        terms = alpha_dot + self._c3 * phi_dot  # Eq. (17): the -alpha_dot - c3 phi_dot of the torque
        return s, terms


@dataclass(frozen=True)
class FixedTimeSurface(_Piecewise):
    """The proposed nonsingular fixed-time sliding surface, Eq. (4)-(9) of Zhang et al. (2022).

    s = e_dot + c1 e + c2 sig^a1(e) + c3 phi(e), phi of Eq. (5) with n1, n2 of Eq. (7)-(8).
    Defaults are the paper's Case 1 gains.
    """

    c1: Gain = field(default=1.0, metadata=bounded(0.0, None, "1/s", lo_open=True, note="Eq. 4"))
    c2: Gain = field(default=1.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 4"))
    c3: Gain = field(default=1.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 4"))
    a1: Gain = field(default=1.8, metadata=bounded(1.0, None, "", lo_open=True, note="Eq. 4"))  #: paper: 9/5
    a2: Gain = field(default=5.0 / 9.0, metadata=bounded(0.5, 1.0, "", lo_open=True, hi_open=True, note="Eq. 5"))
    a3: Gain = field(default=1.8, metadata=bounded(1.0, 2.0, "", lo_open=True, hi_open=True, note="Eq. 5"))
    #: and w1 < 2 (a3 - 1) / pi (Eq. 5), below 2/pi since a3 < 2
    w1: Gain = field(default=0.4, metadata=bounded(0.0, 2.0 / math.pi, "", hi_open=True, note="w1 < 2 (a3 - 1) / pi, Eq. 5"))
    #: half-width of the inner branch
    mu: Gain = field(default=0.01, metadata=bounded(0.0, None, "rad", lo_open=True, note="Eq. 5"))

    kind: ClassVar[str] = "nonsingular_fixed_time"
    #: search ranges for tuners (lower, upper, log, constraint[, coupled]); see :mod:`.schema`
    SEARCH: ClassVar[dict] = {
        "c1": (0.1, 20.0, True, "c1 > 0 (Eq. 4)"),
        "c2": (0.1, 20.0, True, "c2 > 0 (Eq. 4)"),
        "c3": (0.1, 20.0, True, "c3 > 0 (Eq. 4)"),
        "a1": (1.05, 3.0, False, "a1 > 1 (Eq. 4)"),
        "a2": (0.52, 0.98, False, "0.5 < a2 < 1 (Eq. 5)"),
        "a3": (1.05, 1.95, False, "1 < a3 < 2 (Eq. 5)", "0 <= w1 < 2 (a3 - 1) / pi (Eq. 5)"),
        "w1": (0.0, 0.6, False, "0 <= w1 < 2 (a3 - 1) / pi (Eq. 5)", "0 <= w1 < 2 (a3 - 1) / pi (Eq. 5)"),
        "mu": (1e-3, 0.1, True, "mu > 0 [rad] (Eq. 5)"),
    }

    def __post_init__(self) -> None:
        w = "surface"
        check_bounds(self, w)
        a = set_arrays(self, w, ("c1", "c2", "c3", "a1", "a2", "a3", "w1", "mu"))
        w1_max = 2.0 * (a["a3"] - 1.0) / math.pi
        check(w, "w1", self.w1, a["w1"], lambda v: (v >= 0) & (v < w1_max),
              f"0 <= w1 < 2 (a3 - 1) / pi = {_fmt(w1_max)} (Eq. 5)")
        n1, n2 = fixed_time_coefficients(a["a2"], a["a3"], a["w1"], a["mu"])
        self._init_phi(a["a2"], a["mu"], n1, n2, a["a3"], a["w1"])
        object.__setattr__(self, "_a1m1", a["a1"] - 1.0)
        object.__setattr__(self, "_a1c2", a["a1"] * a["c2"])

    def fixed_time_inputs(self) -> SlidingBoundInputs:
        """The gains of the sliding-phase ODE e_dot = -(c1 e + c2 sig^a1(e) + c3 sig^a2(e)) (Eq. 11)."""
        return SlidingBoundInputs(self._c1, self._c2, self._c3, self._a1m1 + 1.0, self._a2)

    @property
    def n1(self) -> np.ndarray:
        """n1 of Eq. (7), per joint."""
        return self._n1.copy()

    @property
    def n2(self) -> np.ndarray:
        """n2 of Eq. (8), per joint."""
        return self._n2.copy()

    def _alpha_pair(self, e, e_dot, abs_e):
        """(alpha, alpha_dot): alpha = c1 e + c2 sig^a1(e) (Eq. 4), alpha_dot below Eq. (17)."""
        pa1 = abs_e ** self._a1m1  # |e|^(a1-1), a1 > 1: finite at e = 0
        alpha = (self._c1 + self._c2 * pa1) * e  # Eq. (4): c1 e + c2 |e|^a1 sign(e)
        alpha_dot = (self._c1 + self._a1c2 * pa1) * e_dot  # Eq. (17): c1 e_dot + a1 c2 |e|^(a1-1) e_dot
        return alpha, alpha_dot


@dataclass(frozen=True)
class NonsingularTerminalSurface(_Piecewise):
    """The surface of ref. [24] used by controller 2, Eq. (50)-(51): s = e_dot + c1 e + c3 phi(e),
    phi = sig^a2(e) for |e| >= mu, r1 e + r2 |e|^2 sign(e) inside, r1 = (2 - a2) mu^(a2-1),
    r2 = (a2 - 1) mu^(a2-2) (docs/design.md section 2). Defaults are the paper's gains."""

    c1: Gain = field(default=1.0, metadata=bounded(0.0, None, "1/s", lo_open=True, note="Eq. 50"))
    c3: Gain = field(default=1.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 50"))
    a2: Gain = field(default=5.0 / 9.0, metadata=bounded(0.5, 1.0, "", lo_open=True, hi_open=True, note="Eq. 51"))
    mu: Gain = field(default=0.01, metadata=bounded(0.0, None, "rad", lo_open=True, note="Eq. 51"))

    kind: ClassVar[str] = "nonsingular_terminal"
    #: search ranges for tuners (lower, upper, log, constraint); see :mod:`.schema`
    SEARCH: ClassVar[dict] = {
        "c1": (0.1, 20.0, True, "c1 > 0 (Eq. 50)"),
        "c3": (0.1, 20.0, True, "c3 > 0 (Eq. 50)"),
        "a2": (0.52, 0.98, False, "0.5 < a2 < 1 (Eq. 51)"),
        "mu": (1e-3, 0.1, True, "mu > 0 [rad] (Eq. 51)"),
    }

    def __post_init__(self) -> None:
        w = "surface"
        check_bounds(self, w)
        a = set_arrays(self, w, ("c1", "c3", "a2", "mu"))
        r1, r2 = terminal_coefficients(a["a2"], a["mu"])
        self._init_phi(a["a2"], a["mu"], r1, r2, np.full(2, 2.0), np.zeros(2))

    def fixed_time_inputs(self) -> NoBound:
        """No fixed-time bound: without the c2 sig^a1 term the settling time grows with e0."""
        return NoBound("surface of [24] (Eq. 50): c2 = 0, finite-time convergence dependent on e0, no fixed-time T1 (Eq. 14)")

    @property
    def r1(self) -> np.ndarray:
        """r1 = (2 - a2) mu^(a2-1), per joint."""
        return self._n1.copy()

    @property
    def r2(self) -> np.ndarray:
        """r2 = (a2 - 1) mu^(a2-2), per joint."""
        return self._n2.copy()

    def _alpha_pair(self, e, e_dot, abs_e):
        """(alpha, alpha_dot) = (c1 e, c1 e_dot): the linear part of Eq. (50) and its term in Eq. (53)."""
        return self._c1 * e, self._c1 * e_dot  # Eq. (50) and Eq. (53): alpha = c1 e, alpha_dot = c1 e_dot


def fixed_time_coefficients(a2, a3, w1, mu) -> tuple[np.ndarray, np.ndarray]:
    """n1, n2 of Eq. (7)-(8): the inner-branch coefficients that make phi and phi_dot continuous at mu."""
    a2, a3, w1, mu = (np.asarray(v, dtype=np.float64) for v in (a2, a3, w1, mu))
    den = a3 - np.pi * w1 / 2.0 - 1.0
    n1 = (a3 - np.pi * w1 / 2.0 - a2) / den * mu ** (a2 - 1.0)  # Eq. (7)
    n2 = (a2 - 1.0) / den * mu ** (a2 - a3)  # Eq. (8)
    return n1, n2


def terminal_coefficients(a2, mu) -> tuple[np.ndarray, np.ndarray]:
    """r1, r2 of the surface of [24] (Eq. 51, docs/design.md section 2): Eq. (7)-(8) with w1 = 0, a3 = 2."""
    a2, mu = np.asarray(a2, dtype=np.float64), np.asarray(mu, dtype=np.float64)
    r1 = (2.0 - a2) * mu ** (a2 - 1.0)  # Eq. (51), r1
    r2 = (a2 - 1.0) * mu ** (a2 - 2.0)  # Eq. (51), r2
    return r1, r2


def _fmt(arr: np.ndarray) -> str:
    vals = [f"{v:.6g}" for v in np.atleast_1d(arr)]
    return vals[0] if len(set(vals)) == 1 else "[" + ", ".join(vals) + "]"


Surface = LinearSurface | NonsingularTerminalSurface | FixedTimeSurface

#: Surface kinds by the name used in configs (``surface.kind``). Every kind implements ``__call__(e, e_dot)``
#: and ``fixed_time_inputs() -> SlidingBoundInputs | NoBound``.
SURFACES: dict[str, type] = {cls.kind: cls for cls in (FixedTimeSurface, NonsingularTerminalSurface, LinearSurface)}
