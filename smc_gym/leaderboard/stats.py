r"""Statistics that say what they are: intervals labelled with their n, the IQM, normalized aggregates,
performance profiles and the probability of improvement (Agarwal et al. 2021, "Deep RL at the edge of the
statistical precipice", the rliable library).

* :func:`interval` of a score that is the mean over training seeds (strata) of each seed's mean over its
  test episodes: from :data:`MIN_SEEDS_95` strata on, a percentile bootstrap 95% interval stratified by seed
  (:func:`stratified_bootstrap`; one stratum: ``scipy.stats.bootstrap`` over its episodes); below, no
  confidence level is claimed: the interval is [min, max] of the strata's means, labelled "range of n seeds".
  With 3 seeds a percentile bootstrap of the mean is that range anyway (each end is drawn alone with
  probability 1/27 > 2.5%), with a true coverage of 64-75% (issue 22), so calling it 95% would be false.
* :func:`iqm`: the interquartile mean, ``scipy.stats.trim_mean(x, 0.25)``, reported from MIN_SEEDS_95 on.
* :func:`normalized_aggregate`: per group, each episode's score divided by a named reference policy's score on
  the same episode (scenario, seed, initial condition), aggregated as above with its interval.
* :func:`performance_profile`: the fraction of runs with normalized score <= tau (lower is better).
* :func:`probability_of_improvement`: P(X < Y) = U / (n m), U the Mann-Whitney statistic of (Y, X);
  :func:`poi_matrix` averages it over the scenarios both policies ran (rliable's per-task average).
* :func:`write_figures`: both as PNGs from results.csv's rows (the evaluator's figures step).

Scores here are errors (lower is better), in the unit of the score column (deg for RMSE).
"""
from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.stats

from ..metrics import WINDOWS

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "EPISODE",
    "LEVEL",
    "MIN_SEEDS_95",
    "PROFILE_WINDOWS",
    "REFERENCE",
    "Interval",
    "interval",
    "iqm",
    "normalized_aggregate",
    "performance_profile",
    "poi_matrix",
    "probability_of_improvement",
    "run_scores",
    "stratified_bootstrap",
    "write_figures",
]

MIN_SEEDS_95 = 5  #: strata (training seeds) from which an interval is called 95% and the IQM is reported
LEVEL = 0.95  #: the confidence level of the bootstrap intervals
BOOTSTRAP_RESAMPLES = 10_000
#: the named reference controller of the normalized aggregates and figures (a textbook controller every run has)
REFERENCE = "computed-torque"
#: the columns that name one test episode in results.csv: every policy meets the same episodes
EPISODE = ("scenario", "seed", "ic")
NO_SEED = -1  #: the stratum of a policy without training seeds (a fixed controller)


@dataclass(frozen=True)
class Interval:
    """[lo, hi] of a score, with what it is: ``kind`` "bootstrap" (a ``level`` percentile bootstrap interval)
    or "range" ([min, max] of the strata's means, no level claimed), over ``n`` ``unit`` ("seeds" or
    "episodes")."""

    lo: float
    hi: float
    n: int
    unit: str
    kind: str
    level: float = LEVEL

    @property
    def label(self) -> str:
        """'95% bootstrap interval, n = 5 seeds' or 'range of 3 seeds'."""
        if self.kind == "bootstrap":
            return f"{100 * self.level:g}% bootstrap interval, n = {self.n} {self.unit}"
        return f"range of {self.n} {self.unit}"


def _strata(strata) -> list[np.ndarray]:
    out = [np.asarray(x, dtype=np.float64).ravel() for x in strata]
    if not out or any(len(x) == 0 for x in out):
        raise ValueError("expected at least one stratum, each with at least one value")
    return out


