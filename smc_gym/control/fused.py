r"""The compiled step of the sliding-mode controllers: :meth:`SlidingModeController.step` for a batch of
rows, its element-wise arithmetic fused into numba kernels and its transcendental functions (powers,
arctan2, cos, sin) left to numpy's ufuncs, so that tau and v_hat equal the numpy parts' bit for bit
(``tests/control/test_fused.py``). What it saves: the ~60 numpy expressions of the parts, each a pass
over the batch with a temporary and a (2,)-gain broadcast, and the inner branch of Eq. (5) evaluated on
every element of a batch that has both branches.

One step of n rows, 2 joints each (symbols of :mod:`.controller`, :mod:`.surfaces`, :mod:`.reaching`):

1. ``_surface_bases`` (kernel): the bases |e| and exponents of the surface's powers, |e|^(a1-1) and
   |e|^(a2-1) where |e| >= mu, |e|^(a3-1) where |e| < mu, and the angles pi e / (2 mu) of the elements
   inside mu;
2. numpy: those powers, cos and sin of the inner angles, and the nominal model's cos q1, cos q2, sin q2,
   cos(q1 + q2) (stage 1 writes q1, q2, q1 + q2);
3. ``_surface_rows`` (kernel): s, terms (Eq. 4-9, Eq. 50-51 or Eq. 54), |s|;
4. numpy: the reaching law's powers |s|^b (b1, b2, and h3 or f1) and its arctan2 (Eq. 16 / Eq. 55);
5. ``_torque_rows`` (kernel): the reaching law (Eq. 15 / 52 / 55 / 57), the switching function
   (sign, or Remark 6's saturation), the compensation (Eq. 20), u, tau = M_hat u + C_hat dq + G_hat
   (Eq. 20), v_hat after one period (Eq. 19, forward Euler), and tau / tau_max.

Each expression keeps the operation order of the numpy parts (that is what makes the results equal);
a change to a part's formula must be made here too (the equality test fails otherwise). Gains are
(R, 2) tables, R = 1 (one gain set) or n (per-row gains, :meth:`~.base.ConfiguredPolicy.with_row_gains`).
Kernels compile on first use and are cached in the user's cache folder, never in the package
(:func:`smc_gym.dynamics.kernel`).
"""
from __future__ import annotations

import numpy as np

from smc_gym.dynamics import TwoLinkArm, kernel

from .reaching import ArctanReachingLaw, DoublePowerReachingLaw, PowerRateReachingLaw, VariableRateReachingLaw
from .surfaces import FixedTimeSurface, LinearSurface, NonsingularTerminalSurface

__all__ = ["FusedStep", "fused_step"]

LINEAR, FIXED_TIME, TERMINAL = 0, 1, 2  #: surface codes
ARCTAN, POWER_RATE, VARIABLE_RATE, DOUBLE_POWER = 0, 1, 2, 3  #: reaching-law codes
_SURFACES = {LinearSurface: LINEAR, FixedTimeSurface: FIXED_TIME, NonsingularTerminalSurface: TERMINAL}
#: reaching law -> (code, its gains in table order, the exponents of its powers, the factor inside arctan2)
_REACHING = {
    ArctanReachingLaw: (ARCTAN, ("k1", "k2", "k3", "h4"), ("b1", "b2", "h3"), "h2"),  # Eq. (15)-(16)
    PowerRateReachingLaw: (POWER_RATE, ("k2", "k3"), ("b2",), None),  # Eq. (52)
    VariableRateReachingLaw: (VARIABLE_RATE, ("k2", "k3", "f3"), ("b2", "f1"), "f2"),  # Eq. (55)
    DoublePowerReachingLaw: (DOUBLE_POWER, ("k1", "k2"), ("b1", "b2"), None),  # Eq. (57)
}
#: the surface table's rows (piecewise surfaces; the linear one uses c1 only)
_SURFACE_GAINS = ("_c1", "_c2", "_c3", "_a1m1", "_a1c2", "_a2", "_a2m1", "_mu", "_a3m1", "_n1", "_n2", "_k", "_w1",
                  "_n2a3", "_n2w1k")


