r"""Reaching laws of Zhang et al. (2022): the arctangent-modulated law of the proposed controller
(Eq. 15-16), controller 2's power-rate law (Eq. 52), controller 3's variable-rate law with F(s)
(Eq. 55) and controller 4's double-power law (Eq. 57).

A reaching law is a frozen dataclass of per-joint gains, called as ``law(s)`` -> the commanded
s_dot (the ideal closed loop, exact model and no disturbance, is s_dot = law(s)); the controller puts
it inside M_hat (...) of the torque. All functions are element-wise on arrays of shape (..., 2).

Symbols:

=========  ==========================================================================================
symbol     meaning
=========  ==========================================================================================
s          sliding variable [rad/s]
sig^b(s)   |s|^b sign(s), sign(0) = 0
N          N(s) = (h1 - arctan(h2 |s|^h3)) h4, in (0, h4 pi/2]                        (Eq. 16)
F          F(s) = f3 arccot(f2 |s|^f1), in (0, f3 pi/2]                                 (Eq. 55)
k1, b1     gain and exponent (> 1) of the fast power term
k2, b2     gain and exponent (0 < b2 < 1) of the fractional power term
k3         gain of the linear term
=========  ==========================================================================================

Numerics: arccot(x) for x >= 0 is computed as arctan2(1, x) (exact pi/2 at x = 0, no cancellation for
large x), and N(s) as h4 arctan2(1, h2 |s|^h3), which equals (pi/2 - arctan(h2 |s|^h3)) h4 since h1 is
fixed to pi/2 by Eq. (16); both stay > 0 for every finite s in floating point, where the literal
pi/2 - arctan(x) rounds to 0 for x > ~1e16.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from smc_gym.config_io import bounded, check_bounds

from ._util import Gain, set_arrays

__all__ = [
    "REACHING_LAWS",
    "ArctanReachingLaw",
    "DoublePowerReachingLaw",
    "NoBound",
    "PowerRateReachingLaw",
    "ReachingBoundInputs",
    "ReachingLaw",
    "VariableRateReachingLaw",
]

_W = "reaching"


@dataclass(frozen=True)
class ReachingBoundInputs:
    """What the reaching-time bound T2 of Eq. (41) needs from a law written as
    s_dot = -(k4 |s|^b1 + k5 |s|^b2) sign(s) - k3 s with constant gains (Eq. 26): the s-dependent
    modulation (N of Eq. 16, F of Eq. 55) taken at its most conservative value. Arrays per joint."""

    k4: np.ndarray  #: gain of the |s|^b1 term (> 0)
    k5: np.ndarray  #: gain of the |s|^b2 term (> 0)
    k3: np.ndarray  #: [1/s] gain of the linear term (>= 0; 0 = no linear term)
    b1: np.ndarray  #: exponent > 1
    b2: np.ndarray  #: exponent in (0, 1)


@dataclass(frozen=True)
class NoBound:
    """An explicit "no fixed-time bound" from a part, with the reason (one line)."""

    reason: str


def _positive(obj, names):
    """The declared ranges (the paper's constraints, on the fields), then the gains as arrays."""
    check_bounds(obj, _W)
    return set_arrays(obj, _W, names)


class _Law:
    def __call__(self, s: np.ndarray) -> np.ndarray:
        """The commanded s_dot for sliding variable ``s`` (see :meth:`rate`)."""
        s = np.asarray(s, dtype=np.float64)
        return self.rate(s, np.abs(s), np.sign(s))


@dataclass(frozen=True)
class ArctanReachingLaw(_Law):
    """The proposed arctangent-modulated reaching law, Eq. (15)-(16):
    s_dot = -(k1 |s|^b1 + k2 |s|^b2) sign(s) / N(s) - k3 s. Defaults: the paper's gains."""

    k1: Gain = field(default=2.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 15"))
    k2: Gain = field(default=2.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 15"))
    k3: Gain = field(default=2.0, metadata=bounded(0.0, None, "1/s", lo_open=True, note="Eq. 15"))
    b1: Gain = field(default=1.5, metadata=bounded(1.0, None, "", lo_open=True, note="Eq. 15"))
    b2: Gain = field(default=0.5, metadata=bounded(0.0, 1.0, "", lo_open=True, hi_open=True, note="Eq. 15"))
    #: must be pi/2 (to 1e-12)
    h1: Gain = field(default=math.pi / 2, metadata=bounded(math.pi / 2 - 1e-12, math.pi / 2 + 1e-12, "",
                                                           note="h1 = pi/2, Eq. 16"))
    h2: Gain = field(default=0.1, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 16"))
    h3: Gain = field(default=0.6, metadata=bounded(0.0, 1.0, "", lo_open=True, note="Eq. 16"))
    h4: Gain = field(default=0.7, metadata=bounded(2 / math.pi, None, "", lo_open=True, note="h4 > 2/pi, Eq. 16"))

    kind: ClassVar[str] = "arctan"
    #: search ranges for tuners (lower, upper, log, constraint); see :mod:`.schema`
    SEARCH: ClassVar[dict] = {
        "k1": (0.1, 100.0, True, "k1 > 0 (Eq. 15)"),
        "k2": (0.1, 100.0, True, "k2 > 0 (Eq. 15)"),
        "k3": (0.1, 100.0, True, "k3 > 0 (Eq. 15)"),
        "b1": (1.05, 3.0, False, "b1 > 1 (Eq. 15)"),
        "b2": (0.05, 0.95, False, "0 < b2 < 1 (Eq. 15)"),
        "h2": (0.01, 10.0, True, "h2 > 0 (Eq. 16)"),
        "h3": (0.05, 1.0, False, "0 < h3 <= 1 (Eq. 16)"),
        "h4": (0.64, 5.0, True, "h4 > 2/pi (Eq. 16)"),
    }

    def __post_init__(self) -> None:
        _positive(self, ("k1", "k2", "k3", "b1", "b2", "h1", "h2", "h3", "h4"))

    def N(self, s: np.ndarray) -> np.ndarray:
        """N(s) = (h1 - arctan(h2 |s|^h3)) h4 of Eq. (16), always in (0, h4 pi/2]."""
        return self._N(np.abs(np.asarray(s, dtype=np.float64)))

    def _N(self, abs_s):
        """N from |s|, Eq. (16) as h4 arctan2(1, h2 |s|^h3) (= h4 (pi/2 - arctan(h2 |s|^h3)))."""
        return self._h4 * np.arctan2(1.0, self._h2 * abs_s ** self._h3)  # Eq. (16), h1 = pi/2

    def fixed_time_inputs(self) -> ReachingBoundInputs:
        """Eq. (26)'s k4 = k1 / N, k5 = k2 / N with N at its maximum N(0) = h4 pi/2 (Eq. 16)."""
        n_max = self._h4 * math.pi / 2.0  # N(0), the maximum of Eq. (16)
        return ReachingBoundInputs(self._k1 / n_max, self._k2 / n_max, self._k3, self._b1, self._b2)  # Eq. (26)

    def rate(self, s, abs_s, sgn_s):
        """Eq. (15) given s, |s| and sign(s)."""
        return -(self._k1 * abs_s ** self._b1 + self._k2 * abs_s ** self._b2) * sgn_s / self._N(abs_s) \
            - self._k3 * s  # Eq. (15)


@dataclass(frozen=True)
class PowerRateReachingLaw(_Law):
    """Controller 2's reaching law, Eq. (52): s_dot = -k2 |s|^b2 sign(s) - k3 s."""

    k2: Gain = field(default=2.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 52"))
    k3: Gain = field(default=2.0, metadata=bounded(0.0, None, "1/s", lo_open=True, note="Eq. 52"))
    b2: Gain = field(default=0.5, metadata=bounded(0.0, 1.0, "", lo_open=True, hi_open=True, note="Eq. 52"))

    kind: ClassVar[str] = "power_rate"
    #: search ranges for tuners (lower, upper, log, constraint); see :mod:`.schema`
    SEARCH: ClassVar[dict] = {
        "k2": (0.1, 100.0, True, "k2 > 0 (Eq. 52)"),
        "k3": (0.1, 100.0, True, "k3 > 0 (Eq. 52)"),
        "b2": (0.05, 0.95, False, "0 < b2 < 1 (Eq. 52)"),
    }

    def __post_init__(self) -> None:
        _positive(self, ("k2", "k3", "b2"))

    def fixed_time_inputs(self) -> NoBound:
        """No bound: Eq. (52) lacks the |s|^b1 term that Eq. (41) needs (k10 = 0 in Eq. 33)."""
        return NoBound("power_rate reaching law (Eq. 52) has no |s|^b1 term: k10 = 0 in Eq. (33), no finite T2 (Eq. 41)")

    def rate(self, s, abs_s, sgn_s):
        """Eq. (52) given s, |s| and sign(s)."""
        return -self._k2 * abs_s ** self._b2 * sgn_s - self._k3 * s  # Eq. (52)


@dataclass(frozen=True)
class VariableRateReachingLaw(_Law):
    """Controller 3's variable-rate reaching law, Eq. (55): s_dot = -k2 |s|^b2 sign(s) / F(s) - k3 s,
    F(s) = f3 arccot(f2 |s|^f1). f1 = 0.5, f2 = 1, f3 = 1 by default (ref. [35]'s values are not given;
    docs/design.md section 2)."""

    k2: Gain = field(default=2.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 55"))
    k3: Gain = field(default=2.0, metadata=bounded(0.0, None, "1/s", lo_open=True, note="Eq. 55"))
    b2: Gain = field(default=0.5, metadata=bounded(0.0, 1.0, "", lo_open=True, hi_open=True, note="Eq. 55"))
    f1: Gain = field(default=0.5, metadata=bounded(0.0, 1.0, "", lo_open=True, note="Eq. 55"))
    f2: Gain = field(default=1.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 55"))
    f3: Gain = field(default=1.0, metadata=bounded(2 / math.pi, None, "", lo_open=True, note="f3 > 2/pi, Eq. 55"))

    kind: ClassVar[str] = "variable_rate"
    #: search ranges for tuners (lower, upper, log, constraint); see :mod:`.schema`
    SEARCH: ClassVar[dict] = {
        "k2": (0.1, 100.0, True, "k2 > 0 (Eq. 55)"),
        "k3": (0.1, 100.0, True, "k3 > 0 (Eq. 55)"),
        "b2": (0.05, 0.95, False, "0 < b2 < 1 (Eq. 55)"),
        "f1": (0.05, 1.0, False, "0 < f1 <= 1 (Eq. 55)"),
        "f2": (0.01, 10.0, True, "f2 > 0 (Eq. 55)"),
        "f3": (0.64, 5.0, True, "f3 > 2/pi (Eq. 55)"),
    }

    def __post_init__(self) -> None:
        _positive(self, ("k2", "k3", "b2", "f1", "f2", "f3"))

    def F(self, s: np.ndarray) -> np.ndarray:
        """F(s) = f3 arccot(f2 |s|^f1) of Eq. (55), always in (0, f3 pi/2]."""
        return self._F(np.abs(np.asarray(s, dtype=np.float64)))

    def _F(self, abs_s):
        """F from |s|, Eq. (55) with arccot x = arctan2(1, x) for x >= 0."""
        return self._f3 * np.arctan2(1.0, self._f2 * abs_s ** self._f1)  # Eq. (55): arccot x = arctan2(1, x)

    def fixed_time_inputs(self) -> NoBound:
        """No bound: Eq. (55) lacks the |s|^b1 term that Eq. (41) needs (k10 = 0 in Eq. 33)."""
        return NoBound("variable_rate reaching law (Eq. 55) has no |s|^b1 term: k10 = 0 in Eq. (33), no finite T2 (Eq. 41)")

    def rate(self, s, abs_s, sgn_s):
        """Eq. (55) given s, |s| and sign(s)."""
        return -self._k2 * abs_s ** self._b2 * sgn_s / self._F(abs_s) - self._k3 * s  # Eq. (55)


@dataclass(frozen=True)
class DoublePowerReachingLaw(_Law):
    """Controller 4's double-power reaching law, Eq. (57): s_dot = -k1 |s|^b1 sign(s) - k2 |s|^b2 sign(s)
    (no linear k3 term)."""

    k1: Gain = field(default=2.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 57"))
    k2: Gain = field(default=2.0, metadata=bounded(0.0, None, "", lo_open=True, note="Eq. 57"))
    b1: Gain = field(default=1.5, metadata=bounded(1.0, None, "", lo_open=True, note="Eq. 57"))
    b2: Gain = field(default=0.5, metadata=bounded(0.0, 1.0, "", lo_open=True, hi_open=True, note="Eq. 57"))

    kind: ClassVar[str] = "double_power"
    #: search ranges for tuners (lower, upper, log, constraint); see :mod:`.schema`
    SEARCH: ClassVar[dict] = {
        "k1": (0.1, 100.0, True, "k1 > 0 (Eq. 57)"),
        "k2": (0.1, 100.0, True, "k2 > 0 (Eq. 57)"),
        "b1": (1.05, 3.0, False, "b1 > 1 (Eq. 57)"),
        "b2": (0.05, 0.95, False, "0 < b2 < 1 (Eq. 57)"),
    }

    def __post_init__(self) -> None:
        _positive(self, ("k1", "k2", "b1", "b2"))

    def fixed_time_inputs(self) -> ReachingBoundInputs:
        """Eq. (57) is Eq. (26)'s form with k4 = k1, k5 = k2 and no linear term (k3 = 0)."""
        return ReachingBoundInputs(self._k1, self._k2, np.zeros_like(self._k1), self._b1, self._b2)

    def rate(self, s, abs_s, sgn_s):
        """Eq. (57) given s, |s| and sign(s)."""
        return -(self._k1 * abs_s ** self._b1 + self._k2 * abs_s ** self._b2) * sgn_s  # Eq. (57)


ReachingLaw = ArctanReachingLaw | PowerRateReachingLaw | VariableRateReachingLaw | DoublePowerReachingLaw

#: Reaching-law kinds by the name used in configs (``reaching.kind``). Every kind implements
#: ``rate(s, abs_s, sgn_s)`` and ``fixed_time_inputs() -> ReachingBoundInputs | NoBound`` (what the
#: fixed-time bound of :mod:`.theory` needs, or an explicit "no bound" with its reason).
REACHING_LAWS: dict[str, type] = {
    cls.kind: cls
    for cls in (ArctanReachingLaw, PowerRateReachingLaw, VariableRateReachingLaw, DoublePowerReachingLaw)
}
