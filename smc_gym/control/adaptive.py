r"""The adaptive disturbance-bound law, Eq. (19), and its compensation term, Eq. (20), of
Zhang et al. (2022), shared by all four controllers.

The lumped disturbance D = M^-1 tau_d is assumed bounded per joint by (Eq. 18)

    |D_i| <= v1_i + v2_i |q_i| + v3_i |dq_i|^2,

with unknown v1, v2, v3 > 0. Their estimates v_hat follow Eq. (19),

    v1_hat_dot = p1 (|s| - m1 v1_hat),  v2_hat_dot = p2 (|s| |q| - m2 v2_hat),
    v3_hat_dot = p3 (|s| |dq|^2 - m3 v3_hat),

integrated with forward Euler at the control period dt from v_hat(0) = 0 (docs/design.md section 2), and the
controller subtracts the compensation (v1_hat + v2_hat |q| + v3_hat |dq|^2) sign(s) inside M_hat (...).
q and dq are the *measured* joint angles and rates (the observation's), so measurement noise enters.

Symbols:

=========  ==========================================================================================
symbol     meaning
=========  ==========================================================================================
v_hat      estimates, array (..., 3, 2): v_hat[..., k, j] is v_(k+1) of joint j+1
p1..p3     adaptation rates (> 0); not the arm's p-parameters
m1..m3     leakage (sigma-modification) gains (> 0); not link masses
s          sliding variable of the controller's surface [rad/s]
q, dq      measured joint angles [rad] and rates [rad/s], (..., 2)
=========  ==========================================================================================

With v_hat(0) = 0 the estimates stay >= 0 and v1_hat <= sup|s| / m1 (likewise v2, v3 with |q|, |dq|^2):
the leakage bounds them, which is what makes Eq. (30) hold.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from smc_gym.config_io import bounded, check_bounds

from ._util import Gain, set_arrays

__all__ = ["AdaptiveLaw"]

_NAMES = ("p1", "p2", "p3", "m1", "m2", "m3")


_RATE = bounded(0.0, None, "", lo_open=True, note="Eq. 19")  #: the range of every gain of the law


@dataclass(frozen=True)
class AdaptiveLaw:
    """Adaptive law of Eq. (19) and compensation of Eq. (20); defaults are the paper's gains."""

    p1: Gain = field(default=0.008, metadata=_RATE)  #: adaptation rate of v1_hat
    p2: Gain = field(default=0.008, metadata=_RATE)  #: adaptation rate of v2_hat
    p3: Gain = field(default=0.008, metadata=_RATE)  #: adaptation rate of v3_hat
    m1: Gain = field(default=0.01, metadata=_RATE)  #: leakage of v1_hat
    m2: Gain = field(default=0.01, metadata=_RATE)  #: leakage of v2_hat
    m3: Gain = field(default=0.01, metadata=_RATE)  #: leakage of v3_hat

    #: search ranges for tuners (lower, upper, log, constraint); see :mod:`.schema`
    SEARCH: ClassVar[dict] = {name: (1e-4, 1.0, True, f"{name} > 0 (Eq. 19)") for name in _NAMES}

    def __post_init__(self) -> None:
        check_bounds(self, "adaptive")
        a = set_arrays(self, "adaptive", _NAMES)
        # p_k and p_k m_k of Eq. (19), stacked like v_hat: (3, 2)
        object.__setattr__(self, "_p", np.stack([a["p1"], a["p2"], a["p3"]]))
        object.__setattr__(self, "_pm", np.stack([a["p1"] * a["m1"], a["p2"] * a["m2"], a["p3"] * a["m3"]]))

    @staticmethod
    def initial_state(n_envs: int | None = None) -> np.ndarray:
        """v_hat(0) = 0: shape (n_envs, 3, 2), or (3, 2) when ``n_envs`` is None."""
        return np.zeros((3, 2) if n_envs is None else (n_envs, 3, 2))

    @staticmethod
    def regressor(abs_s: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """(|s|, |s| |q|, |s| |dq|^2) stacked as (..., 3, 2): the driving terms of Eq. (19)."""
        g = np.empty((*np.shape(abs_s)[:-1], 3, np.shape(abs_s)[-1]))  # (..., 3, joints)
        g[..., 0, :] = abs_s
        g[..., 1, :] = abs_s * np.abs(q)
        g[..., 2, :] = abs_s * (dq * dq)
        return g

    def rate(self, v_hat: np.ndarray, abs_s: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """v_hat_dot of Eq. (19), shape (..., 3, 2): p (regressor - m v_hat) row by row."""
        return self._p * self.regressor(abs_s, q, dq) - self._pm * v_hat  # Eq. (19)

    def step(self, v_hat: np.ndarray, abs_s: np.ndarray, q: np.ndarray, dq: np.ndarray, dt: float) -> np.ndarray:
        """v_hat after one control period: forward Euler of Eq. (19), v_hat + dt * v_hat_dot (a new array)."""
        return v_hat + dt * self.rate(v_hat, abs_s, q, dq)  # Eq. (19), forward Euler

    def bound(self, v_hat: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Estimated disturbance bound v1_hat + v2_hat |q| + v3_hat |dq|^2 of Eq. (18), (..., 2)."""
        return v_hat[..., 0, :] + v_hat[..., 1, :] * np.abs(q) + v_hat[..., 2, :] * (dq * dq)  # Eq. (18)

    def compensation(self, v_hat: np.ndarray, q: np.ndarray, dq: np.ndarray, switch: np.ndarray) -> np.ndarray:
        """(v1_hat + v2_hat |q| + v3_hat |dq|^2) * switch, Eq. (20); ``switch`` is sign(s) (or its
        boundary-layer saturation, Remark 6)."""
        return self.bound(v_hat, q, dq) * switch  # Eq. (20)
