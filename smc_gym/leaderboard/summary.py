"""The one aggregation: a policy on a scenario over its runs (mean, sample std), and the ranking.

Every report (the leaderboard's tables, the paper check's claims) reads these summaries; none reduces
the per-row metrics a second way.

A trained agent's result holds the rows of every training seed (``res.train_seed``). Its score is the mean
over training seeds of each seed's score (mean over that seed's runs of the mean of both joints' RMSE),
with its interval from :func:`smc_gym.leaderboard.stats.interval` (below 5 seeds the range [min, max] of the
seeds' scores, labelled "range of n seeds"; from 5 on a 95% bootstrap stratified by seed over the seeds and
their runs, 10,000 resamples, numpy ``default_rng(0)``, so deterministic) and, from :data:`IQM_MIN_SEEDS`
seeds on, the interquartile mean over seeds (:func:`iqm`, as rliable recommends). Its other means pool
every seed's runs.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import metrics as _metrics
from . import stats as _stats

__all__ = ["BOOTSTRAP_RESAMPLES", "IQM_MIN_SEEDS", "SCORE", "Summary", "bootstrap_ci", "find", "iqm", "rank",
           "summarize"]

#: the ranking metric: mean over runs of the mean of both joints' value (lower is better)
SCORE = "rmse_deg"
BOOTSTRAP_RESAMPLES = _stats.BOOTSTRAP_RESAMPLES
IQM_MIN_SEEDS = _stats.MIN_SEEDS_95  #: the interquartile mean is reported from this many training seeds on


def bootstrap_ci(values, level: float = 0.95, n_resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (resampled with replacement, numpy
    ``default_rng(seed)``); (inf, inf) if a value is non-finite, the value twice for a single one."""
    x = np.asarray(values, dtype=np.float64).ravel()
    if len(x) == 0:
        raise ValueError("bootstrap_ci: no values")
    if not np.all(np.isfinite(x)):
        return math.inf, math.inf
    means = x[np.random.default_rng(seed).integers(0, len(x), size=(n_resamples, len(x)))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(min(lo, x.mean())), float(max(hi, x.mean()))  # rounding of equal values cannot exclude the mean


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle half after dropping floor(n / 4) values at each end
    (:func:`smc_gym.leaderboard.stats.iqm`: scipy.stats.trim_mean(x, 0.25), rliable's IQM)."""
    return _stats.iqm(values)


@dataclass(frozen=True)
class Summary:
    """One policy on one scenario, over the given rows (default: the leaderboard rows)."""

    scenario: str
    controller: str
    n: int  #: runs (seeds x initial conditions)
    mean: dict  #: column -> (2,); inf if any run's value is non-finite
    std: dict  #: column -> (2,) sample std (ddof 1); nan for a single run or a non-finite value
    n_inf: dict  #: column -> (2,) count of non-finite values (settling: not settled)
    score: float  #: mean over runs of the mean of both joints' SCORE metric
    score_std: float  #: its sample std over runs (nan for a single run)
    n_terminated: int
    note: str = ""
    train_seeds: tuple = ()  #: training seeds of an agent (empty for a fixed controller)
    seed_scores: tuple = ()  #: score of each training seed (same order)
    score_ci: tuple = (math.nan, math.nan)  #: interval of ``score`` over training seeds (``score_ci_label``)
    score_ci_label: str = ""  #: what ``score_ci`` is: 'range of 3 seeds', '95% bootstrap interval, n = 5 seeds'
    score_iqm: float = math.nan  #: interquartile mean of ``seed_scores`` (from IQM_MIN_SEEDS seeds on)
    peak_torque: float = math.nan  #: [N m] max |tau| over the runs, joints and steps (nan: not recorded)

    @property
    def runs_per_seed(self) -> int:
        return self.n // max(1, len(self.train_seeds))

    @property
    def rank_key(self) -> tuple:
        """Runs without termination first, then by score, then by name."""
        return self.n_terminated > 0, self.score if math.isfinite(self.score) else math.inf, self.controller


def _std(x: np.ndarray) -> np.ndarray:
    return np.std(x, axis=0, ddof=1) if len(x) > 1 else np.full(x.shape[1:], np.nan)


def summarize(res, rows: np.ndarray | None = None) -> Summary:
    """Summary of a :class:`~smc_gym.leaderboard.run.RunResult` over ``rows`` (default: leaderboard rows)."""
    rows = res.leaderboard_rows if rows is None else np.asarray(rows)
    mean, std, n_inf = {}, {}, {}
    for m in _metrics.METRICS:  # the registry, read at call time
        x = res.metrics[m.column][rows]
        finite = np.isfinite(x)
        n_inf[m.column] = (~finite).sum(axis=0)
        with np.errstate(invalid="ignore"):
            mean[m.column] = np.where(finite.all(axis=0), x.mean(axis=0), np.inf)
            std[m.column] = np.where(finite.all(axis=0), _std(x), np.nan)
    score_rows = res.metrics[SCORE][rows].mean(axis=1)
    terminated = [int(i) for i in rows if res.failure[i]]
    note = ""
    if terminated:
        i = terminated[0]
        reasons = sorted({res.failure[j] for j in terminated})
        note = (f"terminated early in {len(terminated)}/{len(rows)} runs ({', '.join(reasons)}; first at "
                f"t = {res.n_steps[i] * res.dt:.3f} s, seed {int(res.seeds[i])}): ranked last")
    with np.errstate(invalid="ignore"):  # inf scores: nan spread
        score_std = float(_std(score_rows[:, None])[0])
    score, extra = float(score_rows.mean()), {}
    peak = res.metrics.get("max_torque_Nm")
    if peak is not None and len(rows):
        extra["peak_torque"] = float(np.max(peak[rows]))
    train = getattr(res, "train_seed", None)
    if train is not None and len(rows):
        seeds = tuple(int(k) for k in dict.fromkeys(train[rows].tolist()))  # in row order
        strata = [score_rows[train[rows] == k] for k in seeds]
        per_seed = tuple(float(x.mean()) for x in strata)
        score = float(np.mean(per_seed))
        iv = _stats.interval(strata) if len(seeds) > 1 else None
        extra.update(train_seeds=seeds, seed_scores=per_seed,
                     score_ci=(iv.lo, iv.hi) if iv else (math.nan, math.nan), score_ci_label=iv.label if iv else "",
                     score_iqm=iqm(per_seed) if len(seeds) >= IQM_MIN_SEEDS else math.nan)
    return Summary(res.scenario, res.controller, len(rows), mean, std, n_inf, score, score_std,
                   len(terminated), note, **extra)


def rank(results_or_summaries: Sequence) -> dict[str, list[Summary]]:
    """scenario -> summaries, best first (see :attr:`Summary.rank_key`). Takes RunResults or Summaries."""
    by_scenario: dict[str, list[Summary]] = {}
    for x in results_or_summaries:
        s = x if isinstance(x, Summary) else summarize(x)
        by_scenario.setdefault(s.scenario, []).append(s)
    for ss in by_scenario.values():
        ss.sort(key=lambda s: s.rank_key)
    return by_scenario


def find(ranked: dict[str, list[Summary]], scenario: str, controller: str) -> Summary | None:
    """The summary of ``controller`` on ``scenario``, or None if it did not run."""
    return next((s for s in ranked.get(scenario, ()) if s.controller == controller), None)
