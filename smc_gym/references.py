"""Desired joint trajectories q_d(t) with their exact derivatives dq_d(t), ddq_d(t).

Each reference has two evaluations of the same formulas: ``scalar(t)`` on Python floats for the
single env's hot loop, and ``batch(t)`` on a numpy array t of shape (N,) for the vector env. Each also
declares the bounds it guarantees for every t, ``limits`` (:class:`ReferenceLimits`: joint range,
peak |dq_d|, peak |ddq_d| per joint), which ``tests/test_references_disturbances.py`` checks on many
sampled parameter sets, together with dq_d and ddq_d against central differences.

==============  ====================================================================================
kind            q_d(t)
==============  ====================================================================================
sine            offset + amplitude sin(omega t + phase), per joint. The paper's q_d = [sin 3t, cos 3t]
                is amplitude [1, 1], omega [3, 3] rad/s, phase [0, pi/2].
point-to-point  minimum-jerk (quintic) move from ``start`` to ``goal`` [rad] in ``duration`` [s], then
                hold: q_d = start + (goal - start)(10 u^3 - 15 u^4 + 6 u^5), u = clip(t / duration, 0, 1).
multisine       band-limited random sum per joint j: offset_j + sum_k a_jk sin(2 pi f_jk t + phi_jk), k = 1
                .. ``components``; f_jk uniform in ``band`` [Hz], phi_jk uniform in [0, 2 pi), weights
                uniform in [0.1, 1] scaled to sum_k a_jk = |amplitude_j| (so |q_d - offset| <= |amplitude|),
                all drawn from ``seed``.
waypoints       ``waypoints`` random points w_0 .. w_{n-1}, uniform in offset +- amplitude per joint (from
                ``seed``); from w_0, each segment dwells ``dwell`` [s] at w_i, then moves to w_{i+1} in
                ``duration`` [s] by the quintic above; after w_{n-1}, hold.
chirp           offset + amplitude sin(phi(t)), a linear frequency sweep from band[0] to band[1] [Hz] over
                ``duration`` [s], then the final frequency: phi = phase + 2 pi (f0 t + k t^2 / 2) on
                [0, duration], k = (f1 - f0) / duration (phi is continuous with its rate; ddq_d jumps at
                t = duration by amplitude 2 pi k cos phi).
circle          end-effector circle x = c + radius (cos theta, sin theta), theta = (speed / radius) t (tool
                speed ``speed`` [m/s]) through the arm's inverse kinematics (below).
figure-eight    end-effector figure-eight (Gerono lemniscate) x = c + radius (sin theta, sin theta cos theta),
                theta = (speed / radius) t (tool speed radius |dtheta/dt| sqrt(cos^2 theta + cos^2 2 theta),
                ``speed`` at the crossing point over sqrt 2).
==============  ====================================================================================

Inverse kinematics of the two-link arm (q from the horizontal, links ``link_lengths`` l1, l2 [m], the
``heavy`` preset's 1 m and 0.8 m by default; smc_gym.dynamics.PRESETS):

    x = l1 cos q1 + l2 cos(q1 + q2),  y = l1 sin q1 + l2 sin(q1 + q2)
    q2 = elbow arccos((x^2 + y^2 - l1^2 - l2^2) / (2 l1 l2)),  q1 = atan2(y, x) - atan2(l2 sin q2, l1 + l2 cos q2)
    dq = J^-1 dx,  ddq = J^-1 (ddx - dJ dq),  det J = l1 l2 sin q2

``elbow`` +1 takes q2 > 0, -1 q2 < 0. The path must lie where |sin q2| >= SIN_Q2_MIN (away from the
stretched and the folded singularity) and its disc must not hold the base, so that atan2 is taken
relative to the centre's direction and q1 never wraps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .config_io import ConfigError, bounded, check_bounds

Pair = tuple[float, float]
SIN_Q2_MIN = 0.3  #: [-] the smallest |sin q2| an end-effector path may reach (about 17.5 deg from a singularity)
QUINTIC_PEAK_RATE = 15.0 / 8.0  #: [-] max ds/du of s(u) = 10u^3 - 15u^4 + 6u^5 (at u = 1/2)
QUINTIC_PEAK_ACCEL = 10.0 / math.sqrt(3.0)  #: [-] max |d^2s/du^2| (at u = 1/2 -+ sqrt(3)/6)
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class ReferenceConfig:
    """Which desired trajectory to track; fields not used by ``kind`` are ignored (module docstring)."""

    kind: str = "sine"
    amplitude: Pair = field(default=(1.0, 1.0), metadata=bounded(-100.0, 100.0, "rad"))  #: [rad] per joint
    omega: Pair = field(default=(3.0, 3.0), metadata=bounded(-1e3, 1e3, "rad/s"))  #: [rad/s] sine frequency
    phase: Pair = field(default=(0.0, math.pi / 2), metadata=bounded(-1e3, 1e3, "rad"))  #: [rad] sine, chirp
    offset: Pair = field(default=(0.0, 0.0), metadata=bounded(-100.0, 100.0, "rad"))  #: [rad] per joint
    start: Pair = field(default=(0.0, 0.0), metadata=bounded(-100.0, 100.0, "rad"))  #: [rad] point-to-point
    goal: Pair = field(default=(1.0, -0.5), metadata=bounded(-100.0, 100.0, "rad"))  #: [rad] point-to-point
    #: [s] point-to-point and waypoints: move time; chirp: sweep time
    duration: float = field(default=2.0, metadata=bounded(1e-3, 1e5, "s"))
    seed: int = field(default=0, metadata=bounded(0, 2**32 - 1, "-"))  #: multisine, waypoints: the draws
    components: int = field(default=5, metadata=bounded(1, 64, "-"))  #: multisine: sines per joint
    #: [Hz] multisine: frequency band [low, high]; chirp: [start, end] frequency
    band: Pair = field(default=(0.1, 1.0), metadata=bounded(0.0, 100.0, "Hz"))
    waypoints: int = field(default=5, metadata=bounded(2, 1000, "-"))  #: waypoints: number of points
    dwell: float = field(default=0.5, metadata=bounded(0.0, 1e5, "s"))  #: [s] waypoints: hold at each point
    center: Pair = field(default=(1.0, 0.3), metadata=bounded(-100.0, 100.0, "m"))  #: [m] path centre (x, y)
    radius: float = field(default=0.3, metadata=bounded(1e-3, 100.0, "m"))  #: [m] circle, figure-eight
    speed: float = field(default=0.5, metadata=bounded(1e-3, 100.0, "m/s"))  #: [m/s] path speed (module docstring)
    elbow: int = field(default=1, metadata=bounded(-1, 1, "-"))  #: +1: q2 > 0, -1: q2 < 0 (not 0)
    link_lengths: Pair = field(default=(1.0, 0.8), metadata=bounded(1e-3, 100.0, "m"))  #: [m] l1, l2 of the IK

    def __post_init__(self) -> None:
        if self.kind not in REFERENCE_KINDS:
            raise ConfigError(f"reference.kind={self.kind!r}: allowed: {', '.join(REFERENCE_KINDS)}")
        check_bounds(self, "reference")
        if self.kind in ("point-to-point", "waypoints", "chirp") and not self.duration > 0:
            raise ConfigError(f"reference.duration={self.duration}: must be > 0 s")
        if self.kind == "multisine" and not 0 < self.band[0] <= self.band[1]:
            raise ConfigError(f"reference.band={list(self.band)}: multisine needs 0 < low <= high [Hz]")
        if self.kind in ("circle", "figure-eight"):
            if self.elbow not in (-1, 1):
                raise ConfigError(f"reference.elbow={self.elbow}: allowed -1 (q2 < 0) or 1 (q2 > 0)")
            _check_workspace(self)


@dataclass(frozen=True)
class ReferenceLimits:
    """What a reference guarantees for every t: q_low <= q_d <= q_high [rad], |dq_d| <= dq_max [rad/s],
    |ddq_d| <= ddq_max [rad/s^2], element-wise per joint."""

    q_low: tuple[float, float]
    q_high: tuple[float, float]
    dq_max: tuple[float, float]
    ddq_max: tuple[float, float]


def _pair(v) -> tuple[float, float]:
    a, b = np.broadcast_to(np.asarray(v, np.float64), (2,)).tolist()
    return a, b


def _limits(q_low, q_high, dq_max, ddq_max) -> ReferenceLimits:
    return ReferenceLimits(_pair(q_low), _pair(q_high), _pair(dq_max), _pair(ddq_max))


class SineReference:
    """q_d = offset + A sin(omega t + phase) per joint (the paper's [sin 3t, cos 3t] by default)."""

    def __init__(self, cfg: ReferenceConfig):
        self.A = np.array(cfg.amplitude)
        self.w = np.array(cfg.omega)
        self.ph = np.array(cfg.phase)
        self.off = np.array(cfg.offset)
        self._s = (*cfg.amplitude, *cfg.omega, *cfg.phase, *cfg.offset)
        A = np.abs(self.A)
        self.limits = _limits(self.off - A, self.off + A, A * np.abs(self.w), A * self.w * self.w)

    def scalar(self, t: float):
        """(qd1, qd2, dqd1, dqd2, ddqd1, ddqd2) at time t [s], as floats."""
        A1, A2, w1, w2, p1, p2, o1, o2 = self._s
        x1 = w1 * t + p1
        x2 = w2 * t + p2
        s1, c1, s2, c2 = math.sin(x1), math.cos(x1), math.sin(x2), math.cos(x2)
        return (o1 + A1 * s1, o2 + A2 * s2, A1 * w1 * c1, A2 * w2 * c2,
                -A1 * w1 * w1 * s1, -A2 * w2 * w2 * s2)

    def batch(self, t: np.ndarray):
        """(q_d, dq_d, ddq_d), each (N, 2), at times t of shape (N,)."""
        x = self.w * np.asarray(t, np.float64)[:, None] + self.ph
        s, c = np.sin(x), np.cos(x)
        return self.off + self.A * s, self.A * self.w * c, -self.A * self.w * self.w * s


class PointToPointReference:
    """Minimum-jerk move from ``start`` to ``goal`` in ``duration`` seconds, then hold."""

    def __init__(self, cfg: ReferenceConfig):
        self.q_start = np.array(cfg.start)
        self.delta = np.array(cfg.goal) - self.q_start
        self.T = cfg.duration
        self._s = (*self.q_start.tolist(), *self.delta.tolist())
        d = np.abs(self.delta)
        self.limits = _limits(np.minimum(cfg.start, cfg.goal), np.maximum(cfg.start, cfg.goal),
                              d * QUINTIC_PEAK_RATE / self.T, d * QUINTIC_PEAK_ACCEL / self.T**2)

    def _profile(self, u):
        """Quintic s(u) = 10u^3 - 15u^4 + 6u^5 and its time derivatives (floats or arrays)."""
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        ds = 30.0 * u * u * (1.0 - u) * (1.0 - u)
        dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
        return s, ds / self.T, dds / (self.T * self.T)

    def scalar(self, t: float):
        u = min(max(t / self.T, 0.0), 1.0)
        s, ds, dds = self._profile(u)
        a1, a2, d1, d2 = self._s
        return a1 + d1 * s, a2 + d2 * s, d1 * ds, d2 * ds, d1 * dds, d2 * dds

    def batch(self, t: np.ndarray):
        u = np.clip(np.asarray(t, np.float64) / self.T, 0.0, 1.0)[:, None]
        s, ds, dds = self._profile(u)
        return self.q_start + self.delta * s, self.delta * ds, self.delta * dds


class _Columns:
    """A reference with ``_eval(t)``: t of shape (N,) -> (q_d, dq_d, ddq_d), each (N, 2); ``scalar`` is
    each family's float version of the same formulas (the single env's hot loop)."""

    def _eval(self, t: np.ndarray):  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def batch(self, t: np.ndarray):
        return self._eval(np.asarray(t, np.float64))


class MultisineReference(_Columns):
    """Band-limited random multisine per joint (module docstring), drawn from ``cfg.seed``."""

    def __init__(self, cfg: ReferenceConfig):
        rng = np.random.default_rng(cfg.seed)
        k = cfg.components
        lo, hi = cfg.band
        self.f = lo + (hi - lo) * rng.random((k, 2))  #: [Hz] (K, 2)
        self.phi = TWO_PI * rng.random((k, 2))  #: [rad]
        weights = 0.1 + 0.9 * rng.random((k, 2))
        self.a = weights / weights.sum(axis=0) * np.abs(cfg.amplitude)  #: [rad] sum over k = |amplitude|
        self.w = TWO_PI * self.f  #: [rad/s]
        self.off = np.array(cfg.offset)
        amp = np.abs(cfg.amplitude)
        self.limits = _limits(self.off - amp, self.off + amp, (self.a * self.w).sum(axis=0),
                              (self.a * self.w * self.w).sum(axis=0))
        self._s = tuple((float(self.off[j]), tuple(zip(self.a[:, j].tolist(), self.w[:, j].tolist(),
                                                       self.phi[:, j].tolist(), strict=True))) for j in (0, 1))

    def scalar(self, t: float):
        out = []
        for off, comps in self._s:
            q, dq, ddq = off, 0.0, 0.0
            for a, w, ph in comps:
                x = w * t + ph
                s, c = math.sin(x), math.cos(x)
                q += a * s
                dq += a * w * c
                ddq -= a * w * w * s
            out.append((q, dq, ddq))
        (q1, dq1, ddq1), (q2, dq2, ddq2) = out
        return q1, q2, dq1, dq2, ddq1, ddq2

    def _eval(self, t):
        x = self.w * t[:, None, None] + self.phi  # (N, K, 2)
        s, c = np.sin(x), np.cos(x)
        return (self.off + (self.a * s).sum(axis=1), (self.a * self.w * c).sum(axis=1),
                -(self.a * self.w * self.w * s).sum(axis=1))


class WaypointsReference(_Columns):
    """Minimum-jerk moves through random waypoints with dwells (module docstring), from ``cfg.seed``."""

    def __init__(self, cfg: ReferenceConfig):
        rng = np.random.default_rng(cfg.seed)
        off, amp = np.array(cfg.offset), np.abs(cfg.amplitude)
        self.points = off + amp * (2.0 * rng.random((cfg.waypoints, 2)) - 1.0)  #: [rad] (n, 2)
        self.delta = np.diff(self.points, axis=0)
        self.T, self.dwell = float(cfg.duration), float(cfg.dwell)
        self.period = self.dwell + self.T  #: [s] one dwell and one move
        d = np.abs(self.delta).max(axis=0)
        self.limits = _limits(self.points.min(axis=0), self.points.max(axis=0),
                              d * QUINTIC_PEAK_RATE / self.T, d * QUINTIC_PEAK_ACCEL / self.T**2)
        self._pts, self._dl = self.points.tolist(), self.delta.tolist()

    def scalar(self, t: float):
        i = min(max(math.floor(t / self.period), 0), len(self._dl) - 1)
        u = min(max((t - i * self.period - self.dwell) / self.T, 0.0), 1.0)
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / self.T
        dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (self.T * self.T)
        (p1, p2), (d1, d2) = self._pts[i], self._dl[i]
        return p1 + d1 * s, p2 + d2 * s, d1 * ds, d2 * ds, d1 * dds, d2 * dds

    def _eval(self, t):
        i = np.clip(np.floor(t / self.period), 0, len(self.delta) - 1).astype(np.int64)
        u = np.clip((t - i * self.period - self.dwell) / self.T, 0.0, 1.0)[:, None]
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / self.T
        dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (self.T * self.T)
        d = self.delta[i]
        return self.points[i] + d * s, d * ds, d * dds


class ChirpReference(_Columns):
    """Linear frequency sweep band[0] -> band[1] [Hz] over ``duration``, then the final frequency."""

    def __init__(self, cfg: ReferenceConfig):
        self.A, self.off, self.ph = np.array(cfg.amplitude), np.array(cfg.offset), np.array(cfg.phase)
        self.f0, self.f1 = float(cfg.band[0]), float(cfg.band[1])
        self.T = float(cfg.duration)
        self.k = (self.f1 - self.f0) / self.T  #: [Hz/s] sweep rate
        A, fmax = np.abs(self.A), max(abs(self.f0), abs(self.f1))
        self.limits = _limits(self.off - A, self.off + A, A * TWO_PI * fmax,
                              A * ((TWO_PI * fmax) ** 2 + TWO_PI * abs(self.k)))
        self._s = tuple(float(v) for v in (*cfg.amplitude, *cfg.offset, *cfg.phase))

    def scalar(self, t: float):
        tc = min(max(t, 0.0), self.T)
        cycles = self.f0 * tc + 0.5 * self.k * tc * tc + (self.f1 if t > self.T else self.f0) * (t - tc)
        rate = TWO_PI * (self.f0 + self.k * tc)
        accel = TWO_PI * self.k if 0.0 < t < self.T else 0.0
        A1, A2, o1, o2, p1, p2 = self._s
        x1, x2 = p1 + TWO_PI * cycles, p2 + TWO_PI * cycles
        s1, c1, s2, c2 = math.sin(x1), math.cos(x1), math.sin(x2), math.cos(x2)
        return (o1 + A1 * s1, o2 + A2 * s2, A1 * c1 * rate, A2 * c2 * rate,
                A1 * (c1 * accel - s1 * rate * rate), A2 * (c2 * accel - s2 * rate * rate))

    def _eval(self, t):
        tc = np.clip(t, 0.0, self.T)
        # phase: the sweep up to tc, then the final frequency for the time beyond (t < 0: the start frequency)
        cycles = self.f0 * tc + 0.5 * self.k * tc * tc + np.where(t > self.T, self.f1, self.f0) * (t - tc)
        x = self.ph + TWO_PI * cycles[:, None]
        rate = TWO_PI * (self.f0 + self.k * tc)[:, None]  # dphi/dt [rad/s]
        accel = np.where((t > 0.0) & (t < self.T), TWO_PI * self.k, 0.0)[:, None]  # d^2phi/dt^2
        s, c = np.sin(x), np.cos(x)
        return self.off + self.A * s, self.A * c * rate, self.A * (c * accel - s * rate * rate)


def _radii(cfg: ReferenceConfig) -> tuple[float, float]:
    """(nearest, farthest) distance of the path from the base [m] (both paths lie in their disc)."""
    d = math.hypot(*cfg.center)
    return d - cfg.radius, d + cfg.radius


def _cos_q2(rho, l1: float, l2: float):
    """cos q2 of a tool point at distance rho from the base."""
    return (rho * rho - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)


def _check_workspace(cfg: ReferenceConfig) -> None:
    """ConfigError unless the path's disc stays where |sin q2| >= SIN_Q2_MIN (which keeps the base outside)."""
    l1, l2 = cfg.link_lengths
    c_max = math.sqrt(1.0 - SIN_Q2_MIN**2)
    near, far = _radii(cfg)
    lo = math.sqrt(l1 * l1 + l2 * l2 - 2.0 * l1 * l2 * c_max)
    hi = math.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * c_max)
    if not lo <= near <= far <= hi:
        raise ConfigError(f"reference {cfg.kind}: center={list(cfg.center)}, radius={cfg.radius}: the path spans "
                          f"[{near:.4g}, {far:.4g}] m from the base; allowed within [{lo:.4g}, {hi:.4g}] m for "
                          f"link_lengths={list(cfg.link_lengths)} (|sin q2| >= {SIN_Q2_MIN})")