# --- kernels ------------------------------------------------------------------------------------
@kernel
def _surface_bases(obs, code, SG, base, expo, ang, idx, angles):  # pragma: no cover - compiled
    """Stage 1: base[m] = |e| and expo[m] the exponent of the surface's m-th power per element (m = 0:
    a1 - 1 (fixed-time surface only); last: a2 - 1 outside mu, a3 - 1 inside); ang[:count], idx[:count]
    the angles k e and flat indices (2 i + j) of the elements inside mu; ``angles`` the rows q1, q2,
    q1 + q2 of the nominal model's trigonometry. Returns count."""
    n, last, count = obs.shape[0], base.shape[0] - 1, 0
    for i in range(n):
        q1, q2 = obs[i, 0], obs[i, 1]
        angles[0, i], angles[1, i], angles[2, i] = q1, q2, q1 + q2
    if code == LINEAR:  # no powers
        return 0
    one = SG.shape[1] == 1
    for i in range(n):
        r = 0 if one else i
        for j in range(2):
            e = obs[i, 10 + j]
            abs_e = abs(e)
            if code == FIXED_TIME:
                base[0, i, j] = abs_e
                expo[0, i, j] = SG[3, r, j]  # a1 - 1
            base[last, i, j] = abs_e
            if abs_e >= SG[7, r, j]:  # |e| >= mu: the outer branch of Eq. (5)
                expo[last, i, j] = SG[6, r, j]  # a2 - 1 (|e| = max(|e|, mu) here)
            else:
                expo[last, i, j] = SG[8, r, j]  # a3 - 1
                ang[count] = SG[11, r, j] * e  # pi e / (2 mu)
                idx[count] = 2 * i + j
                count += 1
    return count


@kernel
def _surface_rows(obs, code, SG, P, cos_in, sin_in, idx, count, s_out, terms, abs_s):  # pragma: no cover
    """Stage 3: s and terms of the surface (Eq. 4 / 50 / 54 and Eq. 17 / 53 / 55) and |s|, from the
    powers P of stage 1 and cos, sin of the inner angles (element idx[c] -> cos_in[c], sin_in[c])."""
    n, last = obs.shape[0], P.shape[0] - 1
    one = SG.shape[1] == 1
    c = 0
    for i in range(n):
        r = 0 if one else i
        for j in range(2):
            e, e_dot = obs[i, 10 + j], obs[i, 12 + j]
            c1 = SG[0, r, j]
            if code == LINEAR:
                s = e_dot + c1 * e  # Eq. (54)
                t = c1 * e_dot  # Eq. (55)
            else:
                pb = P[last, i, j]
                if c < count and idx[c] == 2 * i + j:  # inner branch, |e| < mu
                    f = 1.0 + SG[12, r, j] * cos_in[c]  # f(e) of Eq. (5)
                    sig_a3 = pb * e
                    phi = SG[9, r, j] * e + SG[10, r, j] * f * sig_a3  # Eq. (5), second branch
                    phi_dot = (SG[9, r, j] + SG[13, r, j] * f * pb - SG[14, r, j] * sin_in[c] * sig_a3) * e_dot  # Eq. (9)
                    c += 1
                else:  # outer branch
                    phi = pb * e  # Eq. (5), first branch
                    phi_dot = SG[5, r, j] * pb * e_dot  # Eq. (9), first branch
                if code == FIXED_TIME:
                    pa1 = P[0, i, j]
                    alpha = (c1 + SG[1, r, j] * pa1) * e  # Eq. (4)
                    alpha_dot = (c1 + SG[4, r, j] * pa1) * e_dot  # Eq. (17)
                else:
                    alpha = c1 * e  # Eq. (50)
                    alpha_dot = c1 * e_dot  # Eq. (53)
                c3 = SG[2, r, j]
                s = e_dot + alpha + c3 * phi  # Eq. (4) / (50)
                t = alpha_dot + c3 * phi_dot  # Eq. (17) / (53)
            s_out[i, j] = s
            terms[i, j] = t
            abs_s[i, j] = abs(s)


