"""The Table 1 search's grid and its runs: :class:`Grid` (what the paper leaves open), one vector-env batch
per arm setting through :func:`smc_gym.closed_loop.closed_loop`, every (horizon, window) reduced on its own.
The CLI is :mod:`smc_gym.paper.fit` (its docstring: the grid's axes and how it runs).
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..config_io import ConfigError
from .fit_score import CONTROLLERS

BASE_SCENARIO = "case2"
WINDOWS = ("whole", "second-half")
RATES = ("rest", "matched")
REFERENCE_SCENARIO = "table1-radians"


@dataclass(frozen=True)
class Grid:
    """What the paper leaves open, as axes of a product grid (see :mod:`smc_gym.paper.fit`)."""

    arms: tuple[str, ...] = ("heavy", "light", "unit")  #: arm presets (smc_gym.dynamics.PRESETS)
    mass_scales: tuple[float, ...] = (0.5, 1.0, 2.0)  #: [-] factor on all of p1..p5
    e0_1: tuple[float, ...] = (-1.5, -0.5, -0.05, 0.05, 0.5, 1.5)  #: [rad] joint-1 initial error
    e0_2: tuple[float, ...] = (-1.5, -0.5, -0.05, 0.05, 0.5, 1.5)  #: [rad] joint-2 initial error
    rates: tuple[str, ...] = RATES  #: ``rest`` dq0 = 0, ``matched`` dq0 = dq_d(0)
    noise: tuple[tuple[float, float], ...] = ((0.0, 0.0), (1e-3, 1e-2), (1e-2, 1e-1))  #: [rad], [rad/s]
    seeds: int = 2  #: noise seeds 0..seeds-1 of each noisy setting (a noise-free one is run once)
    horizons: tuple[float, ...] = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0)  #: [s]
    windows: tuple[str, ...] = WINDOWS

    def __post_init__(self) -> None:
        from ..dynamics import PRESETS

        checks = [
            ("arms", all(a in PRESETS for a in self.arms), f"presets: {', '.join(PRESETS)}"),
            ("mass_scales", all(0 < s < math.inf for s in self.mass_scales), "finite and > 0"),
            ("e0_1", all(math.isfinite(v) for v in self.e0_1), "finite [rad]"),
            ("e0_2", all(math.isfinite(v) for v in self.e0_2), "finite [rad]"),
            ("rates", all(r in RATES for r in self.rates), f"{', '.join(RATES)}"),
            ("noise", all(len(n) == 2 and min(n) >= 0 for n in self.noise), "(sigma_q, sigma_dq) pairs >= 0"),
            ("seeds", 1 <= self.seeds <= 100, "1..100"),
            ("horizons", all(0.01 <= h <= 100 for h in self.horizons), "0.01..100 s"),
            ("windows", all(w in WINDOWS for w in self.windows), f"{', '.join(WINDOWS)}"),
        ]
        for name, ok, allowed in checks:
            if not ok or (name != "seeds" and not getattr(self, name)):
                raise ConfigError(f"grid.{name}={getattr(self, name)!r}: allowed: non-empty, {allowed}")

    @property
    def arm_settings(self) -> list[tuple[str, float]]:
        """(preset, mass scale) of each batch."""
        return list(itertools.product(self.arms, self.mass_scales))

    @property
    def n_settings(self) -> int:
        return (len(self.arm_settings) * len(self.e0_1) * len(self.e0_2) * len(self.rates) * len(self.noise)
                * len(self.horizons) * len(self.windows))

    def describe(self) -> list[str]:
        """One Markdown bullet per axis."""
        return [f"- {f.name}: {getattr(self, f.name)}" for f in fields(self)]


DEFAULT_GRID = Grid()
#: a small grid for the tests: the unit arm, two joint-1 errors, case-2 noise, one seed, 2 and 4 s
QUICK_GRID = Grid(arms=("unit",), mass_scales=(1.0,), e0_1=(0.5, 1.5), e0_2=(-1.5,), rates=("rest",),
                  noise=((1e-3, 1e-2),), seeds=1, horizons=(2.0, 4.0), windows=WINDOWS)


def _windows(grid: Grid, dt: float) -> list[tuple[float, str, int, int]]:
    """(horizon [s], window, first sample count, last sample count) of every window: the metrics over
    samples start <= k < end."""
    out = []
    for h in grid.horizons:
        t = max(1, round(h / dt))
        for w in grid.windows:
            out.append((h, w, 0 if w == "whole" else t // 2, t))
    return out


# --- the closed loop --------------------------------------------------------------------------------
class _Blocks:
    """The four controllers as one batched policy: controller c predicts on rows c R ... (c + 1) R - 1."""

    def __init__(self, policies: Sequence, rows: int):
        self.policies, self.R = list(policies), int(rows)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        states = [None] * len(self.policies) if state is None else state
        actions, out = [], []
        for c, (policy, st) in enumerate(zip(self.policies, states, strict=True)):
            b = slice(c * self.R, (c + 1) * self.R)
            a, st = policy.predict(observation[b], st, episode_start=None if episode_start is None else episode_start[b],
                                   deterministic=True)
            actions.append(a)
            out.append(st)
        return np.concatenate(actions), out


def _run(scenario, q0: np.ndarray, dq0: np.ndarray, seeds: np.ndarray, noise_scale: np.ndarray | None,
         windows: Sequence[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Run the four controllers on R rows (initial states ``q0``, ``dq0`` (R, 2), noise ``seeds`` (R,),
    per-row noise scales (R,) on the scenario's sigmas, the env's ``noise_scale`` reset option, or None)
    to the last window's end as one batch of 4 R rows (:func:`smc_gym.closed_loop.closed_loop`).

    Returns the metrics of each window [a, b) of steps, (len(windows), 4, 2, R, 2) [window, controller,
    RMSE/AAE (deg, Eq. 58-59), row, joint]; and the step count at which each row ended early, (4, R) (a value
    above the last window's end if it never did; 0 for a start the env refuses).
    """
    from ..closed_loop import closed_loop
    from ..envs import make_env
    from ..policies import make_policy

    R, C = len(seeds), len(CONTROLLERS)
    T = max(b for _, b in windows)
    sc = scenario.with_overrides(horizon=T * scenario.dt)  # max_steps = round(horizon / dt) = T
    venv = make_env(sc, C * R)
    try:
        policy = _Blocks([make_policy(c, venv) for c in CONTROLLERS], R)
        # a start beyond the joint speed limit is refused by the env: such a row fails at step 0 (it runs
        # from rest so that the batch can go on, and is never counted)
        can_start = np.tile(np.all(np.abs(dq0) < sc.max_joint_speed, axis=1), C)
        options = {"q0": np.tile(q0, (C, 1)), "dq0": np.where(can_start[:, None], np.tile(dq0, (C, 1)), 0.0)}
        if noise_scale is not None:
            options["noise_scale"] = np.tile(np.asarray(noise_scale, dtype=np.float64), C)
        res = closed_loop(venv, policy, seeds=np.tile(seeds, C), options=options, steps=T, windows=windows)
    finally:
        venv.close()
    ended_at = np.where(res.terminated, res.n_steps, T + 1)
    ended_at = np.where(can_start, ended_at, 0)
    m = np.stack([np.stack([w["rmse_deg"], w["aae_deg"]]) for w in res.windows])  # (W, 2, C R, 2)
    return m.reshape(len(windows), 2, C, R, 2).transpose(0, 2, 1, 3, 4), ended_at.reshape(C, R)