def stratified_bootstrap(strata: Sequence, level: float = LEVEL, n_resamples: int = BOOTSTRAP_RESAMPLES,
                         seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean over strata of each stratum's mean (numpy
    ``default_rng(seed)``). Several strata (training seeds): each resample draws the strata with replacement
    (``rng.integers(0, S, (B, S))``), then, stratum by stratum in order, its values with replacement
    (``rng.integers(0, n_s, (B, n_s))``; a stratum drawn twice in one resample uses that resample's draw of
    it), so both the seed-to-seed and the episode-to-episode spread enter. One stratum:
    ``scipy.stats.bootstrap`` of its mean (percentile method, the same rng). (inf, inf) if a value is
    non-finite."""
    xs = _strata(strata)
    if not all(np.all(np.isfinite(x)) for x in xs):
        return math.inf, math.inf
    rng = np.random.default_rng(seed)
    if len(xs) == 1:
        x = xs[0]
        if len(x) == 1 or np.ptp(x) == 0:
            return float(x[0]), float(x[0])
        res = scipy.stats.bootstrap((x,), np.mean, n_resamples=n_resamples, confidence_level=level,
                                    method="percentile", rng=rng)
        return float(res.confidence_interval.low), float(res.confidence_interval.high)
    S = len(xs)
    pick = rng.integers(0, S, size=(n_resamples, S))
    within = np.stack([x[rng.integers(0, len(x), size=(n_resamples, len(x)))].mean(axis=1) for x in xs], axis=1)
    means = np.take_along_axis(within, pick, axis=1).mean(axis=1)
    alpha = (1 - level) / 2
    lo, hi = np.percentile(means, [100 * alpha, 100 * (1 - alpha)])
    return float(lo), float(hi)


def interval(strata: Sequence, level: float = LEVEL, n_resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0,
             min_n: int = MIN_SEEDS_95) -> Interval:
    """The interval of the mean over ``strata`` (one array of episode scores per training seed) of each
    stratum's mean: the stratified bootstrap from ``min_n`` strata on, else the range of the strata's means.
    One stratum (a fixed controller) counts its episodes instead: bootstrap from ``min_n`` episodes on."""
    xs = _strata(strata)
    if len(xs) == 1:
        units, n, means = "episodes", len(xs[0]), xs[0]
    else:
        units, n, means = "seeds", len(xs), np.array([x.mean() for x in xs])
    if n >= min_n:
        lo, hi = stratified_bootstrap(xs, level, n_resamples, seed)
        return Interval(lo, hi, n, units, "bootstrap", level)
    if not np.all(np.isfinite(means)):
        return Interval(math.inf, math.inf, n, units, "range", level)
    return Interval(float(means.min()), float(means.max()), n, units, "range", level)


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle half after dropping floor(n / 4) values at each end, which is
    ``scipy.stats.trim_mean(x, 0.25)`` (rliable's IQM)."""
    x = np.asarray(values, dtype=np.float64).ravel()
    if len(x) == 0:
        raise ValueError("iqm: no values")
    return float(scipy.stats.trim_mean(x, 0.25))


# --- results.csv -----------------------------------------------------------------------------------------
def run_scores(results: pd.DataFrame | str | Path, column: str = "rmse_deg", keys: Sequence[str] = (),
               track: str | None = "") -> pd.DataFrame:
    """One row per run (scenario, controller, train_seed, seed, ic and the extra ``keys`` columns) with
    ``score`` = the mean over both joints of ``column``, from results.csv's rows (a DataFrame, a path, or the
    CSV text) of one ``track`` ('' = the main run; results.csv's ``track`` column, smc_gym.tracks; None = every
    row, the caller keying by ``track``). A fixed
    controller's empty train_seed becomes :data:`NO_SEED`."""
    if isinstance(results, Path) or (isinstance(results, str) and "\n" not in results):
        df = pd.read_csv(results)
    elif isinstance(results, str):
        df = pd.read_csv(io.StringIO(results))
    else:
        df = results.copy()
    missing = {"controller", "joint", column, *EPISODE, *keys} - set(df.columns)
    if missing:
        raise ValueError(f"results: missing column(s) {', '.join(sorted(missing))}")
    if "track" in df.columns and track is not None:
        df = df[df["track"].astype(object).fillna("") == track].copy()
    elif track:
        raise ValueError(f"results: no track column, so no rows of track {track!r}")
    if "train_seed" not in df.columns:
        df["train_seed"] = NO_SEED
    df["train_seed"] = pd.to_numeric(df["train_seed"], errors="coerce").fillna(NO_SEED).astype(int)
    by = ["scenario", "controller", "train_seed", "seed", "ic", *keys]
    return df.groupby(by, sort=True)[column].mean().rename("score").reset_index()


def _seed_strata(runs: pd.DataFrame, value: str) -> list[np.ndarray]:
    return [g[value].to_numpy() for _, g in runs.groupby("train_seed", sort=True)]


