"""The leaderboard's figures (matplotlib, Agg backend): the paper's Figs. 1-9 and a settling-time sweep.

:func:`draw` runs drawing tasks over :class:`~smc_gym.leaderboard.run.RunResult` lists and writes PNGs;
:mod:`smc_gym.paper.figures` picks which scenario each figure shows. The figures:

=====================================  ==========================================================================
file                                   content (paper figure)
=====================================  ==========================================================================
fig1_tracking.png                      q and q_d per joint, case1, enlarged inset of the first 2 s (Fig. 1)
fig2_error.png                         e per joint, case1, enlarged inset of the second half (Fig. 2)
fig3_torque.png                        applied torque per joint, case1, inset of the first 0.3 s (Fig. 3)
fig4_v1.png, fig5_v2.png, fig6_v3.png  adaptive estimates v1..v3 per joint from the policy state (Figs. 4-6)
fig7_initial_conditions.png            q per joint from each initial condition, one row per policy (Fig. 7)
                                       (beyond MAX_LINES = 24: 24 evenly spaced ones, median, 10-90 % band)
fig8_noise_error.png                   e per joint under measurement noise, case2 (Fig. 8)
fig9_noise_torque.png                  torque per joint under measurement noise, case2 (Fig. 9)
fig10_settling_vs_initial_error.png    settling time vs initial error (log), with T1 + T2 (not in the paper)
fig11_errors_all_scenarios.png         tracking error of every policy on every scenario (not in the paper)
=====================================  ==========================================================================

Every time series is the first seed of the scenario's first initial condition. Figures 4-6 show the
policies whose state is an ndarray (n_envs, 3, 2) (the SMCs' v_hat); the bound T1 + T2 is drawn for
every policy with a finite one.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

__all__ = [
    "all_scenarios",
    "draw",
    "errors",
    "estimates",
    "initial_conditions",
    "prepare",
    "sample_rows",
    "settling_sweep",
    "torques",
    "tracking",
]

DPI = 110
_STYLE: dict[str, str] = {}  #: policy -> line style, set by prepare()
_MARK: dict[str, str] = {}  #: policy -> marker, set by prepare()
_PNG_META = {"Software": None}


_LINESTYLES = ("-", "--", "-.", ":")
_MARKERS = ("o", "s", "D", "v", "P", "X")


def _colors(names: Sequence[str]) -> dict[str, str]:
    cmap = plt.get_cmap("tab10")
    return {n: matplotlib.colors.to_hex(cmap(i % 10)) for i, n in enumerate(sorted(names))}


def _styles(names: Sequence[str]) -> dict[str, str]:
    """A line style per policy, so that curves lying on top of each other stay distinguishable."""
    return {n: _LINESTYLES[i % len(_LINESTYLES)] for i, n in enumerate(sorted(names))}


def _markers(names: Sequence[str]) -> dict[str, str]:
    return {n: _MARKERS[i % len(_MARKERS)] for i, n in enumerate(sorted(names))}


def _save(fig, folder: Path, name: str, written: list[str]) -> None:
    fig.savefig(folder / name, dpi=DPI, metadata=_PNG_META)
    plt.close(fig)
    written.append(name)


def _series(res, key: str, row: int = 0):
    """(t, y) of a state-like series (q, e) with the initial value at t = 0 prepended, in its valid range."""
    tr = res.trace
    n = int(tr["n_steps"][row])
    t = np.concatenate([[0.0], tr["t"][:n]])
    y = np.concatenate([tr[f"{key}_init"][row][None], tr[key][row, :n]])
    return t, y


def _torque(res, row: int = 0):
    tr = res.trace
    n = int(tr["n_steps"][row])
    return tr["t"][:n] - res.dt, tr["tau"][row, :n]  # tau_k is held over [k dt, (k + 1) dt)


def _inset(ax, xlim, ylim, bounds=(0.42, 0.56, 0.56, 0.41)):
    axins = ax.inset_axes(list(bounds))
    axins.set_xlim(*xlim)
    axins.set_ylim(*ylim)
    axins.tick_params(labelsize=7)
    axins.grid(alpha=0.3)
    ax.indicate_inset_zoom(axins, edgecolor="0.4")
    return axins


def _ylim_window(curves, t_lo, t_hi, pad=0.15):
    lo, hi = np.inf, -np.inf
    for t, y in curves:
        m = (t >= t_lo) & (t <= t_hi)
        if m.any():
            lo, hi = min(lo, float(np.min(y[m]))), max(hi, float(np.max(y[m])))
    if not np.isfinite(lo):
        return (-1.0, 1.0)
    span = max(hi - lo, 1e-9)
    return lo - pad * span, hi + pad * span


def _per_joint_figure(results, colors, title, ylabel, get, inset=None, reference=None):
    """Two stacked panels (joints); ``get(res) -> (t, y (T, 2))``; ``inset(joint, curves) -> (xlim, ylim)``."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    for j, ax in enumerate(axes):
        curves = []
        if reference is not None:
            t, y = reference
            ax.plot(t, y[:, j], color="k", ls="--", lw=1.2, label="desired $q_d$", zorder=3)
        for res in results:
            t, y = get(res)
            curves.append((t, y[:, j]))
            ax.plot(t, y[:, j], color=colors[res.controller], ls=_STYLE[res.controller],
                    lw=1.5 if _STYLE[res.controller] == ":" else 1.1,
                    label=res.controller)
        ax.set_ylabel(f"joint {j + 1}: {ylabel}")
        ax.grid(alpha=0.3)
        if inset is not None:
            lo, hi = ax.get_ylim()
            ax.set_ylim(lo, hi + 0.9 * (hi - lo))  # free the upper part of the panel for the inset
            xlim, ylim = inset(j, curves)
            axins = _inset(ax, xlim, ylim)
            if reference is not None:
                t, y = reference
                axins.plot(t, y[:, j], color="k", ls="--", lw=1.0)
            for res, (t, y) in zip(results, curves, strict=False):
                m = (t >= xlim[0] - 1e-9) & (t <= xlim[1] + 1e-9)
                axins.plot(t[m], y[m], color=colors[res.controller], ls=_STYLE[res.controller], lw=1.0)
    axes[0].legend(loc="upper left", fontsize=8, ncol=2 if inset is not None else 3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def _second_half_inset(res_horizon):
    def inset(j, curves):
        lo = res_horizon / 2
        return (lo, res_horizon), _ylim_window(curves, lo, res_horizon)
    return inset


def _start_inset(t_end):
    def inset(j, curves):
        return (0.0, t_end), _ylim_window(curves, 0.0, t_end, pad=0.08)
    return inset


def _tracking(results, colors, scenario, folder, written):
    ref_res = results[0]
    t, q = _series(ref_res, "q")
    _, e = _series(ref_res, "e")
    horizon = ref_res.max_steps * ref_res.dt
    t_zoom = min(2.0, horizon)
    fig = _per_joint_figure(results, colors, f"Trajectory tracking, {scenario} (cf. Fig. 1)", "q [rad]",
                            lambda r: _series(r, "q"), _start_inset(t_zoom), reference=(t, q - e))
    _save(fig, folder, "fig1_tracking.png", written)


def _errors(results, colors, scenario, folder, name, title, written):
    horizon = results[0].max_steps * results[0].dt
    fig = _per_joint_figure(results, colors, title, "e [deg]",
                            lambda r: (_series(r, "e")[0], np.degrees(_series(r, "e")[1])),
                            _second_half_inset(horizon))
    _save(fig, folder, name, written)


def _torques(results, colors, scenario, folder, name, title, written):
    horizon = results[0].max_steps * results[0].dt
    fig = _per_joint_figure(results, colors, title, "torque [N m]", _torque, _start_inset(min(0.3, horizon)))
    _save(fig, folder, name, written)


def _estimates(results, colors, scenario, folder, written):
    with_v = [r for r in results if r.trace.get("v") is not None]
    if not with_v:
        return
    for k, fig_no in ((0, 4), (1, 5), (2, 6)):
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True, constrained_layout=True)
        for j, ax in enumerate(axes):
            for res in with_v:
                n = int(res.trace["n_steps"][0])
                ax.plot(res.trace["t"][:n], res.trace["v"][0, :n, k, j], color=colors[res.controller],
                        ls=_STYLE[res.controller], lw=1.3, label=res.controller)
            ax.set_ylabel(f"joint {j + 1}: $\\hat v_{k + 1}$")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="lower right", fontsize=8, ncol=2)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(f"Adaptive estimate $\\hat v_{k + 1}$ (Eq. 19), {scenario} (cf. Fig. {fig_no})")
        _save(fig, folder, f"fig{fig_no}_v{k + 1}.png", written)


