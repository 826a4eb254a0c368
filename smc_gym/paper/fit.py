r"""The search that explains the paper's Table 1: ``python -m smc_gym.paper_fit`` (the entry of this module).

Table 1 of Zhang et al. (2022) gives 16 numbers (RMSE and AAE, Eq. 58-59, of joints 1 and 2 for the
four controllers, case 2) labelled "(Degree)", but the paper does not state the arm, the initial
state, the noise or the horizon. This command runs the four controllers over a grid of what the
paper leaves open and ranks every setting by how well it reproduces the table, under two readings
of its unit:

- ``degrees``: the numbers as labelled;
- ``radians``: the numbers are radians printed under a degree label (paper value x 180/pi deg).

The grid (:class:`Grid`; ``--quick``: :data:`QUICK_GRID`), on the ``case2`` scenario (the paper's
trajectory and disturbance, 1 ms control period, RK4):

==============  ==========================================================================================
axis            values of the default grid
==============  ==========================================================================================
arm             preset ``heavy``, ``light``, ``unit`` times a mass scale 0.5, 1, 2 (all of p1..p5 scaled);
                controllers use the plant as their model (no mismatch)
initial error   e0 = q0 - q_d(0) per joint [rad], each joint in -1.5, -0.5, -0.05, 0.05, 0.5, 1.5
initial rate    ``rest``: dq0 = 0; ``matched``: dq0 = dq_d(0) (initial rate error 0)
noise           Gaussian on the measured q and dq (case 2's kind), (sigma_q [rad], sigma_dq [rad/s]) in
                (0, 0), (1e-3, 1e-2) (case 2), (1e-2, 1e-1); noisy settings averaged over seeds 0, 1
horizon         2, 3, 4, 5, 6, 8 s
window          ``whole``: every sample of the episode; ``second-half``: samples k >= T // 2 (as
                :func:`smc_gym.metrics.rmse_second_half_deg`)
==============  ==========================================================================================

How it runs: one vector-env batch per arm setting (:func:`smc_gym.envs.make_env`; the controllers
take the arm as their model, so the arm is the batch's scenario, not a per-row ``p``), its rows the four
controllers x initial states x noise levels x seeds, each controller predicting on its own block of
rows, through :func:`smc_gym.closed_loop.closed_loop`; every horizon is a prefix of the longest episode
(nothing in the closed loop depends on the horizon), so one run to the longest horizon gives all of
them: each (horizon, window) is a window of steps the closed loop reduces on its own (the metrics of
:mod:`smc_gym.metrics`), never stored as traces. The noise level of a row is the env's ``noise_scale``
reset option on case 2's sigmas (a grid noise level must be a multiple of them), so a row with sigma s
and seed k sees exactly the noise of an env with sigma s and seed k (tested). A setting in which any row
leaves the episode early (joint speed limit, non-finite state) before the window ends is marked failed
and ranked last (its numbers are still the closed loop's, over its own steps).

Scoring (:func:`score`): for each setting the relative deviations |measured / paper - 1| of the 16
numbers and of the 12 ratios controller k / proposed (k = 2..4; RMSE and AAE; both joints); its score
is the worst of the 28. The ratios do not depend on the reading; the 16 numbers do.

Measured (``python -m smc_gym.paper_fit --jobs 2``, 2026-12-14, 23,328 settings; 127 CPU s, 521 s wall on a
shared 2-core machine at load 5-16; the CSV byte-identical over two runs): read as radians, the
unit arm with e0 = [1.5, -1.5] rad from rest over the whole 4 s ranks 1st without noise (score 0.169),
2nd with case-2 noise (0.169: 16 numbers within 16.9%, 12 ratios within 6.8%; the shipped scenario
``table1-radians``) and 3rd with 10x that noise (0.174); the best other arm scores 0.218. Read in
degrees the best score is 1.37 (heavy arm x 2, e0 = [0.05, -0.05] rad, matched rate, case-2 noise,
6 s): no setting of this grid reproduces the table as labelled.

Outputs in ``--out DIR`` (default ``paper_fit/``), each written atomically:

- ``paper_fit.csv``: one row per setting and reading, ranked within the reading (columns
  :data:`CSV_SETTING_COLUMNS`, the 16 measured numbers in deg, then the scores);
- ``paper_fit.md``: the grid, the top ``--top`` settings of each reading, where the shipped scenario
  ``table1-radians`` ranks, the command and versions (wall time and load go to stderr).
"""
from __future__ import annotations

import argparse
import itertools
import math
import os
import resource
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..config_io import ConfigError
from . import zhang2022
from .claims import table1_deviations