def closed_loop(scenario: Any = REFERENCE_SCENARIO, seeds: Sequence[int] = (0,)) -> np.ndarray:
    """Table 1 measured on a scenario (name, path or Scenario) with its own q0, dq0, noise and horizon,
    every sample of the episode: RMSE, AAE [deg] per seed, shape (len(seeds), 4, 2, 2)
    [seed, controller, metric, joint]; nan for a seed on which a controller's episode ended early."""
    from ..scenarios import load_scenario

    sc = load_scenario(scenario)
    seeds = np.asarray(seeds, dtype=np.int64)
    R = len(seeds)
    m, ended = _run(sc, np.tile(sc.q0, (R, 1)), np.tile(sc.dq0, (R, 1)), seeds, None, [(0, sc.max_steps)])
    m = m[0]  # (4, 2, R, 2)
    m[:, :, ended.min(axis=0) <= sc.max_steps] = np.nan
    return m.transpose(2, 0, 1, 3)


def _noise_scale(sigma: tuple[float, float], base_sigma: np.ndarray) -> float:
    """The factor v on the base scenario's sigmas that gives (sigma_q, sigma_dq) on both joints (the env's
    ``noise_scale``); a ConfigError when the pair is not such a multiple."""
    want = np.array([sigma[0], sigma[0], sigma[1], sigma[1]], dtype=np.float64)
    v = float(sigma[0] / base_sigma[0])
    if not np.allclose(v * base_sigma, want, rtol=1e-12, atol=0.0):
        raise ConfigError(f"grid.noise {tuple(sigma)!r}: allowed: multiples of {BASE_SCENARIO}'s sigmas "
                          f"{base_sigma.tolist()} (the env scales them by one factor per row)")
    return v