class _PathReference(_Columns):
    """An end-effector path x(theta), theta = (speed / radius) t, through the inverse kinematics."""

    def __init__(self, cfg: ReferenceConfig):
        self.l1, self.l2 = float(cfg.link_lengths[0]), float(cfg.link_lengths[1])
        self.c = np.array(cfg.center)
        self._c = (float(cfg.center[0]), float(cfg.center[1]))
        self.r = float(cfg.radius)
        self.rate = float(cfg.speed) / self.r  #: [rad/s] dtheta/dt
        self.elbow = float(cfg.elbow)
        self.phi_c = math.atan2(cfg.center[1], cfg.center[0])  #: [rad] direction of the centre
        self.limits = self._bounds(cfg)

    def _path(self, theta):  # pragma: no cover - every subclass defines it
        """(x, dx/dt, d^2x/dt^2), each (N, 2) [m, m/s, m/s^2]."""
        raise NotImplementedError

    def _peaks(self) -> tuple[float, float]:  # pragma: no cover - every subclass defines it
        """(max |dx/dt| [m/s], max |d^2x/dt^2| [m/s^2]) over the path."""
        raise NotImplementedError

    def _path_scalar(self, theta: float):  # pragma: no cover - every subclass defines it
        """(x, y, dx, dy, ddx, ddy) at one theta, floats [m, m/s, m/s^2]."""
        raise NotImplementedError

    def scalar(self, t: float):
        """The IK of :meth:`_eval` on floats."""
        px, py, vx, vy, ax, ay = self._path_scalar(self.rate * t)
        l1, l2 = self.l1, self.l2
        cos2 = min(max(_cos_q2(math.hypot(px, py), l1, l2), -1.0), 1.0)
        q2 = self.elbow * math.acos(cos2)
        cp, sp = math.cos(self.phi_c), math.sin(self.phi_c)
        s2 = math.sin(q2)
        q1 = self.phi_c + math.atan2(cp * py - sp * px, cp * px + sp * py) - math.atan2(l2 * s2, l1 + l2 * cos2)
        q12 = q1 + q2
        s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q12), math.cos(q12)
        det = l1 * l2 * s2
        j11, j12, j21, j22 = -l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12
        dq1 = (j22 * vx - j12 * vy) / det
        dq2 = (-j21 * vx + j11 * vy) / det
        w1, w12 = dq1, dq1 + dq2
        bx = -l1 * c1 * w1 * w1 - l2 * c12 * w12 * w12
        by = -l1 * s1 * w1 * w1 - l2 * s12 * w12 * w12
        ax, ay = ax - bx, ay - by
        return q1, q2, dq1, dq2, (j22 * ax - j12 * ay) / det, (-j21 * ax + j11 * ay) / det

    def _eval(self, t):
        x, dx, ddx = self._path(self.rate * t)
        l1, l2 = self.l1, self.l2
        px, py = x[:, 0], x[:, 1]
        cos2 = np.clip(_cos_q2(np.hypot(px, py), l1, l2), -1.0, 1.0)
        q2 = self.elbow * np.arccos(cos2)
        # angle of the tool point relative to the centre's direction: within (-pi/2, pi/2), no wrap
        cp, sp = math.cos(self.phi_c), math.sin(self.phi_c)
        rel = np.arctan2(cp * py - sp * px, cp * px + sp * py)
        s2 = np.sin(q2)
        q1 = self.phi_c + rel - np.arctan2(l2 * s2, l1 + l2 * cos2)
        q12 = q1 + q2
        s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
        det = l1 * l2 * s2
        # J = [[-l1 s1 - l2 s12, -l2 s12], [l1 c1 + l2 c12, l2 c12]]; J^-1 = adj(J) / det
        j11, j12, j21, j22 = -l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12
        dq1 = (j22 * dx[:, 0] - j12 * dx[:, 1]) / det
        dq2 = (-j21 * dx[:, 0] + j11 * dx[:, 1]) / det
        w1, w12 = dq1, dq1 + dq2
        # dJ dq: the tool's acceleration at zero joint acceleration (centripetal terms)
        bx = -l1 * c1 * w1 * w1 - l2 * c12 * w12 * w12
        by = -l1 * s1 * w1 * w1 - l2 * s12 * w12 * w12
        ax, ay = ddx[:, 0] - bx, ddx[:, 1] - by
        ddq1 = (j22 * ax - j12 * ay) / det
        ddq2 = (-j21 * ax + j11 * ay) / det
        return (np.stack((q1, q2), axis=1), np.stack((dq1, dq2), axis=1), np.stack((ddq1, ddq2), axis=1))

    def _bounds(self, cfg: ReferenceConfig) -> ReferenceLimits:
        """Joint range from the path's disc, rates from |J^-1| <= ||J||_F / |det J|, exactly bounded."""
        l1, l2 = self.l1, self.l2
        near, far = _radii(cfg)
        q2a, q2b = math.acos(_cos_q2(far, l1, l2)), math.acos(_cos_q2(near, l1, l2))  # 0 < q2a <= q2b < pi
        cands = [q2a, q2b]
        if l2 <= l1 and q2a < math.acos(-l2 / l1) < q2b:  # beta's extremum (l2 + l1 cos q2 = 0)
            cands.append(math.acos(-l2 / l1))
        betas = [math.atan2(l2 * math.sin(q), l1 + l2 * math.cos(q)) for q in cands]
        half = math.asin(min(1.0, cfg.radius / math.hypot(*cfg.center)))  # the disc seen from the base
        if self.elbow > 0:
            q_low = (self.phi_c - half - max(betas), q2a)
            q_high = (self.phi_c + half - min(betas), q2b)
        else:
            q_low = (self.phi_c - half + min(betas), -q2b)
            q_high = (self.phi_c + half + max(betas), -q2a)
        sin_min = min(math.sin(q2a), math.sin(q2b))
        inv_j = math.sqrt(l1 * l1 + 2.0 * l2 * l2 + 2.0 * l1 * l2) / (l1 * l2 * sin_min)  # >= ||J^-1||_2
        v, a = self._peaks()
        dq = inv_j * v  # >= ||dq||_2 >= |dq_i|
        # ||dJ dq|| <= l1 dq1^2 + l2 (dq1 + dq2)^2 <= (l1 + 2 l2) ||dq||^2
        ddq = inv_j * (a + (l1 + 2.0 * l2) * dq * dq)
        return _limits(q_low, q_high, dq, ddq)