def normalized_aggregate(runs: pd.DataFrame, reference: str, group_cols: Sequence[str] = ("controller",),
                         score: str = "score") -> pd.DataFrame:
    """Per group of ``group_cols``: each run's ``score`` divided by ``reference``'s score on the same episode
    (:data:`EPISODE`, and every other group column but the controller; a reference with several training seeds
    counts with the mean over them), then the mean over training seeds of each seed's mean (``value``), its
    :func:`interval` (``lo``, ``hi``, ``label``), the IQM over seeds from MIN_SEEDS_95 seeds on (else nan), and
    the counts. Episodes the reference did not run are left out (``n_episodes`` counts the rest). KeyError
    if the reference ran none."""
    group_cols = list(group_cols)
    if "controller" not in group_cols:
        raise ValueError("group_cols must include 'controller'")
    match = [*EPISODE, *[c for c in group_cols if c not in ("controller", *EPISODE)]]
    ref = runs[runs["controller"] == reference]
    if ref.empty:
        raise KeyError(f"reference policy {reference!r} has no runs; known: {', '.join(sorted(runs['controller'].unique()))}")
    ref = ref.groupby(match, sort=True)[score].mean().rename("_ref").reset_index()
    joined = runs.merge(ref, on=match, how="inner")
    joined["normalized"] = joined[score] / joined["_ref"]
    rows = []
    for key, g in joined.groupby(group_cols, sort=True):
        strata = _seed_strata(g, "normalized")
        iv = interval(strata)
        seed_means = [s.mean() for s in strata]
        n_seeds = len(strata) if g["train_seed"].max() != NO_SEED else 0
        rows.append({**dict(zip(group_cols, key if isinstance(key, tuple) else (key,), strict=True)),
                     "value": float(np.mean(seed_means)), "lo": iv.lo, "hi": iv.hi, "label": iv.label,
                     "iqm": iqm(seed_means) if n_seeds >= MIN_SEEDS_95 else math.nan,
                     "n_seeds": n_seeds, "n_episodes": int(g[list(match)].drop_duplicates().shape[0])})
    return pd.DataFrame(rows)


def performance_profile(normalized: dict[str, np.ndarray], taus: np.ndarray) -> dict[str, np.ndarray]:
    """{policy: fraction of its runs with normalized score <= tau, for each tau} (lower scores are better: the
    profile rises with tau; rliable's performance profile with the inequality turned for errors)."""
    taus = np.asarray(taus, dtype=np.float64)
    return {k: (np.asarray(v, dtype=np.float64)[None, :] <= taus[:, None]).mean(axis=1) for k, v in normalized.items()}


def probability_of_improvement(x, y) -> float:
    """P(X < Y): the probability that a run of X has a lower (better) score than a run of Y, ties counted half,
    = U / (n m) with U the Mann-Whitney statistic of (y, x) (the pairs with y > x)."""
    x, y = np.asarray(x, dtype=np.float64).ravel(), np.asarray(y, dtype=np.float64).ravel()
    if len(x) == 0 or len(y) == 0:
        raise ValueError("probability_of_improvement: empty sample")
    u = scipy.stats.mannwhitneyu(y, x, alternative="two-sided").statistic
    return float(u) / (len(x) * len(y))


def poi_matrix(runs: pd.DataFrame, order: Sequence[str]) -> np.ndarray:
    """P[i, j] = P(X_i < Y_j) per scenario (:func:`probability_of_improvement` of the two policies' run scores
    there), averaged over the scenarios both ran (rliable's per-task average; nan if they share none)."""
    by = {(c, s): g["score"].to_numpy() for (c, s), g in runs.groupby(["controller", "scenario"], sort=True)}
    P = np.full((len(order), len(order)), np.nan)
    for i, a in enumerate(order):
        for j, b in enumerate(order):
            both = sorted({s for c, s in by if c == a} & {s for c, s in by if c == b})
            if both:
                P[i, j] = float(np.mean([probability_of_improvement(by[a, s], by[b, s]) for s in both]))
    return P


# --- figures ---------------------------------------------------------------------------------------------
PROFILE_FIGURE = "performance_profiles.png"
POI_FIGURE = "probability_of_improvement.png"