MAX_LINES = 24  #: at most this many individual lines per panel; beyond, a deterministic sample and a band
_CHUNK = 2**22  #: elements per block when the band's quantiles are computed (bounds the extra memory)


def sample_rows(n: int, k: int = MAX_LINES) -> np.ndarray:
    """Indices of the lines drawn out of ``n``: all when ``n <= k``, else ``k`` evenly spaced ones (first
    and last included; deterministic)."""
    if n <= k:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, k)).astype(int))


def _band(res, n_t: int, j: int):
    """(median, 10th, 90th percentile) of q_j over every trace row, for the first ``n_t`` samples of the
    series with q_init prepended; a row's samples after its episode ended are left out. Computed in
    blocks of time, so the extra memory stays below :data:`_CHUNK` elements."""
    tr = res.trace
    n_rows = len(tr["n_steps"])
    out = np.full((3, n_t), np.nan)
    step = max(1, _CHUNK // max(n_rows, 1))
    for lo in range(0, n_t, step):
        hi = min(n_t, lo + step)
        block = np.empty((n_rows, hi - lo))
        for c, k in enumerate(range(lo, hi)):  # sample k of the series: q_init at k = 0, else q[:, k - 1]
            block[:, c] = tr["q_init"][:, j] if k == 0 else tr["q"][:, k - 1, j]
        block[np.arange(lo, hi)[None, :] > tr["n_steps"][:, None]] = np.nan
        valid = ~np.all(np.isnan(block), axis=0)
        if valid.any():
            out[:, lo:hi][:, valid] = np.nanpercentile(block[:, valid], [50, 10, 90], axis=0)
    return out


def _initial_conditions(results, colors, scenario, folder, written):
    """Fig. 7: q per joint from each initial condition; beyond :data:`MAX_LINES` initial conditions, a
    deterministic sample of that many lines over the median and the 10-90 % band of all of them."""
    results = [r for r in results if len(r.trace_rows) > 1]
    if not results:
        return
    horizon = results[0].max_steps * results[0].dt
    t_end = min(4.0, horizon)
    n_ic = len(results[0].trace_rows)
    shown = sample_rows(n_ic)
    many = len(shown) < n_ic
    cmap = plt.get_cmap("viridis")
    fig, axes = plt.subplots(len(results), 2, figsize=(11, 2.4 * len(results) + 0.8), sharex=True,
                             squeeze=False, constrained_layout=True)
    for i, res in enumerate(results):
        t_all = np.concatenate([[0.0], res.trace["t"]])
        n_t = int(np.searchsorted(t_all, t_end, side="right"))
        for j in range(2):
            ax = axes[i, j]
            if many:
                med, p10, p90 = _band(res, n_t, j)
                ax.fill_between(t_all[:n_t], p10, p90, color="tab:orange", alpha=0.25, lw=0,
                                label=f"10-90 % of all {n_ic} initial conditions")
                ax.plot(t_all[:n_t], med, color="tab:red", lw=1.6, label="median", zorder=4)
            for c, k in enumerate(shown):
                t, q = _series(res, "q", int(k))
                m = t <= t_end
                q0 = res.q0[res.trace_rows[k]]
                label = (f"C{k + 1}: q0 = [{q0[0]:g}, {q0[1]:g}]" if not many
                         else (f"{len(shown)} of {n_ic} initial conditions (evenly spaced)" if c == 0 else None))
                ax.plot(t[m], q[m, j], color=cmap(c / max(len(shown) - 1, 1) * 0.9), lw=0.6 if many else 1.1,
                        alpha=0.6 if many else 1.0, label=label)
            t, q = _series(res, "q", 0)
            _, e = _series(res, "e", 0)
            m = t <= t_end
            ax.plot(t[m], (q - e)[m, j], color="k", ls="--", lw=1.2, label="desired $q_d$")
            ax.set_title(f"{res.controller}, joint {j + 1}", fontsize=9)
            ax.set_ylabel("q [rad]")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="lower right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    sampled = f"; {len(shown)} of {n_ic} shown, band 10-90 %" if many else ""
    fig.suptitle(f"Tracking from different initial positions, {scenario} (cf. Fig. 7{sampled})")
    _save(fig, folder, "fig7_initial_conditions.png", written)


def _sweep(results, colors, bounds, scenario, folder, threshold_deg, written):
    results = [r for r in results if (r.ic < 0).any()]
    if not results:
        return
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), sharey=True, constrained_layout=True)
    horizon = results[0].max_steps * results[0].dt
    for j, ax in enumerate(axes):
        for res in results:
            rows = np.flatnonzero(res.ic < 0)
            order = rows[np.argsort(res.sweep_e0[rows])]
            e0 = res.sweep_e0[order]
            st = res.metrics["settling_time_s"][order, j]
            fin = np.isfinite(st)
            c = colors[res.controller]
            ax.plot(e0[fin], st[fin], marker=_MARK[res.controller], ls="-", color=c, ms=5,
                    lw=1.2, mfc="none", label=res.controller)
            if (~fin).any():
                ax.plot(e0[~fin], np.full((~fin).sum(), horizon), "^", color=c,
                        ms=7 + 2 * sorted(colors).index(res.controller),
                        mfc="none")
            if res.controller in bounds:
                t1, t2 = bounds[res.controller]
                ax.axhline(t1[j] + t2[j], color=c, ls="--", lw=1.6,
                           label=f"{res.controller}: bound T1 + T2 (Eq. 14 + 41) = {t1[j]:.2f} + {t2[j]:.2f} s")
                ax.axhline(t1[j], color=c, ls=":", lw=1.2,
                           label=f"{res.controller}: sliding-phase bound T1 (Eq. 14) = {t1[j]:.2f} s")
        ax.axvline(np.radians(threshold_deg), color="0.5", lw=0.8)
        ax.text(np.radians(threshold_deg), 0.02, " settling band", transform=ax.get_xaxis_transform(),
                fontsize=7, color="0.4")
        ax.set_xscale("log")
        ax.set_xlabel("initial position error $e_0$ [rad] (both joints, zero rate error)")
        ax.set_title(f"joint {j + 1}")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel(f"settling time [s] (|e| < {threshold_deg:g} deg)")
    top = max(horizon, *(float(np.max(t1 + t2)) for t1, t2 in bounds.values())) if bounds else horizon
    axes[0].set_ylim(0, top * 1.08)
    axes[1].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"Settling time vs initial error, {scenario} (triangles: not settled within {horizon:g} s)")
    _save(fig, folder, "fig10_settling_vs_initial_error.png", written)


