"""Outputs of a study (the core's, for every space): trials.csv, front.csv, best.yaml and the figures.

The set is replaced all-or-nothing through :class:`smc_gym.output.OutputSet`: a reader sees the
previous run's complete set or this one's. ``study.db`` is not part of the set (the study commits
its trials itself). trials.csv: one row per trial, ``number, state``, every objective (the space's
:class:`~smc_gym.tuning.study.Objective` columns), then the space's own columns. front.csv (a study
with more than one objective): the same columns, the rows of :func:`smc_gym.tuning.study.front`.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from .study import Space, front

__all__ = ["TARGETS", "front_csv", "history_figures", "num", "trials_csv", "write_outputs"]

TARGETS = ("trials.csv", "front.csv", "best.yaml", "optimization_history.png", "param_importances.png")  #: the output set


def num(v) -> str:
    """A trials.csv cell of a number: its repr (a float's shortest round-trip text), "" for None."""
    return "" if v is None else repr(float(v))


def _table(trials, space: Space) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["number", "state", *(o.column for o in space.objectives), *space.columns])
    for t in trials:
        w.writerow([t.number, t.state.name, *(num(t.user_attrs.get(o.attr)) for o in space.objectives), *space.row(t)])
    return buf.getvalue()


def trials_csv(study, space: Space) -> str:
    """One row per trial (see the module docstring)."""
    return _table(study.get_trials(deepcopy=False), space)


def front_csv(study, space: Space) -> str:
    """The non-dominated feasible COMPLETE trials, trials.csv's columns (see the module docstring)."""
    return _table(front(study), space)


def _value(t) -> float:
    """A trial's (first) objective, or a pruned trial's last reported value (nan: none)."""
    if t.values:
        return float(t.values[0])
    return float(t.intermediate_values[max(t.intermediate_values)]) if t.intermediate_values else math.nan


def history_figures(study, out, ylabel: str = "mean RMSE [deg]", labels: tuple[str, str, str] = (
        "over budget", "within budget", "best within budget"), include_pruned: bool = False) -> list[str]:
    """optimization_history.png (and param_importances.png from 3 complete trials) into OutputSet ``out``.

    A COMPLETE trial counts toward the best when its user attr ``feasible`` is true (absent: true);
    ``include_pruned`` also draws PRUNED trials (at their last reported value) with the first label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna
    from optuna.trial import TrialState

    states = (TrialState.COMPLETE, TrialState.PRUNED) if include_pruned else (TrialState.COMPLETE,)
    done = [t for t in study.get_trials(deepcopy=False, states=states) if math.isfinite(_value(t))]
    if not done:
        return []
    written = []
    num = np.array([t.number for t in done])
    val = np.array([_value(t) for t in done])
    ok = np.array([t.state == TrialState.COMPLETE and bool(t.user_attrs.get("feasible", True)) for t in done])
    best = np.minimum.accumulate(np.where(ok, val, np.inf))
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.scatter(num[~ok], val[~ok], s=8, c="0.7", label=labels[0])
    ax.scatter(num[ok], val[ok], s=8, c="C0", label=labels[1])
    ax.step(num[np.isfinite(best)], best[np.isfinite(best)], where="post", c="C3", label=labels[2])
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel(ylabel)
    ax.set_title(f"optimization history: {study.study_name}")
    ax.legend()
    fig.tight_layout()
    written.append(_save(fig, out, "optimization_history.png"))
    plt.close(fig)
    if len(done) >= 3:
        try:
            imp = optuna.importance.get_param_importances(
                study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
        except (RuntimeError, ValueError):  # too few or degenerate trials: no importance to plot
            imp = {}
        if imp:
            names = list(imp)[::-1]
            fig, ax = plt.subplots(figsize=(7, max(2.5, 0.28 * len(names) + 1)))
            ax.barh(names, [imp[n] for n in names], color="C0")
            ax.set_xlabel("importance (PED-ANOVA)")
            ax.set_title(f"parameter importance: {study.study_name}")
            fig.tight_layout()
            written.append(_save(fig, out, "param_importances.png"))
            plt.close(fig)
    return written


def _save(fig, out, rel: str) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    out.write_bytes(rel, buf.getvalue())
    return rel


def write_outputs(study, space: Space, out: Path, tool: str, figures: bool = True, **figure_kw) -> list[str]:
    """trials.csv, front.csv (more than one objective), best.yaml (when the space gives one) and the figures
    (``figure_kw``: :func:`history_figures`' labels) in ``out``, as one set; the names written."""
    from smc_gym.output import OutputSet

    outs = OutputSet(out, tool=tool, targets=TARGETS, keep=() if figures else ("*.png",))
    with outs:
        outs.write_text("trials.csv", trials_csv(study, space))
        written = ["trials.csv"]
        if len(space.objectives) > 1:
            outs.write_text("front.csv", front_csv(study, space))
            written.append("front.csv")
        text = space.best_yaml(study)
        if text is not None:
            outs.write_text("best.yaml", text)
            written.append("best.yaml")
        if figures:
            written += history_figures(study, outs, **figure_kw)
        outs.commit()
    return written
