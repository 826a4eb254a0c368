"""The leaderboard's figures (matplotlib, Agg backend): time series per joint, estimates, initial
conditions, a settling-time sweep, every scenario's errors.

:func:`draw` runs drawing tasks over :class:`~smc_gym.leaderboard.run.RunResult` lists and writes PNGs
under the file names (and paper citations in titles) given to it: :mod:`smc_gym.paper.figures` picks
which scenario each figure shows and names them after the paper's Figs. 1-9 (its ``FIGURE_CAPTIONS``).
The drawing functions:

=====================  ==================================================================================
function               content
=====================  ==================================================================================
:func:`tracking`       q and q_d per joint, enlarged inset of the first 2 s
:func:`errors`         e per joint, enlarged inset of the second half
:func:`torques`        applied torque per joint, inset of the first 0.3 s
:func:`estimates`      one figure per component of the policy state, for the policies with a state trace
                       (``policy.state_trace``: the SMCs' adaptive estimates v1..v3)
:func:`initial_conditions`  q per joint from each initial condition, one row per policy
                       (beyond MAX_LINES = 24: 24 evenly spaced ones, median, 10-90 % band)
:func:`settling_sweep` settling time vs initial error (log), with the fixed-time bound T1 + T2
:func:`all_scenarios`  tracking error of every policy on every scenario
=====================  ==================================================================================

Every time series is the first seed of the scenario's first initial condition. The bound T1 + T2 (and
T1) is drawn for the first named baseline (the paper's proposed controller) where it states a finite one.

Readability: a panel draws at most :data:`MAX_PANEL_LINES` policies (:func:`pick_lines`: the named
baselines set by :func:`prepare`, then the best by the scenario's mean RMSE), the others as one grey band
(their range at each instant; thin grey lines in the sweep); the y-axis fits the 0.1-99.9 % range of the
lines drawn (:func:`robust_ylim`; the axis label says so), so an outlier in the band does not set the scale;
legends sit outside the data; a run that terminated early ends in a cross. Each policy keeps one colour in
every figure (tab20, no colour repeated up to 20 policies).
"""
from __future__ import annotations

import textwrap
import warnings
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
    "pick_lines",
    "prepare",
    "robust_ylim",
    "sample_rows",
    "settling_sweep",
    "torques",
    "tracking",
]

DPI = 110
_STYLE: dict[str, str] = {}  #: policy -> line style, set by prepare()
_MARK: dict[str, str] = {}  #: policy -> marker, set by prepare()
_BASELINES: list[str] = []  #: policies always drawn (named baselines), set by prepare()
MAX_PANEL_LINES = 8  #: policies drawn as lines in one panel; the others form a grey band
Y_QUANTILES = (0.001, 0.999)  #: the y-axis fits this quantile range of the lines drawn
BAND_COLOR = "0.87"
_PNG_META = {"Software": None}


_LINESTYLES = ("-", "--", "-.", ":")
_MARKERS = ("o", "s", "D", "v", "P", "X")


def _colors(names: Sequence[str]) -> dict[str, str]:
    cmap = plt.get_cmap("tab10" if len(names) <= 10 else "tab20")
    return {n: matplotlib.colors.to_hex(cmap(i % cmap.N)) for i, n in enumerate(sorted(names))}


def _score(res) -> float:
    """The scenario's mean RMSE of both joints over the leaderboard rows (inf if not finite or not recorded)."""
    x = res.metrics.get("rmse_deg")
    x = x[res.leaderboard_rows] if x is not None else np.empty(0)
    v = float(np.mean(x)) if x.size else np.inf
    return v if np.isfinite(v) else np.inf


def pick_lines(results: Sequence, k: int = MAX_PANEL_LINES) -> tuple[list, list]:
    """(drawn, banded): the named baselines present (:func:`prepare`), then the best by mean RMSE up to
    ``k`` policies, in name order; the rest (name order) go into the grey band."""
    chosen = [r for b in _BASELINES for r in results if r.controller == b][:k]
    for r in sorted(results, key=lambda r: (_score(r), r.controller)):
        if len(chosen) >= k:
            break
        if r not in chosen:
            chosen.append(r)
    drawn = sorted(chosen, key=lambda r: r.controller)
    return drawn, [r for r in results if r not in chosen]