class CircleReference(_PathReference):
    """Tool on a circle of ``radius`` about ``center`` at constant tool speed ``speed``."""

    def _path(self, theta):
        w, r = self.rate, self.r
        c, s = np.cos(theta), np.sin(theta)
        x = np.stack((self.c[0] + r * c, self.c[1] + r * s), axis=1)
        dx = np.stack((-r * w * s, r * w * c), axis=1)
        ddx = np.stack((-r * w * w * c, -r * w * w * s), axis=1)
        return x, dx, ddx

    def _path_scalar(self, theta):
        w, r, (cx, cy) = self.rate, self.r, self._c
        c, s = math.cos(theta), math.sin(theta)
        return cx + r * c, cy + r * s, -r * w * s, r * w * c, -r * w * w * c, -r * w * w * s

    def _peaks(self):
        return self.r * self.rate, self.r * self.rate**2


class FigureEightReference(_PathReference):
    """Tool on the figure-eight x = c + radius (sin theta, sin theta cos theta) (a Gerono lemniscate)."""

    def _path(self, theta):
        w, r = self.rate, self.r
        s, c, s2, c2 = np.sin(theta), np.cos(theta), np.sin(2.0 * theta), np.cos(2.0 * theta)
        x = np.stack((self.c[0] + r * s, self.c[1] + 0.5 * r * s2), axis=1)
        dx = np.stack((r * w * c, r * w * c2), axis=1)
        ddx = np.stack((-r * w * w * s, -2.0 * r * w * w * s2), axis=1)
        return x, dx, ddx

    def _path_scalar(self, theta):
        w, r, (cx, cy) = self.rate, self.r, self._c
        s, c, s2, c2 = math.sin(theta), math.cos(theta), math.sin(2.0 * theta), math.cos(2.0 * theta)
        return cx + r * s, cy + 0.5 * r * s2, r * w * c, r * w * c2, -r * w * w * s, -2.0 * r * w * w * s2

    def _peaks(self):
        # |dx| = r w sqrt(cos^2 + cos^2 2theta) <= r w sqrt 2; |ddx| = r w^2 sqrt(sin^2 + 4 sin^2 2theta) <= r w^2 sqrt 5
        return self.r * self.rate * math.sqrt(2.0), self.r * self.rate**2 * math.sqrt(5.0)


#: The reference kinds: ``kind`` -> class (the one registry; a new kind is a class and an entry here).
REFERENCES: dict[str, type] = {"sine": SineReference, "point-to-point": PointToPointReference,
                               "multisine": MultisineReference, "waypoints": WaypointsReference,
                               "chirp": ChirpReference, "circle": CircleReference,
                               "figure-eight": FigureEightReference}
REFERENCE_KINDS = tuple(REFERENCES)


def reference_columns(ref, t):
    """(qd1, qd2, dqd1, dqd2, ddqd1, ddqd2): floats for one shared time t, else (N,) columns."""
    if isinstance(t, float):
        return ref.scalar(t)
    qd, dqd, ddqd = ref.batch(t)
    return qd[:, 0], qd[:, 1], dqd[:, 0], dqd[:, 1], ddqd[:, 0], ddqd[:, 1]


def make_reference(cfg: ReferenceConfig):
    """The reference object for ``cfg.kind``."""
    return REFERENCES[cfg.kind](cfg)