def _all_scenarios(by_scenario, colors, folder, written):
    """Tracking error of every policy on every scenario (first seed, first q0), symlog in degrees."""
    names = list(by_scenario)
    fig, axes = plt.subplots(len(names), 2, figsize=(11, 2.3 * len(names) + 0.9), sharex=False, squeeze=False,
                             constrained_layout=True)
    for i, scn in enumerate(names):
        for j in range(2):
            ax = axes[i, j]
            for res in by_scenario[scn]:
                t, e = _series(res, "e")
                ax.plot(t, np.degrees(e[:, j]), color=colors[res.controller], ls=_STYLE[res.controller],
                        lw=1.5 if _STYLE[res.controller] == ":" else 1.0, label=res.controller)
            ax.set_yscale("symlog", linthresh=0.1)
            ax.set_title(f"{scn}, joint {j + 1}", fontsize=9)
            ax.set_ylabel("e [deg]")
            ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 6), fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Tracking error on every scenario (symlog: linear within 0.1 deg)")
    _save(fig, folder, "fig11_errors_all_scenarios.png", written)


_TASKS: list = []


def _run_task(i: int) -> list[str]:
    fn, args = _TASKS[i]
    written: list[str] = []
    with plt.rc_context({"font.size": 9}):
        fn(*args, written)
    return written