__all__ = ["CONTROLLERS", "DEFAULT_GRID", "QUICK_GRID", "READINGS", "Grid", "Score", "closed_loop", "fit", "main",
           "paper_table1", "rank_order", "run_arm", "score"]

#: the paper's controllers, by policy name, in Table 1's order (controller 1 = proposed first)
CONTROLLERS = tuple(zhang2022.CONTROLLERS)
METRIC_NAMES = ("rmse", "aae")
#: [deg per table unit] how each reading converts the paper's numbers to degrees
READINGS = {"degrees": 1.0, "radians": 180.0 / math.pi}
BASE_SCENARIO = "case2"
WINDOWS = ("whole", "second-half")
RATES = ("rest", "matched")
DEFAULT_OUT = "paper_fit"
DEFAULT_TOP = 10
REFERENCE_SCENARIO = "table1-radians"
CSV_FLOAT = "%.8g"


def paper_table1() -> dict[str, tuple[tuple[float, float], tuple[float, float]]]:
    """The paper's Table 1, {controller: ((RMSE j1, j2), (AAE j1, j2))} in its own unit ("Degree")."""
    return zhang2022.TABLE1


# --- scoring ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Score:
    """Relative deviations of one or more settings from the paper under one reading; leading axes
    are the settings'. ``value_dev`` (..., 4, 2, 2) [controller, metric, joint]; ``ratio_dev`` (..., 3,
    2, 2) for controllers 2-4 over proposed; inf where a measured number is not finite."""

    reading: str
    value_dev: np.ndarray
    ratio_dev: np.ndarray

    @property
    def worst_value(self) -> np.ndarray:
        """Worst relative deviation over the 16 numbers."""
        return self.value_dev.reshape(*self.value_dev.shape[:-3], 16).max(axis=-1)

    @property
    def worst_ratio(self) -> np.ndarray:
        """Worst relative deviation over the 12 ratios controller k / proposed."""
        return self.ratio_dev.reshape(*self.ratio_dev.shape[:-3], 12).max(axis=-1)

    @property
    def worst(self) -> np.ndarray:
        """The score: the worst of the 28 deviations (lower is better)."""
        return np.maximum(self.worst_value, self.worst_ratio)


def _table(t: Any, name: str) -> np.ndarray:
    """A Table-1-like mapping {controller: ((rmse1, rmse2), (aae1, aae2))} or an array (..., 4, 2, 2)
    as a float array (..., 4, 2, 2) in :data:`CONTROLLERS` order."""
    if isinstance(t, Mapping):
        missing = [c for c in CONTROLLERS if c not in t]
        if missing:
            raise ConfigError(f"{name}: missing controller {missing[0]!r}; need {', '.join(CONTROLLERS)}")
        t = [t[c] for c in CONTROLLERS]
    a = np.asarray(t, dtype=np.float64)
    if a.ndim < 3 or a.shape[-3:] != (4, 2, 2):
        raise ConfigError(f"{name}: shape {a.shape}: expected (..., 4, 2, 2) [controller, RMSE/AAE, joint]")
    return a


def score(measured: Any, paper: Any, reading: str) -> Score:
    """Deviations of ``measured`` (deg; a Table-1 mapping or an array (..., 4, 2, 2)) from ``paper``
    (Table 1 in its own unit, one table) read as ``reading`` (a key of :data:`READINGS`)."""
    if reading not in READINGS:
        raise ConfigError(f"reading={reading!r}: allowed: {', '.join(READINGS)}")
    m = _table(measured, "measured")
    p = _table(paper, "paper")
    if p.shape != (4, 2, 2) or not np.all(p > 0):
        raise ConfigError(f"paper: expected one table of positive numbers (4, 2, 2), got shape {p.shape}")
    value_dev, ratio_dev = table1_deviations(m, p * READINGS[reading])  # the paper check's scoring
    ok = np.all(np.isfinite(m) & (m > 0), axis=(-3, -2, -1))[..., None, None, None]
    return Score(reading, np.where(ok, value_dev, np.inf), np.where(ok, ratio_dev, np.inf))


def rank_order(s: Score) -> np.ndarray:
    """Indices of the settings (1-D), best first: by the worst deviation, then the worst over the 16
    numbers; ties keep the grid order."""
    if s.worst.ndim != 1:
        raise ConfigError(f"rank_order: expected one axis of settings, got shape {s.worst.shape}")
    return np.lexsort((np.arange(s.worst.size), s.worst_value, s.worst))


# --- the grid ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Grid:
    """What the paper leaves open, as axes of a product grid (see the module docstring)."""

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