def robust_ylim(curves, q=Y_QUANTILES, pad: float = 0.08) -> tuple[float, float]:
    """y-limits over the ``q`` quantile range of the values of ``curves`` (arrays), padded."""
    v = np.concatenate([np.ravel(c)[np.isfinite(np.ravel(c))] for c in curves] or [np.zeros(1)])
    if v.size == 0:
        return -1.0, 1.0
    lo, hi = np.quantile(v, q)
    span = max(hi - lo, 1e-9)
    return float(lo - pad * span), float(hi + pad * span)


def _band_of(curves, n: int):
    """(min, max) over curves (t aligned from 0, possibly shorter) at each of ``n`` samples (nan where none)."""
    stack = np.full((len(curves), n), np.nan)
    for i, y in enumerate(curves):
        stack[i, :min(n, len(y))] = y[:n]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-nan columns: nan, as wanted
        return np.nanmin(stack, axis=0), np.nanmax(stack, axis=0)


def _band_label(banded) -> str:
    return "\n".join(textwrap.wrap(f"range of the other {len(banded)}: " + ", ".join(r.controller for r in banded), 34))


def _terminated(res, row: int = 0) -> bool:
    return int(res.trace["n_steps"][row]) < res.max_steps


def _end_marker(ax, t, y, color) -> None:
    """A cross at the last point of a run that ended early."""
    ax.plot([t[-1]], [y[-1]], marker="X", ms=8, color=color, mec="k", mew=0.6, ls="none", zorder=5)


def _legend_outside(fig, axes, extra=()) -> None:
    """One legend for the figure, right of the panels (handles gathered from every panel, first label wins)."""
    seen: dict = {}
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if not lab.startswith("_"):
                seen.setdefault(lab, h)
    for h, lab in extra:
        seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="outside right center", fontsize=8)


def _terminated_handle():
    from matplotlib.lines import Line2D
    return Line2D([], [], marker="X", ms=8, color="0.3", mec="k", mew=0.6, ls="none"), "run ended early (terminated)"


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
    """Two stacked panels (joints); ``get(res) -> (t, y (T, 2))``; ``inset(joint, curves) -> (xlim, ylim)``.
    At most :data:`MAX_PANEL_LINES` policies as lines (:func:`pick_lines`), the rest as a grey band; the
    y-axis fits the lines drawn (:func:`robust_ylim`)."""
    drawn, banded = pick_lines(results)
    fig, axes = plt.subplots(2, 1, figsize=(10.5, 8), sharex=True, constrained_layout=True)
    for j, ax in enumerate(axes):
        curves = []
        if reference is not None:
            t, y = reference
            ax.plot(t, y[:, j], color="k", ls="--", lw=1.2, label="desired $q_d$", zorder=3)
        if banded:
            series = [get(r) for r in banded]
            longest = max(series, key=lambda ty: len(ty[0]))[0]
            lo, hi = _band_of([y[:, j] for _, y in series], len(longest))
            ax.fill_between(longest, lo, hi, color=BAND_COLOR, lw=0, zorder=1, label=_band_label(banded))
        for res in drawn:
            t, y = get(res)
            curves.append((t, y[:, j]))
            ax.plot(t, y[:, j], color=colors[res.controller], ls=_STYLE[res.controller],
                    lw=1.5 if _STYLE[res.controller] == ":" else 1.1,
                    label=res.controller, zorder=2)
            if _terminated(res):
                _end_marker(ax, t, y[:, j], colors[res.controller])
        ax.set_ylim(*robust_ylim([y for _, y in curves] + ([reference[1][:, j]] if reference is not None else [])))
        clip = f" (axis: 0.1-99.9 % of the {len(drawn)} lines)" if banded else ""
        ax.set_ylabel(f"joint {j + 1}: {ylabel}{clip}")
        ax.grid(alpha=0.3)
        if inset is not None:
            lo, hi = ax.get_ylim()
            ax.set_ylim(lo, hi + 0.9 * (hi - lo))  # free the upper part of the panel for the inset
            xlim, ylim = inset(j, curves)
            axins = _inset(ax, xlim, ylim)
            if reference is not None:
                t, y = reference
                axins.plot(t, y[:, j], color="k", ls="--", lw=1.0)
            for res, (t, y) in zip(drawn, curves, strict=True):
                m = (t >= xlim[0] - 1e-9) & (t <= xlim[1] + 1e-9)
                axins.plot(t[m], y[m], color=colors[res.controller], ls=_STYLE[res.controller], lw=1.0)
    _legend_outside(fig, axes, [_terminated_handle()] if any(_terminated(r) for r in drawn) else [])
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