def _rows(grid: Grid, dqd0: np.ndarray, base_sigma: np.ndarray):
    """The rows of one arm batch: groups (e0, rate, noise) and each group's rows (one per seed;
    one row if noise-free). Returns (groups, q0, dq0, seeds, noise scale, group of each row)."""
    groups, q0e, dq0, seeds, scale, owner = [], [], [], [], [], []
    for e0, rate, sigma in itertools.product(itertools.product(grid.e0_1, grid.e0_2), grid.rates, grid.noise):
        g = len(groups)
        groups.append((e0, rate, sigma))
        v = _noise_scale(sigma, base_sigma)
        for s in range(grid.seeds if max(sigma) > 0 else 1):
            q0e.append(e0)
            dq0.append(np.zeros(2) if rate == "rest" else dqd0)
            seeds.append(s)
            scale.append(v)
            owner.append(g)
    return groups, np.array(q0e, float), np.array(dq0, float), np.array(seeds), np.array(scale), np.array(owner)


def _base_scenario():
    from ..scenarios import load_scenario

    sc = load_scenario(BASE_SCENARIO)
    base_sigma = sc.noise.scale()
    if not np.all(base_sigma > 0):
        raise ConfigError(f"scenario {BASE_SCENARIO!r}: noise {base_sigma.tolist()}: need sigma > 0 on every channel")
    return sc, base_sigma


def run_arm(grid: Grid, preset: str, mass_scale: float) -> list[dict[str, Any]]:
    """One batch: every (e0, rate, noise) setting of ``grid`` on ``preset`` x ``mass_scale``; one record
    per setting and window, with the 16 seed-mean numbers (deg) under ``measured`` and ``failed``."""
    from ..dynamics import PRESETS
    from ..references import make_reference, reference_columns

    base, base_sigma = _base_scenario()
    arm = tuple(PRESETS[preset].scaled(mass_scale).as_array().tolist())
    sc = base.with_overrides(arm=arm)
    qd = reference_columns(make_reference(sc.reference), 0.0)
    qd0, dqd0 = np.array(qd[0:2]), np.array(qd[2:4])
    groups, e0, dq0, seeds, scale, owner = _rows(grid, dqd0, base_sigma)
    wins = _windows(grid, sc.dt)
    m_all, ended = _run(sc, e0 + qd0, dq0, seeds, scale, [(a, b) for _, _, a, b in wins])
    first_end = ended.min(axis=0)  # (R,) the earliest early end over the controllers
    out = []
    for (h, w, a, b), m in zip(wins, m_all, strict=True):  # m: (4, 2, R, 2)
        for g, (ge0, rate, sigma) in enumerate(groups):
            sel = owner == g
            out.append({
                "arm": preset, "mass_scale": mass_scale, "e0_1": ge0[0], "e0_2": ge0[1], "rate": rate,
                "q0_1": ge0[0] + qd0[0], "q0_2": ge0[1] + qd0[1],
                "dq0_1": dq0[sel][0, 0], "dq0_2": dq0[sel][0, 1], "sigma_q": sigma[0], "sigma_dq": sigma[1],
                "seeds": int(sel.sum()), "horizon_s": h, "window": w, "window_start_s": a * sc.dt,
                "window_end_s": b * sc.dt, "failed": bool(np.any(first_end[sel] <= b)),
                "measured": m[:, :, sel].mean(axis=2),
            })
    return out


def _run_arm_task(args: tuple[Grid, str, float]) -> list[dict[str, Any]]:
    return run_arm(*args)