def prepare(names: Sequence[str]) -> dict[str, str]:
    """Set the line style and marker of each policy (sorted by name) and return its color."""
    _STYLE.clear()
    _STYLE.update(_styles(names))
    _MARK.clear()
    _MARK.update(_markers(names))
    return _colors(names)


def draw(tasks: Sequence[tuple], jobs: int = 1) -> list[str]:
    """Run the drawing tasks ``(fn, args)`` (each ``fn(*args, written)``) and return the file names
    written (sorted). ``jobs`` > 1 draws them in that many forked processes through
    :func:`smc_gym.parallel.run_tasks` (a dead worker is an error, signals stop them; the files do not
    depend on ``jobs``)."""
    from .parallel import run_tasks

    _TASKS[:] = list(tasks)
    try:
        if jobs <= 1 or len(_TASKS) <= 1:
            parts = [_run_task(i) for i in range(len(_TASKS))]
        else:  # forked workers inherit _TASKS
            parts = run_tasks(_run_task, list(range(len(_TASKS))), jobs=min(jobs, len(_TASKS)), progress=False,
                              describe=lambda i: f"figure task {i}", desc="figures", start_method="fork")
    finally:
        _TASKS.clear()
    return sorted(name for part in parts for name in part)


#: the drawing functions, by what they draw (each takes its arguments, then the list of names written)
tracking = _tracking
errors = _errors
torques = _torques
estimates = _estimates
initial_conditions = _initial_conditions
settling_sweep = _sweep
all_scenarios = _all_scenarios