def _tracking(results, colors, scenario, folder, name, title, written):
    ref_res = results[0]
    t, q = _series(ref_res, "q")
    _, e = _series(ref_res, "e")
    horizon = ref_res.max_steps * ref_res.dt
    t_zoom = min(2.0, horizon)
    fig = _per_joint_figure(results, colors, title, "q [rad]",
                            lambda r: _series(r, "q"), _start_inset(t_zoom), reference=(t, q - e))
    _save(fig, folder, name, written)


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


def _estimates(results, colors, scenario, folder, figures, written):
    """One figure per state component k of the policies with a state trace, ``figures[k]`` = (file
    name, title) (the SMC's v_hat: k = 0, 1, 2)."""
    with_v, rest = pick_lines([r for r in results if r.trace.get("v") is not None])
    if not with_v:
        return
    for k, (name, title) in enumerate(figures):
        fig, axes = plt.subplots(2, 1, figsize=(10.5, 6), sharex=True, constrained_layout=True)
        for j, ax in enumerate(axes):
            for res in with_v:
                n = int(res.trace["n_steps"][0])
                t, v = res.trace["t"][:n], res.trace["v"][0, :n, k, j]
                ax.plot(t, v, color=colors[res.controller], ls=_STYLE[res.controller], lw=1.3, label=res.controller)
                if _terminated(res):
                    _end_marker(ax, t, v, colors[res.controller])
            ax.set_ylabel(f"joint {j + 1}: $\\hat v_{k + 1}$")
            ax.grid(alpha=0.3)
        _legend_outside(fig, axes, [_terminated_handle()] if any(_terminated(r) for r in with_v) else [])
        if rest:
            axes[0].set_title(f"{len(with_v)} policies drawn; not drawn: {', '.join(r.controller for r in rest)}",
                              fontsize=8)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(title)
        _save(fig, folder, name, written)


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


def _initial_conditions(results, colors, scenario, folder, name, cite, written):
    """Fig. 7: q per joint from each initial condition; beyond :data:`MAX_LINES` initial conditions, a
    deterministic sample of that many lines over the median and the 10-90 % band of all of them."""
    results, rest = pick_lines([r for r in results if len(r.trace_rows) > 1])
    if not results:
        return
    horizon = results[0].max_steps * results[0].dt
    t_end = min(4.0, horizon)
    n_ic = len(results[0].trace_rows)
    shown = sample_rows(n_ic)
    many = len(shown) < n_ic
    cmap = plt.get_cmap("viridis")
    fig, axes = plt.subplots(len(results), 2, figsize=(12.5, 2.0 * len(results) + 1.0), sharex=True,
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
                color = cmap(c / max(len(shown) - 1, 1) * 0.9)
                ax.plot(t[m], q[m, j], color=color, lw=0.6 if many else 1.1, alpha=0.6 if many else 1.0, label=label)
                if _terminated(res, int(k)) and t[-1] <= t_end:
                    _end_marker(ax, t, q[:, j], color)
            t, q = _series(res, "q", 0)
            _, e = _series(res, "e", 0)
            m = t <= t_end
            ax.plot(t[m], (q - e)[m, j], color="k", ls="--", lw=1.2, label="desired $q_d$")
            ax.set_title(f"{res.controller}, joint {j + 1}", fontsize=9)
            ax.set_ylabel("q [rad]")
            ax.grid(alpha=0.3)
    _legend_outside(fig, axes[:1], [_terminated_handle()] if any(
        _terminated(r, int(k)) for r in results for k in shown) else [])
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    sampled = f"; {len(shown)} of {n_ic} shown, band 10-90 %" if many else ""
    left_out = f"\n{len(results)} policies shown; not shown: {', '.join(r.controller for r in rest)}" if rest else ""
    fig.suptitle(f"Tracking from different initial positions, {scenario} ({cite}{sampled}){left_out}")
    _save(fig, folder, name, written)


def _sweep(results, colors, bounds, scenario, folder, threshold_deg, name, written):
    results, rest = pick_lines([r for r in results if (r.ic < 0).any()])
    if not results:
        return
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 5.6), sharey=True, constrained_layout=True)
    horizon = results[0].max_steps * results[0].dt
    for j, ax in enumerate(axes):
        for c, res in enumerate(rest):
            rows = np.flatnonzero(res.ic < 0)
            order = rows[np.argsort(res.sweep_e0[rows])]
            st = res.metrics["settling_time_s"][order, j]
            fin = np.isfinite(st)
            ax.plot(res.sweep_e0[order][fin], st[fin], color=BAND_COLOR, lw=0.8, zorder=1,
                    label=_band_label(rest).replace("range of the", "the") if c == 0 else None)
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
                        ms=6 + 2 * results.index(res), mfc="none")  # nested triangles where several coincide
            if res.controller in bounds and res.controller in _BASELINES[:1]:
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
    drawn_bounds = [bounds[r.controller] for r in results if r.controller in bounds and r.controller in _BASELINES[:1]]
    top = max(horizon, *(float(np.max(t1 + t2)) for t1, t2 in drawn_bounds)) if drawn_bounds else horizon
    axes[0].set_ylim(0, top * 1.08)
    _legend_outside(fig, axes)
    fig.suptitle(f"Settling time vs initial error, {scenario} (triangles: not settled within {horizon:g} s)")
    _save(fig, folder, name, written)