# --- the search and its outputs ---------------------------------------------------------------------
MEASURED_COLUMNS = tuple(f"{c}_{m}_j{j}_deg" for c in CONTROLLERS for m in METRIC_NAMES for j in (1, 2))
CSV_SETTING_COLUMNS = ("arm", "mass_scale", "e0_1", "e0_2", "rate", "q0_1", "q0_2", "dq0_1", "dq0_2", "sigma_q",
                       "sigma_dq", "seeds", "horizon_s", "window", "window_start_s", "window_end_s", "failed")
SCORE_COLUMNS = ("reading", "rank", "score", "worst_value_dev", "worst_ratio_dev")


def fit(grid: Grid, jobs: int = 1, progress=None):
    """Run the grid (one batch per arm setting, ``jobs`` processes) and score it: a pandas DataFrame,
    one row per setting and reading, ranked within each reading (columns :data:`SCORE_COLUMNS`,
    :data:`CSV_SETTING_COLUMNS`, :data:`MEASURED_COLUMNS`)."""
    import pandas as pd

    from ..parallel import run_tasks

    tasks = [(grid, a, s) for a, s in grid.arm_settings]
    records: list[dict[str, Any]] = []
    for recs in run_tasks(_run_arm_task, tasks, jobs=jobs, progress=progress, desc="arms",
                          describe=lambda t: f"arm {t[1]} x {t[2]:g}"):
        records += recs
    measured = np.stack([r.pop("measured") for r in records])  # (S, 4, 2, 2)
    settings = pd.DataFrame.from_records(records, columns=list(CSV_SETTING_COLUMNS))
    values = pd.DataFrame(measured.reshape(len(records), 16), columns=list(MEASURED_COLUMNS))
    failed = settings["failed"].to_numpy()
    paper = paper_table1()
    frames = []
    for reading in READINGS:
        s = score(np.where(failed[:, None, None, None], np.nan, measured), paper, reading)
        order = rank_order(s)
        df = pd.concat([settings, values], axis=1)
        df.insert(0, "worst_ratio_dev", s.worst_ratio)
        df.insert(0, "worst_value_dev", s.worst_value)
        df.insert(0, "score", s.worst)
        ranks = np.empty(len(order), np.int64)
        ranks[order] = np.arange(1, len(order) + 1)
        df.insert(0, "rank", ranks)
        df.insert(0, "reading", reading)
        frames.append(df.iloc[order])
    return pd.concat(frames, ignore_index=True)


def reference_setting() -> dict[str, Any]:
    """The setting of the shipped scenario ``table1-radians`` in the grid's terms (arm, e0, rate,
    noise, horizon; window whole)."""
    from ..dynamics import PRESETS
    from ..references import make_reference, reference_columns
    from ..scenarios import load_scenario

    sc = load_scenario(REFERENCE_SCENARIO)
    qd = reference_columns(make_reference(sc.reference), 0.0)
    arm = next((n for n, p in PRESETS.items() if sc.plant().params == p), sc.arm)
    rate = "rest" if max(map(abs, sc.dq0)) == 0 else "matched" if np.allclose(sc.dq0, qd[2:4]) else "other"
    return {"arm": arm, "mass_scale": 1.0, "e0_1": sc.q0[0] - qd[0], "e0_2": sc.q0[1] - qd[1], "rate": rate,
            "sigma_q": sc.noise.sigma_q[0], "sigma_dq": sc.noise.sigma_dq[0], "horizon_s": sc.horizon, "window": "whole"}


def _locate(df, setting: Mapping[str, Any]):
    """Rows of ``df`` matching ``setting`` (floats to 1e-9)."""
    sel = np.ones(len(df), bool)
    for k, v in setting.items():
        col = df[k].to_numpy()
        sel &= np.isclose(col.astype(float), float(v), rtol=0, atol=1e-9) if isinstance(v, (int, float)) else col == v
    return df[sel]


SHOW = ("rank", "score", "worst_value_dev", "worst_ratio_dev", "arm", "mass_scale", "e0_1", "e0_2", "rate", "sigma_q",
        "sigma_dq", "horizon_s", "window", "proposed_rmse_j1_deg", "proposed_rmse_j2_deg", "proposed_aae_j1_deg",
        "proposed_aae_j2_deg")


def _md_table(df) -> list[str]:
    def cell(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(SHOW) + " |", "|" + "---|" * len(SHOW)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in df[list(SHOW)].itertuples(index=False)]
    return lines


