"""External disturbance torques tau_d(t) and measurement noise, looked up by name.

A disturbance is evaluated at the integrator's stage times (t, t + dt/2, t + dt for RK4). Each model
has ``scalar(t) -> (d1, d2)`` on floats (single env) and ``batch(t) -> (N, 2)`` (vector env), and
``sample(rng)`` draws its per-episode parameters at reset (only ``random`` has any).

======  ==============================================================================================
kind    tau_d(t) [N m]
======  ==============================================================================================
none    0
paper   bias + amplitude sin(2 pi frequency t) per joint; the paper's [1 + 2 sin(2 pi t)] on both
        joints is bias [1, 1], amplitude [2, 2], frequency [1, 1] Hz (the defaults)
step    magnitude while t_on <= t < t_off; t_off = null is a step, a number a rectangular pulse
random  sum of ``n_components`` sines per joint; amplitudes uniform in [0, amplitude], frequencies
        uniform in [0, max_frequency] Hz, phases uniform in [0, 2 pi), drawn at every reset from the
        env's seeded generator
======  ==============================================================================================

Measurement noise (case 2) is zero-mean Gaussian on the q and dq the observation reports. It is drawn
from the env's generator in blocks of :data:`NOISE_BLOCK` steps, so the single env and every row of
the vector env draw the same numbers for the same seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .config_io import ConfigError, bounded, check_bounds

NOISE_BLOCK = 1000  #: steps of noise drawn at once, shape (NOISE_BLOCK, 4): q1, q2, dq1, dq2

Pair = tuple[float, float]
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class DisturbanceConfig:
    """Which tau_d(t) acts on the joints; fields not used by ``kind`` are ignored (their ranges still hold)."""

    kind: str = "paper"
    bias: Pair = field(default=(1.0, 1.0), metadata=bounded(-1e6, 1e6, "N m"))  #: paper: constant part
    #: paper / random: sine amplitude (random: its upper bound, >= 0)
    amplitude: Pair = field(default=(2.0, 2.0), metadata=bounded(-1e6, 1e6, "N m"))
    frequency: Pair = field(default=(1.0, 1.0), metadata=bounded(0.0, 1e3, "Hz"))  #: paper: sine frequency
    magnitude: Pair = field(default=(5.0, 5.0), metadata=bounded(-1e6, 1e6, "N m"))  #: step: level while on
    t_on: float = field(default=1.0, metadata=bounded(0.0, 1e5, "s"))  #: step: switch-on time
    #: step: switch-off time (None: never), > t_on
    t_off: float | None = field(default=None, metadata=bounded(0.0, 1e5, "s"))
    n_components: int = field(default=3, metadata=bounded(1, 64, "sines"))  #: random: sines per joint
    #: random: upper bound of the frequencies
    max_frequency: float = field(default=2.0, metadata=bounded(0.0, 1e3, "Hz", lo_open=True))

    def __post_init__(self) -> None:
        if self.kind not in DISTURBANCE_KINDS:
            raise ConfigError(f"disturbance.kind={self.kind!r}: allowed: {', '.join(DISTURBANCE_KINDS)}")
        check_bounds(self, "disturbance")
        if self.kind == "step" and self.t_off is not None and not self.t_off > self.t_on:
            raise ConfigError(f"disturbance.t_off={self.t_off}: must be > t_on={self.t_on}")
        if self.kind == "random" and min(self.amplitude) < 0:
            raise ConfigError(f"disturbance.amplitude={list(self.amplitude)}: must be >= 0 N m for kind random")


@dataclass(frozen=True)
class NoiseConfig:
    """Gaussian measurement noise on the observed q and dq (sigma 0: off)."""

    sigma_q: Pair = field(default=(0.0, 0.0), metadata=bounded(0.0, 10.0, "rad"))  #: standard deviation on q1, q2
    sigma_dq: Pair = field(default=(0.0, 0.0), metadata=bounded(0.0, 1e3, "rad/s"))  #: standard deviation on dq1, dq2

    def __post_init__(self) -> None:
        check_bounds(self, "noise")

    @property
    def enabled(self) -> bool:
        return max(self.sigma_q + self.sigma_dq) > 0

    def scale(self) -> np.ndarray:
        return np.array(self.sigma_q + self.sigma_dq)


class NoDisturbance:
    n_params = 0

    def __init__(self, cfg: DisturbanceConfig):
        self.cfg = cfg

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """Per-episode parameters, shape (n_params,)."""
        return np.zeros(self.n_params)

    def set_params(self, params: np.ndarray) -> None:
        """Parameters of the episode(s): shape (n_params,) for scalar(), (N, n_params) for batch()."""
        self.params = params

    def scalar(self, t: float):
        return 0.0, 0.0

    def batch(self, t: np.ndarray) -> np.ndarray:
        return np.zeros((np.shape(t)[0], 2))

    def columns(self, t):
        """(d1, d2) for the vector env: floats when t is one time shared by all rows (and the
        model has no per-row parameters), else columns of shape (N,)."""
        if self.n_params == 0 and isinstance(t, float):
            return self.scalar(t)
        d = self.batch(np.broadcast_to(t, (self.params.shape[0],)) if isinstance(t, float) else t)
        return d[:, 0], d[:, 1]


class PaperDisturbance(NoDisturbance):
    """tau_d = bias + amplitude sin(2 pi f t); paper: [1 + 2 sin(2 pi t), 1 + 2 sin(2 pi t)]."""

    def __init__(self, cfg: DisturbanceConfig):
        super().__init__(cfg)
        self.b = np.array(cfg.bias)
        self.A = np.array(cfg.amplitude)
        self.w = TWO_PI * np.array(cfg.frequency)
        self._s = (*cfg.bias, *cfg.amplitude, *(TWO_PI * f for f in cfg.frequency))

    def scalar(self, t: float):
        b1, b2, A1, A2, w1, w2 = self._s
        return b1 + A1 * math.sin(w1 * t), b2 + A2 * math.sin(w2 * t)

    def batch(self, t: np.ndarray) -> np.ndarray:
        return self.b + self.A * np.sin(self.w * np.asarray(t)[:, None])


class StepDisturbance(NoDisturbance):
    """tau_d = magnitude on [t_on, t_off), else 0."""

    def __init__(self, cfg: DisturbanceConfig):
        super().__init__(cfg)
        self.mag = np.array(cfg.magnitude)
        self.t_off = math.inf if cfg.t_off is None else cfg.t_off

    def scalar(self, t: float):
        if self.cfg.t_on <= t < self.t_off:
            return self.cfg.magnitude
        return 0.0, 0.0

    def batch(self, t: np.ndarray) -> np.ndarray:
        on = (self.cfg.t_on <= t) & (t < self.t_off)
        return on[:, None] * self.mag


class RandomDisturbance(NoDisturbance):
    """Sum of K random sines per joint; params = (amplitude, omega, phase) x (K, 2), redrawn at reset."""

    def __init__(self, cfg: DisturbanceConfig):
        super().__init__(cfg)
        self.K = cfg.n_components
        self.n_params = 3 * self.K * 2

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        u = rng.random((3, self.K, 2))
        amp = u[0] * np.array(self.cfg.amplitude)
        omega = u[1] * (TWO_PI * self.cfg.max_frequency)
        phase = u[2] * TWO_PI
        return np.stack([amp, omega, phase]).ravel()

    def set_params(self, params: np.ndarray) -> None:
        self.params = params
        self._p = params.reshape((*params.shape[:-1], 3, self.K, 2))

    def scalar(self, t: float):
        amp, omega, phase = self._p
        d = (amp * np.sin(omega * t + phase)).sum(axis=0)
        return float(d[0]), float(d[1])

    def batch(self, t: np.ndarray) -> np.ndarray:
        p = self._p  # (N, 3, K, 2)
        return (p[:, 0] * np.sin(p[:, 1] * np.asarray(t)[:, None, None] + p[:, 2])).sum(axis=1)


#: The disturbance kinds: ``kind`` -> model class (the one registry; a new kind is a class and an entry here).
DISTURBANCES: dict[str, type[NoDisturbance]] = {
    "none": NoDisturbance,
    "paper": PaperDisturbance,
    "step": StepDisturbance,
    "random": RandomDisturbance,
}
DISTURBANCE_KINDS = tuple(DISTURBANCES)


def make_disturbance(cfg: DisturbanceConfig) -> NoDisturbance:
    """The disturbance model for ``cfg.kind``."""
    return DISTURBANCES[cfg.kind](cfg)