def _all_scenarios(by_scenario, colors, folder, name, written):
    """Tracking error of every policy on every scenario (first seed, first q0), symlog in degrees."""
    names = list(by_scenario)
    fig, axes = plt.subplots(len(names), 2, figsize=(13, 2.3 * len(names) + 0.9), sharex=False, squeeze=False,
                             constrained_layout=True)
    any_term = False
    for i, scn in enumerate(names):
        drawn, banded = pick_lines(by_scenario[scn])
        for j in range(2):
            ax = axes[i, j]
            if banded:
                series = [_series(r, "e") for r in banded]
                longest = max(series, key=lambda ty: len(ty[0]))[0]
                lo, hi = _band_of([np.degrees(y[:, j]) for _, y in series], len(longest))
                ax.fill_between(longest, lo, hi, color=BAND_COLOR, lw=0, zorder=1,
                                label=f"range of the policies not drawn ({len(banded)} per scenario)")
            curves = []
            for res in drawn:
                t, e = _series(res, "e")
                y = np.degrees(e[:, j])
                curves.append(y)
                ax.plot(t, y, color=colors[res.controller], ls=_STYLE[res.controller],
                        lw=1.5 if _STYLE[res.controller] == ":" else 1.0, label=res.controller, zorder=2)
                if _terminated(res):
                    any_term = True
                    _end_marker(ax, t, y, colors[res.controller])
            ax.set_yscale("symlog", linthresh=0.1)
            ax.set_ylim(*robust_ylim(curves))
            ax.set_title(f"{scn}, joint {j + 1} (best {len(drawn)} and baselines drawn)" if banded
                         else f"{scn}, joint {j + 1}", fontsize=9)
            ax.set_ylabel("e [deg]")
            ax.grid(alpha=0.3)
    _legend_outside(fig, axes, [_terminated_handle()] if any_term else [])
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Tracking error on every scenario (symlog: linear within 0.1 deg; y-axis: 0.1-99.9 % of the lines "
                 "drawn)")
    _save(fig, folder, name, written)


_TASKS: list = []


def _run_task(i: int) -> list[str]:
    fn, args = _TASKS[i]
    written: list[str] = []
    with plt.rc_context({"font.size": 9}):
        fn(*args, written)
    return written


def prepare(names: Sequence[str], baselines: Sequence[str] = ()) -> dict[str, str]:
    """Set the line style and marker of each policy (sorted by name) and the named baselines that every
    panel draws (:func:`pick_lines`); return each policy's color."""
    _BASELINES[:] = [b for b in baselines if b in names]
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