@kernel
def _torque_rows(obs, v_hat, s_arr, terms, abs_s, P, atan, code, RG, use_sat, BL, AD, dt, model, cos3, sin2,
                 inv_tau_max, action, v_next):  # pragma: no cover - compiled
    """Stage 5: the reaching law from the powers P = |s|^b and atan (stage 4), the switching function,
    the compensation, u, tau of the nominal model (Eq. 20; ``cos3`` = cos q1, cos q2, cos(q1 + q2) and
    ``sin2`` = sin q2 per row), v_hat after one period (Eq. 19) and the action tau / tau_max."""
    n = obs.shape[0]
    one = RG.shape[1] == 1
    p1, p2, p3, p4g, p5g = model
    for i in range(n):
        r = 0 if one else i
        u1 = u2 = 0.0
        for j in range(2):
            s, a_s = s_arr[i, j], abs_s[i, j]
            sgn = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else (0.0 if s == 0.0 else s))  # np.sign
            if code == ARCTAN:  # Eq. (15), N = h4 arctan2(1, h2 |s|^h3) (Eq. 16)
                reach = -(RG[0, r, j] * P[0, i, j] + RG[1, r, j] * P[1, i, j]) * sgn / (RG[3, r, j] * atan[i, j]) \
                    - RG[2, r, j] * s
            elif code == POWER_RATE:  # Eq. (52)
                reach = -RG[0, r, j] * P[0, i, j] * sgn - RG[1, r, j] * s
            elif code == VARIABLE_RATE:  # Eq. (55), F = f3 arctan2(1, f2 |s|^f1)
                reach = -RG[0, r, j] * P[0, i, j] * sgn / (RG[2, r, j] * atan[i, j]) - RG[1, r, j] * s
            else:  # Eq. (57)
                reach = -(RG[0, r, j] * P[0, i, j] + RG[1, r, j] * P[1, i, j]) * sgn
            sw = sgn
            if use_sat and BL[0, r, j] != 0.0:  # Remark 6: sat(s / boundary_layer)
                x = s * BL[1, r, j]
                sw = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
            q, dq = obs[i, j], obs[i, 2 + j]
            abs_q, dq_sq = abs(q), dq * dq
            v1, v2, v3 = v_hat[i, 0, j], v_hat[i, 1, j], v_hat[i, 2, j]
            comp = (v1 + v2 * abs_q + v3 * dq_sq) * sw  # Eq. (18), (20)
            uj = obs[i, 8 + j] - terms[i, j] + reach - comp  # Eq. (20): the bracket
            if j == 0:
                u1 = uj
            else:
                u2 = uj
            v_next[i, 0, j] = v1 + dt * (AD[0, r, j] * a_s - AD[3, r, j] * v1)  # Eq. (19), forward Euler
            v_next[i, 1, j] = v2 + dt * (AD[1, r, j] * (a_s * abs_q) - AD[4, r, j] * v2)
            v_next[i, 2, j] = v3 + dt * (AD[2, r, j] * (a_s * dq_sq) - AD[5, r, j] * v3)
        # M_hat u + C_hat dq + G_hat (smc_gym.control.model.NominalModel.torque, in its order)
        dq1, dq2 = obs[i, 2], obs[i, 3]
        cq1, c2, s2, c12 = cos3[0, i], cos3[1, i], sin2[i], cos3[2, i]
        h = p3 * s2
        m12 = p2 + p3 * c2
        g2 = p5g * c12
        tau1 = (p1 + p2 + 2.0 * p3 * c2) * u1 + m12 * u2 - h * dq2 * (2.0 * dq1 + dq2) + p4g * cq1 + g2
        tau2 = m12 * u1 + p2 * u2 + h * dq1 * dq1 + g2
        action[i, 0] = tau1 * inv_tau_max[0, r, 0]
        action[i, 1] = tau2 * inv_tau_max[0, r, 1]


# --- the step ------------------------------------------------------------------------------------
def _table(arrays, n_rows: int) -> np.ndarray:
    """(len(arrays), R, 2) float64 table of per-joint gains ((2,) each, or (R, 2) with per-row gains)."""
    return np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(a, np.float64), (n_rows, 2)) for a in arrays]))


