"""The paper's Figs. 1-9 (and two of ours) from a run: which scenario each figure shows, and its caption.

Drawing is :mod:`smc_gym.plots`; this module picks the data and names the files (the paper's figure
numbers): Figs. 1-6 from case1 (or the first
scenario run), Fig. 7 and the settling sweep from the initial-conditions study (or the first scenario with
several initial conditions or a sweep), Figs. 8-9 from case2.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from . import zhang2022 as paper

__all__ = ["BASELINES", "FIGURE_CAPTIONS", "captions", "make_figures"]

#: drawn in every panel whatever their rank (the rest: the best by RMSE, up to plots.MAX_PANEL_LINES)
BASELINES = (paper.PROPOSED, "computed-torque", "pid")

FIGURE_CAPTIONS = {
    "fig1_tracking.png": "trajectory tracking, case1 (paper Fig. 1)",
    "fig2_error.png": "tracking error with the second half enlarged, case1 (Fig. 2)",
    "fig3_torque.png": "control input with the first 0.3 s enlarged, case1 (Fig. 3)",
    "fig4_v1.png": "adaptive estimate v1, case1 (Fig. 4)",
    "fig5_v2.png": "adaptive estimate v2, case1 (Fig. 5)",
    "fig6_v3.png": "adaptive estimate v3, case1 (Fig. 6)",
    "fig7_initial_conditions.png": "tracking from different initial positions, initial-conditions (Fig. 7)",
    "fig8_noise_error.png": "tracking error under measurement noise, case2 (Fig. 8)",
    "fig9_noise_torque.png": "control torque under measurement noise, case2 (Fig. 9)",
    "fig10_settling_vs_initial_error.png": "settling time vs initial error with the bound T1 + T2 (not in the paper)",
    "fig11_errors_all_scenarios.png": "tracking error of every controller on every scenario, symlog (not in the paper)",
}


def captions(names: Sequence[str]) -> list[tuple[str, str]]:
    """(file name, caption) in figure order."""
    order = list(FIGURE_CAPTIONS)
    key = lambda n: (order.index(n) if n in order else len(order), n)  # noqa: E731
    return [(n, FIGURE_CAPTIONS.get(n, "")) for n in sorted(names, key=key)]


def _tasks(by_scenario: dict, colors: dict, bounds: dict, folder: Path, threshold_deg: float) -> list[tuple]:
    from .. import plots

    main = paper.CASE1 if paper.CASE1 in by_scenario else next(iter(by_scenario))
    rs = by_scenario[main]
    tasks = [
        (plots.tracking, (rs, colors, main, folder, "fig1_tracking.png", f"Trajectory tracking, {main} (cf. Fig. 1)")),
        (plots.errors, (rs, colors, main, folder, "fig2_error.png",
                        f"Tracking error, {main} (cf. Fig. 2; inset: second half enlarged)")),
        (plots.torques, (rs, colors, main, folder, "fig3_torque.png",
                         f"Control input, {main} (cf. Fig. 3; inset: first 0.3 s enlarged)")),
        (plots.estimates, (rs, colors, main, folder,
                           [(f"fig{n}_v{k + 1}.png", f"Adaptive estimate $\\hat v_{k + 1}$ (Eq. 19), {main} (cf. Fig. {n})")
                            for k, n in enumerate((4, 5, 6))])),
    ]
    ic = next((s for s in (paper.IC_STUDY, *by_scenario) if s in by_scenario
               and any(len(r.trace_rows) > 1 or (r.ic < 0).any() for r in by_scenario[s])), None)
    if ic is not None:
        tasks.append((plots.initial_conditions, (by_scenario[ic], colors, ic, folder, "fig7_initial_conditions.png",
                                                 "cf. Fig. 7")))
        tasks.append((plots.settling_sweep, (by_scenario[ic], colors, bounds, ic, folder, threshold_deg,
                                             "fig10_settling_vs_initial_error.png")))
    if paper.CASE2 in by_scenario:
        rs2 = by_scenario[paper.CASE2]
        tasks.append((plots.errors, (rs2, colors, paper.CASE2, folder, "fig8_noise_error.png",
                                     f"Tracking error under measurement noise, {paper.CASE2} (cf. Fig. 8; inset: second "
                                     "half enlarged)")))
        tasks.append((plots.torques, (rs2, colors, paper.CASE2, folder, "fig9_noise_torque.png",
                                      f"Control torque under measurement noise, {paper.CASE2} (cf. Fig. 9; inset: first "
                                      "0.3 s enlarged)")))
    tasks.append((plots.all_scenarios, (by_scenario, colors, folder, "fig11_errors_all_scenarios.png")))
    return tasks


def make_figures(results: Sequence, bounds: dict, folder: Path, threshold_deg: float, jobs: int = 1) -> list[str]:
    """Write the figures for ``results`` into ``folder``; returns the file names written (sorted)."""
    from .. import plots

    if not results:
        return []
    colors = plots.prepare(sorted({r.controller for r in results}), BASELINES)
    by_scenario: dict[str, list] = {}
    for r in results:
        by_scenario.setdefault(r.scenario, []).append(r)
    for rs in by_scenario.values():
        rs.sort(key=lambda r: r.controller)
    return plots.draw(_tasks(by_scenario, colors, bounds, Path(folder), threshold_deg), jobs)