def markdown(df, grid: Grid, top: int, provenance: Sequence[str]) -> str:
    """The report: the top ``top`` settings of each reading and where ``table1-radians`` ranks."""
    ref = reference_setting()
    lines = ["# Table 1 of Zhang et al. (2022): which setting reproduces it", "",
             "Generated by `python -m smc_gym.paper_fit` (see its module docstring). Score: the worst relative "
             "deviation over the 16 numbers and the 12 ratios controller k / proposed (lower is better); "
             "`degrees` reads the table as labelled, `radians` as paper value x 180/pi.", "",
             f"Grid ({grid.n_settings} settings):", "", *grid.describe(), ""]
    for reading in READINGS:
        d = df[df["reading"] == reading]
        lines += [f"## Reading: {reading}", "", *_md_table(d.head(top)), ""]
        hit = _locate(d, ref)
        where = ("not in this grid" if hit.empty else
                 f"rank {int(hit['rank'].iloc[0])} of {len(d)}, score {hit['score'].iloc[0]:.4g} "
                 f"(16 numbers {hit['worst_value_dev'].iloc[0]:.4g}, 12 ratios {hit['worst_ratio_dev'].iloc[0]:.4g})")
        shown = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in ref.items())
        lines += [f"Scenario `{REFERENCE_SCENARIO}` ({shown}): {where}.", ""]
    lines += ["## Provenance", "", *[f"- {x}" for x in provenance], ""]
    return "\n".join(lines)


def _versions() -> str:
    from ..provenance import versions

    return ", ".join(f"{k} {v}" for k, v in versions(("smc-gym", "numpy", "gymnasium", "numba", "pandas")).items())


def _parser() -> argparse.ArgumentParser:
    from ..cli import Parser, add_jobs, add_out, add_quiet

    p = Parser(prog="python -m smc_gym.paper_fit",
                description="Search the settings the paper leaves open (arm, initial error and rate, noise, "
                            "horizon, window) for the one that reproduces its Table 1, read in degrees and in "
                            "radians; write DIR/paper_fit.csv (all settings, ranked) and DIR/paper_fit.md (top K).")
    p.add_argument("--quick", action="store_true", help="the small test grid (unit arm, 2 settings, 2 and 4 s)")
    add_out(p, default=DEFAULT_OUT, help="output folder")
    p.add_argument("--top", type=int, default=DEFAULT_TOP, metavar="K",
                   help=f"settings shown per reading (default {DEFAULT_TOP})")
    add_jobs(p, help="processes (default min(2, CPUs)); results do not depend on it")
    add_quiet(p, help="no progress bar and no report on stdout")
    return p


def _check_args(args) -> Path:
    if args.top < 1:
        raise ConfigError(f"--top {args.top}: allowed >= 1")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {args.out}: exists and is not a folder")
    from ..output import check_out_dir

    return check_out_dir(args.out)  # the text as given: Path("") would be "."


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok; 2 bad input, an unwritable DIR or a dead worker; 128 + N
    for signal N: :func:`smc_gym.parallel.cli_main`)."""
    from ..parallel import cli_main

    return cli_main(lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    from ..output import OutputSet

    t0 = time.perf_counter()
    load0 = os.getloadavg()
    args = _parser().parse_args(argv)
    out = _check_args(args)
    outputs = OutputSet(out, tool="paper-fit", targets=["paper_fit.csv", "paper_fit.md"])
    grid = QUICK_GRID if args.quick else DEFAULT_GRID
    jobs = args.jobs or min(2, os.cpu_count() or 1)
    df = fit(grid, jobs, progress=not args.quiet)
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    cpu = sum(getattr(resource.getrusage(who), f) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
              for f in ("ru_utime", "ru_stime"))
    provenance = [
        f"command: python -m smc_gym.paper_fit{' --quick' if args.quick else ''} --top {args.top} --jobs {jobs}",
        f"base scenario: {BASE_SCENARIO}; controllers: {', '.join(CONTROLLERS)}; "
        f"{len(grid.arm_settings)} batches, {grid.n_settings} settings",
        f"versions: {_versions()}",
    ]  # no wall time or load here: the file is byte-identical over reruns; they go to stderr below
    text = markdown(df, grid, args.top, provenance)
    with outputs:  # both files replaced together, or neither
        outputs.write_text("paper_fit.csv", df.to_csv(index=False, float_format=CSV_FLOAT))
        outputs.write_text("paper_fit.md", text)
        outputs.commit()
    if not args.quiet:
        print(text)
    print(f"wrote {out / 'paper_fit.csv'} ({len(df)} rows) and {out / 'paper_fit.md'} in {wall:.1f} s on {jobs} processes "
          f"({cpu:.1f} CPU s, {os.cpu_count()} CPUs; load average (1, 5, 15 min) at start "
          f"{', '.join(f'{x:.1f}' for x in load0)}, at end {', '.join(f'{x:.1f}' for x in load1)})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