class FusedStep:
    """The compiled :meth:`SlidingModeController.step` of one controller (see the module docstring):
    :meth:`action` maps observations (n, OBS_DIM) and v_hat (n, 3, 2) to (tau / tau_max, v_hat_next)."""

    def __init__(self, controller, tau_max: np.ndarray, n_rows: int = 1):
        surface, reaching, adaptive = controller.surface, controller.reaching, controller.adaptive
        self.surface_code = _SURFACES[type(surface)]
        self.reach_code, gains, exponents, inner = _REACHING[type(reaching)]
        if self.surface_code == LINEAR:
            self.SG = _table([surface._c1], n_rows)
        else:
            zero = np.zeros(2)
            values = {name: getattr(surface, name, zero) for name in _SURFACE_GAINS}
            self.SG = _table([values[name] for name in _SURFACE_GAINS], n_rows)
        self.n_pow = {LINEAR: 0, FIXED_TIME: 2, TERMINAL: 1}[self.surface_code]
        self.RG = _table([getattr(reaching, "_" + g) for g in gains], n_rows)
        self._exponents = [getattr(reaching, "_" + g) for g in exponents]
        self._inner = None if inner is None else getattr(reaching, "_" + inner)
        p, pm = adaptive._p, adaptive._pm  # (3, 2) or (R, 3, 2)
        self.AD = _table([p[..., k, :] for k in range(3)] + [pm[..., k, :] for k in range(3)], n_rows)
        self.use_sat = bool(controller._use_sat)
        self.BL = _table([np.asarray(controller._bl_on, np.float64), controller._inv_bl], n_rows)
        self.dt = float(controller.dt)
        self.model = tuple(float(x) for x in controller.model._p)
        self.inv_tau_max = _table([1.0 / np.asarray(tau_max, np.float64)], n_rows)  # [1/(N m)]
        self._tables: dict[int, tuple] = {}  #: n -> the reaching law's exponents and arctan2 factors tiled to (n, 2)

    def _tiled(self, n: int) -> tuple:
        """The reaching law's exponent table (k, n, 2) and arctan2 factor (n, 2) (or None) for n rows, made
        once per n (read-only; work arrays are made per call, so one FusedStep serves threads alike)."""
        tables = self._tables.get(n)
        if tables is None:
            expo = np.ascontiguousarray(np.stack([np.broadcast_to(b, (n, 2)) for b in self._exponents]))
            inner = None if self._inner is None else np.ascontiguousarray(np.broadcast_to(self._inner, (n, 2)))
            if len(self._tables) >= 8:
                self._tables.clear()
            tables = self._tables[n] = (expo, inner)
        return tables

    def action(self, obs: np.ndarray, v_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(tau / tau_max (n, 2), v_hat after one period (n, 3, 2)) for float64 obs (n, OBS_DIM) and v_hat."""
        n = obs.shape[0]
        r_expo, r_inner = self._tiled(n)
        base, expo = np.empty((self.n_pow, n, 2)), np.empty((self.n_pow, n, 2))
        ang, idx, angles = np.empty(2 * n), np.empty(2 * n, np.int64), np.empty((3, n))  # angles: q1, q2, q1 + q2
        count = _surface_bases(obs, self.surface_code, self.SG, base, expo, ang, idx, angles)
        P = np.power(base, expo)  # |e|^(a1-1), |e|^(a2-1) or |e|^(a3-1)
        cos_in, sin_in = np.cos(ang[:count]), np.sin(ang[:count])
        cos3, sin2 = np.cos(angles), np.sin(angles[1])  # cos q1, cos q2, cos(q1 + q2); sin q2
        s, terms, abs_s = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
        _surface_rows(obs, self.surface_code, self.SG, P, cos_in, sin_in, idx, count, s, terms, abs_s)
        Pr = np.power(abs_s, r_expo)  # |s|^b1, |s|^b2, |s|^h3 (or |s|^f1)
        atan = np.arctan2(1.0, r_inner * Pr[-1]) if r_inner is not None else abs_s
        action, v_next = np.empty((n, 2)), np.empty((n, 3, 2))
        _torque_rows(obs, np.ascontiguousarray(v_hat, dtype=np.float64), s, terms, abs_s, Pr, atan, self.reach_code,
                     self.RG, self.use_sat, self.BL, self.AD, self.dt, self.model, cos3, sin2, self.inv_tau_max,
                     action, v_next)
        return action, v_next


def fused_step(controller, tau_max, n_rows: int | None = None) -> FusedStep | None:
    """The compiled step of ``controller`` (a :class:`~.controller.SlidingModeController`; ``n_rows``: its
    rows of per-row gains, None: one gain set), or None when its parts or its nominal model are not ones
    the kernels implement (then the numpy parts run)."""
    if type(controller.surface) not in _SURFACES or type(controller.reaching) not in _REACHING:
        return None
    if type(controller.nominal_arm) is not TwoLinkArm or not controller.model._fast:
        return None
    return FusedStep(controller, tau_max, n_rows or 1)