def _normalized_runs(runs: pd.DataFrame, reference: str) -> dict[str, np.ndarray]:
    ref = runs[runs["controller"] == reference].groupby(list(EPISODE))["score"].mean().rename("_ref").reset_index()
    joined = runs.merge(ref, on=list(EPISODE), how="inner")
    joined["normalized"] = joined["score"] / joined["_ref"]
    return {c: g["normalized"].to_numpy() for c, g in joined.groupby("controller", sort=True)}


#: the profiles' panels: (results.csv column, what it is); the whole episode is the ranking column
PROFILE_WINDOWS = (("rmse_deg", "whole episode (ranking)"), *((f"rmse_{key}_deg", text) for key, text, _p in WINDOWS))


def write_figures(results_csv: str, folder: Path, reference: str = REFERENCE) -> list[tuple[str, str]]:
    """The performance profiles (one panel per window of :data:`PROFILE_WINDOWS` results.csv has) and the
    probability-of-improvement matrix (whole-episode RMSE) of every policy in results.csv's text, each run's
    score normalized by ``reference``'s on the same episode, as PNGs in ``folder``; returns
    [(file name, caption)], [] when the reference did not run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = pd.read_csv(io.StringIO(results_csv))
    if reference not in set(df["controller"]):
        return []
    panels = [(col, what, _normalized_runs(run_scores(df, col), reference)) for col, what in PROFILE_WINDOWS
              if col in df.columns]
    norm = panels[0][2]
    with plt.rc_context({"font.size": 8}):
        fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.5), dpi=100, squeeze=False)
        for ax, (_col, what, nm) in zip(axes[0], panels, strict=True):
            finite = np.concatenate([v[np.isfinite(v) & (v > 0)] for v in nm.values()])
            lo = min(0.1, float(finite.min())) if len(finite) else 0.1
            hi = max(2.0, float(finite.max())) if len(finite) else 2.0
            taus = np.geomspace(lo, hi, 400)
            prof = performance_profile(nm, taus)
            for c in sorted(nm, key=lambda c: (-float(prof[c].mean()), c)):
                ax.step(taus, prof[c], where="post", label=f"{c} ({len(nm[c])} runs)", lw=1.1)
            ax.set_xscale("log")
            ax.axvline(1.0, color="0.5", lw=0.8, ls="--")
            ax.set_xlabel(f"tau: RMSE / {reference}'s on the same episode")
            ax.set_title(f"RMSE, {what}")
        axes[0][0].set_ylabel("fraction of runs with normalized RMSE <= tau")
        axes[0][0].legend(fontsize=5, ncol=2, loc="lower right")
        fig.tight_layout()
        fig.savefig(folder / PROFILE_FIGURE, metadata={"Software": None})
        plt.close(fig)
        order = sorted(norm)
        k = len(order)
        P = poi_matrix(run_scores(df), order)
        fig, ax = plt.subplots(figsize=(1.5 + 0.45 * k, 1.2 + 0.4 * k), dpi=100)
        im = ax.imshow(P, vmin=0, vmax=1, cmap="RdBu")
        for i in range(k):
            for j in range(k):
                ax.text(j, i, f"{P[i, j]:.2f}", ha="center", va="center", fontsize=5)
        ax.set_xticks(range(k), order, rotation=90, fontsize=6)
        ax.set_yticks(range(k), order, fontsize=6)
        ax.set_xlabel("Y")
        ax.set_ylabel("X")
        ax.set_title("P(X < Y): a run of X has a lower whole-episode RMSE than a run of Y", fontsize=7)
        fig.colorbar(im, ax=ax, fraction=0.04)
        fig.tight_layout()
        fig.savefig(folder / POI_FIGURE, metadata={"Software": None})
        plt.close(fig)
    windows = ", ".join(what for _c, what, _n in panels)
    return [(PROFILE_FIGURE, f"performance profiles ({windows}): fraction of each policy's runs (all scenarios, "
                             f"seeds and training seeds) whose RMSE is at most tau x {reference}'s on the same "
                             "episode (Agarwal et al. 2021)"),
            (POI_FIGURE, "probability of improvement P(X < Y) = U / (n m) (Mann-Whitney U) of the whole-episode "
                         "RMSE per scenario, averaged over the scenarios both ran, every pair of policies")]

