"""Report writers: the plain CSVs, provenance.json, and the Markdown tables, generated from the metric registry.

* CSVs are plain: one header line, no comment lines, cells written with the csv module (quoting), so
  pandas, polars, DuckDB or a spreadsheet read them with default settings. Floats as ``%.8g``.
* The provenance (command as given, seeds, config sha256, versions, platform) goes to provenance.json
  and into the Markdown reports. No generated text carries a path of the machine: arguments under the
  current folder are written relative to it, under the home folder as ``~/...``.
* Names and descriptions are escaped once for Markdown (``|``, backticks, newlines) and HTML (``<``, ``>``,
  ``&``); CSV cells that a spreadsheet would run as a formula are neutralized (:func:`csv_cell`).
* A cell over a single run shows the value alone (no ``± 0``); over several, mean ± sample std.
"""
from __future__ import annotations

import csv
import io
import json
import math
import platform
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import metrics as _metrics
from ..metrics import Metric
from ..provenance import portable_command, protocol_record, versions
from . import stats as _stats
from .plan import Plan
from .splits import SPLIT_NAMES
from .summary import BOOTSTRAP_RESAMPLES, IQM_MIN_SEEDS, SCORE, Summary
HELDOUT_TEST = SPLIT_NAMES[0]  #: "test": the held-out split each track ranks first

__all__ = [
    "OVER_MARK",
    "RANKING_HEADER",
    "SWEEP_COLUMNS",
    "TUNED_ON",
    "TUNED_SUMMARY",
    "UNRANKED_NOTE",
    "TrackEntry",
    "arm_text",
    "cell",
    "csv_cell",
    "csv_text",
    "fmt",
    "leaderboard_md",
    "md_escape",
    "md_table",
    "pair",
    "portable_command",
    "print_summary",
    "provenance",
    "provenance_json",
    "provenance_lines",
    "ranked_results",
    "read_results",
    "results_columns",
    "results_csv",
    "scenario_tables",
    "score_cell",
    "sweep_csv",
    "track_entries",
    "track_sections",
    "track_table",
    "tuned_section",
    "tuned_summary",
    "unranked_names",
    "window_cells",
    "window_headers",
    "window_metrics",
]

VERSION_PACKAGES = ("smc-gym", "numpy", "gymnasium", "PyYAML", "matplotlib", "stable-baselines3", "torch")
CSV_FLOAT = "{:.8g}"


def results_columns() -> tuple[str, ...]:
    """results.csv's header: keys, every registered metric, then the run's facts."""
    return ("scenario", "controller", "seed", "joint", *[m.column for m in _metrics.METRICS],
            "ic", "q0_1_rad", "q0_2_rad", "steps", "terminated", "episode_return", "note", "train_seed", "track",
            *EPISODE_COLUMNS)


#: results.csv's columns naming a held-out split's episode (smc_gym.leaderboard.splits); '' on other rows
EPISODE_COLUMNS = ("ref_seed", "start", "family")



SWEEP_COLUMNS = ("scenario", "controller", "seed", "joint", "e0_rad", "settling_time_s", "rmse_deg", "steps", "note")


# --- cells -------------------------------------------------------------------------------------------
def fmt(x: float | None, spec: str = "{:.4f}") -> str:
    """``spec.format(x)``; 'nan', 'inf', '-inf' for non-finite values."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "nan"
    x = float(x)
    if math.isnan(x):
        return "nan"
    if not math.isfinite(x):
        return "inf" if x > 0 else "-inf"
    return spec.format(x)


def cell(mean: float, std: float, n: int, spec: str = "{:.4f}", n_inf: int = 0, inf_text: str = "") -> str:
    """A table cell over ``n`` runs: the value alone for one run, else 'mean ± std'; with ``inf_text``,
    runs with a non-finite value are counted ('n.s. (k/n)')."""
    if n_inf and inf_text:
        return f"{inf_text} ({int(n_inf)}/{n})"
    if n <= 1:
        return fmt(mean, spec)
    if math.isfinite(std) and math.isfinite(mean) and std <= 1e-9 * abs(mean):
        std = 0.0  # rounding noise of identical runs
    return f"{fmt(mean, spec)} ± {fmt(std, spec)}"


def pair(v, spec: str = "{:.4f}") -> str:
    """'j1/j2' of a (2,) array."""
    return f"{fmt(float(v[0]), spec)}/{fmt(float(v[1]), spec)}"


def md_escape(text: Any) -> str:
    """Text safe inside a Markdown table cell and HTML, as literal text: & < > escaped as HTML entities,
    \\, | and backticks backslash-escaped, newlines as spaces. Apply once (the tables of :func:`md_table` with
    ``escape=False`` take cells already escaped)."""
    s = str(text).replace("\\", "\\\\").replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    s = " ".join(s.replace("\r", "\n").split("\n")) if ("\n" in s or "\r" in s) else s
    return s.replace("|", "\\|").replace("`", "\\`")


_BARE_PIPE = re.compile(r"(?<!\\)\|")  #: a | not already escaped


def md_table(header: Sequence[str], rows: Sequence[Sequence[str]], align: str | None = None, escape: bool = True) -> list[str]:
    """A Markdown table; cells escaped with :func:`md_escape` (``escape=False``: cells are trusted text or
    already escaped, where only a ``|`` not escaped yet is escaped, so that no cell is escaped twice)."""
    align = align or "l" + "r" * (len(header) - 1)
    sep = ["---:" if a == "r" else "---" for a in align]
    esc = md_escape if escape else (lambda x: _BARE_PIPE.sub(r"\\|", str(x)))
    out = ["| " + " | ".join(map(esc, header)) + " |", "| " + " | ".join(sep) + " |"]
    out += ["| " + " | ".join(map(esc, r)) + " |" for r in rows]
    return out


#: a number as the CSV cells write it (``%.8g``, integers, inf, nan): never neutralized
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?inf|nan")
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def csv_cell(value: Any) -> Any:
    """A cell a spreadsheet shows as text: a string starting with = + - @ TAB or CR (a formula, e.g.
    ``=HYPERLINK(...)``) gets a leading ``'`` (the OWASP CSV-injection rule); numbers, negative ones
    included, and every other value are kept as they are."""
    if isinstance(value, str) and value.startswith(_FORMULA_START) and not _NUMBER.fullmatch(value):
        return "'" + value
    return value


def csv_text(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A plain CSV: one header line, then the rows (csv module quoting, '\\n' line ends), every cell
    through :func:`csv_cell`."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([csv_cell(h) for h in header])
    w.writerows([csv_cell(c) for c in r] for r in rows)
    return buf.getvalue()


# --- CSVs -------------------------------------------------------------------------------------------
def _f(x) -> str:
    return fmt(float(x), CSV_FLOAT)


def results_csv(plan: Plan, results: Sequence, track_results: dict[str, Sequence] | None = None,
                split_results: Sequence = ()) -> str:
    """The long table: one row per (track, scenario, controller, seed, joint), sorted. ``track`` is '' for
    the runs under each scenario's own tau_max, else the effort track whose limit the run had
    (``track_results``: track name -> its results). ``split_results``: the held-out splits' results
    (scenario = each row's split, :data:`EPISODE_COLUMNS` set)."""
    rows = []
    runs = [("", res) for res in [*results, *split_results]] + [(t, res) for t, rs in (track_results or {}).items()
                                                              for res in rs]
    for track, res in runs:
        per_row = getattr(res, "train_seed", None)
        returns = getattr(res, "episode_return", None)
        eps = getattr(res, "episodes", None)
        for i in res.leaderboard_rows:
            episode = ["", "", ""] if eps is None else [int(eps["ref_seed"][i]), int(eps["start"][i]), str(eps["family"][i])]
            scenario = res.scenario if eps is None else str(eps["split"][i])  # a held-out row: its split's name
            train_seed = int(per_row[i]) if per_row is not None else plan.train_seeds.get(res.controller, "")
            for j in range(2):
                rows.append([scenario, res.controller, int(res.seeds[i]), j + 1,
                             *[_f(res.metrics[m.column][i, j]) for m in _metrics.METRICS],
                             int(res.ic[i]), _f(res.q0[i, 0]), _f(res.q0[i, 1]), int(res.n_steps[i]),
                             int(bool(res.failure[i])), "" if returns is None else _f(returns[i]), res.failure[i],
                             train_seed, track, *episode])
    rows.sort(key=lambda r: (r[-4], r[0], r[1], -1 if r[-5] == "" else r[-5], r[2], r[3]))
    return csv_text(results_columns(), rows)


def sweep_csv(plan: Plan, results: Sequence) -> str:
    """The settling sweep's rows: one per (scenario, controller, e0, joint)."""
    rows = []
    for res in results:
        for i in res.sweep_rows:
            for j in range(2):
                rows.append([res.scenario, res.controller, int(res.seeds[i]), j + 1, _f(res.sweep_e0[i]),
                             _f(res.metrics["settling_time_s"][i, j]), _f(res.metrics["rmse_deg"][i, j]),
                             int(res.n_steps[i]), res.failure[i]])
    rows.sort(key=lambda r: (r[0], r[1], float(r[4]), r[3]))
    return csv_text(SWEEP_COLUMNS, rows)


# --- provenance -------------------------------------------------------------------------------------
def provenance(plan: Plan, command: str) -> dict[str, Any]:
    """The run's provenance as plain data (provenance.json)."""
    return {
        "command": command,
        "seeds": {"per_initial_condition": dict(plan.seeds), "base": plan.seed_base,
                  "rule": "row i of a batch gets seed base + i"},
        "config_sha256": plan.config_hash,
        "versions": versions(VERSION_PACKAGES),
        "platform": {"system": platform.system(), "machine": platform.machine(),
                     "python_implementation": platform.python_implementation()},
        "skipped": [name for name, _ in plan.skipped],
        "protocol": protocol_record(),  # the train / validation / test splits (configs/protocol.yaml)
    }


def provenance_json(prov: dict) -> str:
    return json.dumps(prov, indent=2, sort_keys=True) + "\n"


def provenance_lines(prov: dict) -> list[str]:
    """The provenance as Markdown list items."""
    seeds = prov["seeds"]
    per = ", ".join(f"{md_escape(k)} {v}" for k, v in seeds["per_initial_condition"].items())
    lines = [f"command: `{prov['command'].replace('`', '')}`",
             f"seeds per initial condition: {per}; row i of a batch gets seed {seeds['base']} + i",
             f"config sha256: {prov['config_sha256']} (scenarios, controller configs, evaluator settings)",
             "versions: " + ", ".join(f"{k} {v}" for k, v in prov["versions"].items()),
             "platform: " + ", ".join(str(v) for v in prov["platform"].values())]
    if prov["skipped"]:
        lines.append("skipped (files missing, see the notice on stderr): " + ", ".join(map(md_escape, prov["skipped"])))
    return [f"- {x}" for x in lines]


# --- Markdown ---------------------------------------------------------------------------------------
def _unit(m: Metric) -> str:
    return m.unit.replace("^2 ", "²").replace("^2", "²")


def _metric_cells(s: Summary, m: Metric) -> list[str]:
    return [cell(s.mean[m.column][j], s.std[m.column][j], s.n, m.fmt, s.n_inf[m.column][j], m.inf_text) for j in range(2)]


def score_cell(s: Summary, spec: str = "{:.4f}") -> str:
    """The ranking metric's cell: 'mean ± std' over runs; for an agent over several training seeds,
    'mean [lo, hi] (range of 3 seeds)' or, from 5 seeds on, 'mean [lo, hi] (95% bootstrap interval, n = 5
    seeds, IQM x)' (:func:`smc_gym.leaderboard.stats.interval`)."""
    if len(s.train_seeds) <= 1:
        return cell(s.score, s.score_std, s.n, spec)
    label = s.score_ci_label or f"range of {len(s.train_seeds)} seeds"
    text = f"{fmt(s.score, spec)} [{fmt(s.score_ci[0], spec)}, {fmt(s.score_ci[1], spec)}] ({label}"
    return text + (f", IQM {fmt(s.score_iqm, spec)})" if math.isfinite(s.score_iqm) else ")")


SEEDS_NOTE = ("An agent trained from several seeds is one entry: its score is the mean over its training seeds of "
              "each seed's mean RMSE. Below {iqm} training seeds, [lo, hi] is the range (the lowest and highest "
              "seed's score), labelled 'range of n seeds', and no confidence level is claimed; from {iqm} seeds on, "
              "a 95% percentile bootstrap interval stratified by training seed (seeds and each seed's runs "
              "resampled, {n:,} resamples, numpy default_rng(0); smc_gym.leaderboard.stats), labelled with its n, "
              "with the interquartile mean (IQM) over seeds. Its other cells pool the runs of all its seeds.")


def window_metrics() -> list[Metric]:
    """The transient and steady-state metrics of the registry (table "window"), in :data:`~smc_gym.metrics.WINDOWS`
    order."""
    return [m for m in _metrics.METRICS if m.table == "window"]


def window_headers(prefix: str = "") -> list[str]:
    """Column headers of :func:`window_cells`: '<prefix>mean RMSE first 1 s [deg]', '... after 1 s [deg]'."""
    return [f"{prefix}mean {m.label} [{_unit(m)}]" for m in window_metrics()]


def window_cells(s: Summary | None) -> list[str]:
    """The transient and steady-state values of a summary: mean over runs and both joints ('-' if it did not run)."""
    ms = window_metrics()
    if s is None:
        return ["-"] * len(ms)
    return [fmt(float(np.mean(s.mean[m.column])), m.fmt) if m.column in s.mean else "-" for m in ms]


RANKING_HEADER = "mean RMSE, whole episode (ranking) [deg]"  #: the ranked tables' score column


def unranked_names(plan: Plan) -> set[str]:
    """The plan's scenarios that no table, aggregate or figure ranks on (``evaluation.ranked: false``: a setting
    fitted to a paper's numbers, reported in the paper check only)."""
    return {sc.name for sc in plan.scenarios if not getattr(getattr(sc, "evaluation", None), "ranked", True)}


def ranked_results(text: str, plan: Plan) -> str:
    """results.csv's text without the rows of :func:`unranked_names` (what the aggregate and the statistics'
    figures read); the text itself when every scenario is ranked."""
    drop = unranked_names(plan)
    if not drop:
        return text
    header, *rows = list(csv.reader(io.StringIO(text)))
    col = header.index("scenario")
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([header, *(r for r in rows if r[col] not in drop)])
    return buf.getvalue()


UNRANKED_NOTE = ("Not ranked: a setting fitted to the paper's numbers (`evaluation: ranked: false` in its scenario "
                 "file), so a rank here would score the fit, not the controllers; no table, aggregate or figure "
                 "of this leaderboard ranks on it, and paper_check.md reports it. Its runs are in results.csv; "
                 "below in alphabetical order.")


def scenario_tables(summaries: Sequence[Summary], ranked: bool = True) -> list[str]:
    """The ranked table (the registry's "main" metrics) and the table of the "further" metrics; ``ranked``
    False: the same tables by controller name, without a rank column (:data:`UNRANKED_NOTE`)."""
    main = [m for m in _metrics.METRICS if m.table == "main"]
    further = [m for m in _metrics.METRICS if m.table in ("further", "window")]
    score = _metrics.metric(SCORE)
    if not ranked:
        summaries = sorted(summaries, key=lambda s: s.controller)
    head = [*(["rank"] if ranked else []), "controller", "mean RMSE, whole episode [deg]" if not ranked else RANKING_HEADER,
            *window_headers(), *[f"{m.label} j{j} [{_unit(m)}]" for m in main for j in (1, 2)], "note"]
    rows = [[*([str(r)] if ranked else []), md_escape(s.controller), score_cell(s, score.fmt), *window_cells(s),
             *[c for m in main for c in _metric_cells(s, m)], md_escape(s.note)] for r, s in enumerate(summaries, 1)]
    out = md_table(head, rows, ("rl" if ranked else "l") + "r" * (len(head) - 3 + (not ranked)) + "l", escape=False)
    head2 = ["controller", *[f"{m.label} j{j} [{_unit(m)}]" for m in further for j in (1, 2)]]
    rows2 = [[md_escape(s.controller), *[c for m in further for c in _metric_cells(s, m)]] for s in summaries]
    n = summaries[0].runs_per_seed if summaries else 0
    spread = "the value of the single run" if n == 1 else "mean ± std over the same runs"
    note = ([SEEDS_NOTE.format(n=BOOTSTRAP_RESAMPLES, iqm=IQM_MIN_SEEDS), ""]
            if any(len(s.train_seeds) > 1 for s in summaries) else [])
    caption = (f"Ranked by the column '{RANKING_HEADER}'; beside it the same RMSE over the "
               f"transient ({_metrics.WINDOWS[0][1]}) and the steady state ({_metrics.WINDOWS[1][1]}), mean over "
               "runs and both joints." if ranked else UNRANKED_NOTE)
    return [*out, "", caption, "", *note, f"Further metrics (same order; {spread}):", "",
            *md_table(head2, rows2, escape=False)]


TUNED_SUFFIX = "-tuned"
TUNED_ON = "light-arm"  #: the scenario every shipped ``<name>-tuned`` was tuned on (configs/controllers/*-tuned.yaml)
TUNED_SUMMARY = "Measured in the tuned tables of leaderboard.md:"  #: the generated summary starts so (readme.py)


def _and(items: Sequence[str]) -> str:
    """'a', 'a and b', 'a, b and c'."""
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} and {items[-1]}"


def _base(tuned: str) -> str:
    """'pid' of 'pid-tuned'."""
    return tuned[: -len(TUNED_SUFFIX)]


def _chat(s: Summary) -> float:
    return float(np.mean(s.mean["chattering_Nm"])) if "chattering_Nm" in s.mean else math.nan


def _over_base(t: Summary, b: Summary) -> bool:
    """The tuned summary ``t`` above its base ``b``'s peak torque or chattering (the tuning's budget)."""
    return bool(t.peak_torque > b.peak_torque * (1 + 1e-9) or _chat(t) > _chat(b) * (1 + 1e-9))


def _same_figures(t: Summary, b: Summary) -> bool:
    return t.score == b.score and t.peak_torque == b.peak_torque and _chat(t) == _chat(b)


def tuned_summary(plan: Plan, ranked: dict[str, list[Summary]]) -> str:
    """The "Tuned at equal effort" verdict, every figure read from ``ranked``: on :data:`TUNED_ON`, each tuned
    controller's RMSE and peak torque beside its base's and whether it stays within its base's peak torque and
    chattering there; which tuned ones give their base's figures everywhere; on which scenarios the tuned
    controllers' order is the one on TUNED_ON; how many (scenario, controller) pairs leave the base's effort
    elsewhere. '' when TUNED_ON or the tuned controllers did not run."""
    names = [sc.name for sc in plan.scenarios if sc.name not in unranked_names(plan)]
    by = {sc: {s.controller: s for s in ranked.get(sc, [])} for sc in names}
    home = by.get(TUNED_ON, {})
    pairs = [(t, _base(t)) for t in sorted(home) if t.endswith(TUNED_SUFFIX) and _base(t) in home]
    if not pairs:
        return ""
    order = [s.controller for s in ranked[TUNED_ON] if s.controller in dict(pairs)]
    over = [t for t, b in pairs if _over_base(home[t], home[b])]
    parts = [f"{t} {fmt(home[t].score)} deg ({b} {fmt(home[b].score)}; peak {fmt(home[t].peak_torque, '{:.1f}')} vs "
             f"{fmt(home[b].peak_torque, '{:.1f}')} N m)" for t in order for b in [_base(t)]]
    text = (f"{TUNED_SUMMARY} on {TUNED_ON}, where each was tuned, {len(pairs) - len(over)} of {len(pairs)} tuned "
            "controllers stay within their base's peak torque and chattering there"
            + (f" ({', '.join(over)} do not)" if over else "") + f"; ranked there: {', '.join(parts)}.")
    same = [t for t, b in pairs if all(_same_figures(by[sc][t], by[sc][b]) for sc in names if {t, b} <= set(by[sc]))]
    if same:
        text += (f" {', '.join(same)} give{'s' if len(same) == 1 else ''} {'its' if len(same) == 1 else 'their'} "
                 "base's figures on every scenario (the tuning kept the starting gains).")
    kept, changed = [], []
    for sc in names:
        if sc == TUNED_ON:
            continue
        here = [s.controller for s in ranked.get(sc, []) if s.controller in order]
        if len(here) == len(order):
            (kept if here == order else changed).append(sc if here == order else f"{sc} ({', '.join(here)})")
    if kept or changed:
        text += (f" The tuned controllers' order on {TUNED_ON} is the same on "
                 + (_and(kept) if kept else "no other scenario")
                 + (f"; it differs on {'; '.join(changed)}" if changed else "") + ".")
    outside = [(sc, t) for sc in names if sc != TUNED_ON for t, b in pairs if t in by[sc] and b in by[sc]]
    left = [(sc, t) for sc, t in outside if _over_base(by[sc][t], by[sc][_base(t)])]
    if outside:
        text += (f" Elsewhere {len(left)} of {len(outside)} (scenario, tuned controller) pairs exceed their base's "
                 "peak torque or chattering on that scenario")
        if left:
            sc, t = max(left, key=lambda p: (by[p[0]][p[1]].peak_torque / by[p[0]][_base(p[1])].peak_torque, p))
            b = _base(t)
            text += (f" (the largest peak ratio: {t} on {sc}, {fmt(by[sc][t].peak_torque, '{:.1f}')} N m against "
                     f"{b}'s {fmt(by[sc][b].peak_torque, '{:.1f}')})")
        text += "."
    return text


def _effort(s: Summary | None) -> list[str]:
    if s is None:
        return ["-"] * (3 + len(window_metrics()))
    chat = _metrics.metric("chattering_Nm")
    return [cell(s.score, s.score_std, s.n, _metrics.metric(SCORE).fmt), *window_cells(s), fmt(s.peak_torque, "{:.1f}"),
            fmt(float(s.mean[chat.column].mean()), chat.fmt)]


def tuned_section(plan: Plan, ranked: dict[str, list[Summary]]) -> list[str]:
    """"Tuned at equal effort": per scenario, each ``<name>-tuned`` policy beside ``<name>`` (mean RMSE, peak
    |tau|, chattering) and the ranking of the tuned ones; [] when no ``-tuned`` policy ran."""
    tuned = sorted({s.controller for ss in ranked.values() for s in ss if s.controller.endswith(TUNED_SUFFIX)})
    if not tuned:
        return []
    lines = ["## Tuned at equal effort", "",
             "Each `<name>-tuned` controller is `<name>` with its gains tuned by `python -m smc_gym.tune` on light-arm "
             "within its own starting config's effort budget on light-arm: peak |torque| and chattering no higher than "
             "those of `<name>` there (see the header of configs/controllers/<name>-tuned.yaml). On other scenarios "
             "a tuned controller may exceed that budget: the peak torque is shown so that a reader sees it. Mean RMSE "
             "as in the tables above (the tuned ones ranked by the whole episode's, beside its first 1 s and "
             "after 1 s); peak |tau| = max over runs, joints and steps [N m]; chattering = mean over runs "
             "and joints of the torque's total variation [N m].", ""]
    summary = tuned_summary(plan, ranked)
    lines += [summary, ""] if summary else []
    for sc in plan.scenarios:
        ss = ranked.get(sc.name, []) if sc.name not in unranked_names(plan) else []
        here = [s for s in ss if s.controller in tuned]
        if not here:
            continue
        by_name = {s.controller: s for s in ss}
        rows = [[md_escape(s.controller[: -len(TUNED_SUFFIX)]), *_effort(by_name.get(s.controller[: -len(TUNED_SUFFIX)])),
                 *_effort(s)] for s in sorted(here, key=lambda s: s.controller)]
        head = ["controller", *[f"{who}: {h}" for who in ("default", "tuned") for h in
                                ("mean RMSE, whole episode [deg]", *window_headers(), "peak abs tau [N m]",
                                 "chattering [N m]")]]
        lines += [f"### {md_escape(sc.name)}", "", *md_table(head, rows, escape=False), "",
                  "Ranking of the tuned controllers:", "",
                  *md_table(["rank", "controller", RANKING_HEADER, *window_headers(), "peak abs tau [N m]",
                             "chattering [N m]"],
                            [[str(r), md_escape(s.controller), *_effort(s)] for r, s in enumerate(here, 1)],
                            "rl" + "r" * (3 + len(window_metrics())), escape=False), ""]
    return lines


def _runs_line(plan: Plan, sc, n: int) -> str:
    ics = sc.evaluation.initial_conditions or (sc.q0,)
    seeds = plan.seeds[sc.name]
    q0s = ", ".join(f"q0 = [{a:g}, {b:g}]" for a, b in ics)
    what = (f"{seeds} seed{'s' if seeds > 1 else ''} x {len(ics)} initial condition{'s' if len(ics) > 1 else ''}: {q0s} rad")
    agent_seeds = getattr(plan, "agent_seeds", None)
    agents = f" (per training seed for {', '.join(map(md_escape, sorted(agent_seeds)))})" if agent_seeds else ""
    return (f"{n} run{'s' if n != 1 else ''} per controller{agents} ({what}), horizon {sc.horizon:g} s = {sc.max_steps} "
            f"steps of {sc.dt:g} s.")


def leaderboard_md(plan: Plan, ranked: dict[str, list[Summary]], prov: dict, sections: Sequence[str] = (),
                   figures: Sequence[tuple[str, str]] = (), title: str = "smc-gym leaderboard",
                   generator: str = "python -m smc_gym.evaluate", first: Sequence[str] = ()) -> str:
    """The leaderboard: provenance, the metric list, ``first`` (Markdown lines: the held-out ranking), per
    scenario its tables; then ``sections`` (Markdown lines given by the caller) and the ``figures`` as
    (file name, caption)."""
    lines = [f"# {title}", "",
             f"Generated by `{generator}`; do not edit by hand. Every controller runs every "
             "scenario as one batch (all seeds and initial conditions as rows of the native vector env). "
             "Ranked per scenario by the mean over runs of the mean of both joints' RMSE (Eq. 58) over the whole "
             f"episode, shown beside the same RMSE over the transient ({_metrics.WINDOWS[0][1]}) and the steady "
             f"state ({_metrics.WINDOWS[1][1]}); a "
             "controller whose episode terminated early ranks last. Cells: mean ± sample std over the "
             "runs (seeds x initial conditions); the value alone where a scenario has a single run.", ""]
    lines += provenance_lines(prov)
    lines += ["", "Metrics, over the true tracking error e = q - q_d after each of the episode's control steps:", ""]
    lines += [f"- `{m.column}` [{m.unit}]: {m.description}" for m in _metrics.METRICS]
    lines += [f"- settling threshold: |e| < {plan.settle_threshold_deg:g} deg; n.s. (k/n): not settled by the "
              "end of the episode in k of n runs", ""]
    lines += list(first)
    for sc in plan.scenarios:
        summaries = ranked.get(sc.name, [])
        n = summaries[0].runs_per_seed if summaries else 0
        lines += [f"## {md_escape(sc.name)}", "", md_escape(sc.description), "", _runs_line(plan, sc, n), ""]
        lines += [*scenario_tables(summaries, sc.name not in unranked_names(plan)), ""]
    lines += tuned_section(plan, ranked)
    lines += list(sections)
    if figures:
        lines += ["## Figures", ""]
        lines += [f"- [{name}](figures/{name}): {md_escape(caption)}".rstrip(": ") for name, caption in figures]
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def print_summary(plan: Plan, ranked: dict[str, list[Summary]], stream=None) -> None:
    """One line per scenario: the ranking with each policy's score."""
    stream = stream or sys.stdout
    unranked = unranked_names(plan)
    for sc in plan.scenarios:
        if sc.name in unranked:
            parts = [f"{s.controller} {s.score:.4f}" for s in sorted(ranked.get(sc.name, []), key=lambda s: s.controller)]
            print(f"{sc.name} (not ranked): " + "  ".join(parts) + "   [mean RMSE of both joints, deg]", file=stream)
            continue
        parts = [f"{r}. {s.controller} {s.score:.4f}" + (" (terminated)" if s.n_terminated else "")
                 for r, s in enumerate(ranked.get(sc.name, []), 1)]
        print(f"{sc.name}: " + "  ".join(parts) + "   [mean RMSE of both joints, deg]", file=stream)


def arm_text(sc) -> str:
    """'heavy arm, p = [7, 5.96, 1.2, 2, 1.2]': the plant's preset (or 'custom') and its p1..p5."""
    p = sc.plant().params
    values = ", ".join(f"{getattr(p, 'p' + str(i)):g}" for i in range(1, 6))
    return f"{sc.arm if isinstance(sc.arm, str) else 'custom'} arm, p = [{values}]"


def aggregate_section(results_csv: str, reference: str = _stats.REFERENCE,
                      group_cols: Sequence[str] = ("controller",)) -> list[str]:
    """leaderboard.md's "Normalized aggregate" section: per group, the whole-episode RMSE (the ranking column)
    and the RMSE over the transient and the steady state, each run's divided by ``reference``'s on the same
    episode, aggregated by :func:`normalized_aggregate` with its labelled interval; [] when the reference did
    not run."""
    import pandas as pd

    from .stats import MIN_SEEDS_95, PROFILE_WINDOWS, normalized_aggregate, run_scores

    df = pd.read_csv(io.StringIO(results_csv))
    if reference not in set(df["controller"]):
        return []
    cols = [(c, what) for c, what in PROFILE_WINDOWS if c in df.columns]
    aggs = [normalized_aggregate(run_scores(df, c, [g for g in group_cols if g != "controller"]), reference,
                                 group_cols) for c, _ in cols]
    first = aggs[0].sort_values(["value", *group_cols]).reset_index(drop=True)
    rest = [a.set_index(list(group_cols)) for a in aggs[1:]]

    def cell(r) -> str:
        text = f"{r['value']:.3f} [{r['lo']:.3f}, {r['hi']:.3f}] ({r['label']}"
        return text + (f", IQM {r['iqm']:.3f})" if math.isfinite(r["iqm"]) else ")")

    rows = []
    for rank, r in first.iterrows():
        key = tuple(r[g] for g in group_cols)
        key = key if len(key) > 1 else key[0]
        rows.append([str(rank + 1), *[md_escape(r[g]) for g in group_cols], cell(r),
                     *[cell(a.loc[key]) if key in a.index else "-" for a in rest], str(int(r["n_episodes"]))])
    head = ["rank", *group_cols, *[f"RMSE / {reference}'s, {what}" for _c, what in cols], "episodes"]
    return ["## Normalized aggregate", "",
            f"Each run's RMSE divided by `{reference}`'s on the same episode (scenario, seed, initial condition), "
            "then the mean over training seeds of each seed's mean over its episodes (1 = as good as the reference, "
            "lower is better), over every scenario of this run. Ranked by the whole episode's; beside it the same "
            f"ratio over the transient ({PROFILE_WINDOWS[1][1]}) and the steady state ({PROFILE_WINDOWS[2][1]}). "
            f"[lo, hi]: below {MIN_SEEDS_95} seeds (or, for a fixed controller, episodes) the range of the seeds' "
            f"(episodes') values, from {MIN_SEEDS_95} on a 95% bootstrap interval stratified by training seed "
            "(smc_gym.leaderboard.stats), each labelled with its n.", "",
            *md_table(head, rows, "r" + "l" * len(group_cols) + "r" * (len(cols) + 1), escape=False), ""]


# --- effort tracks (smc_gym.tracks): one table per track, from results.csv --------------------------
OVER_MARK = "†"  #: marks a figure over a track's budget (or limit): the entry is not ranked on that scenario


def read_results(text: str) -> list[dict[str, str]]:
    """results.csv's rows as dicts of strings (the ``track`` column '' where the file has none)."""
    rows = list(csv.DictReader(io.StringIO(text)))
    for r in rows:
        r.setdefault("track", "")
    return rows


def _num(text: str) -> float:
    return float(text) if text not in ("", None) else math.nan


@dataclass(frozen=True)
class TrackEntry:
    """One policy on one scenario of a track, from its rows of results.csv."""

    controller: str
    score: float  #: mean over training seeds of the mean over runs of both joints' RMSE [deg]
    windows: tuple  #: the same mean of each window metric (:func:`window_metrics`) [deg]
    n: int  #: runs
    worst: dict  #: budget column -> max over runs and joints
    over: tuple  #: ((column, value, budget), ...) exceeded: not ranked
    terminated: int  #: runs that ended early
    note: str  #: 'trained at cap X N m' for an agent trained at another cap

    @property
    def ranked(self) -> bool:
        return not self.over


def _seed_mean(rs: Sequence[dict], column: str) -> float:
    """Mean over training seeds of each seed's mean over its runs (seed, ic rows) of both joints' ``column``."""
    by_run: dict[tuple, list[float]] = {}
    for r in rs:
        by_run.setdefault((r["train_seed"], r["seed"]), []).append(_num(r.get(column, "")))
    seeds = {k[0] for k in by_run}
    return float(np.mean([np.mean([np.mean(v) for k, v in by_run.items() if k[0] == ts]) for ts in seeds]))


def track_entries(rows: Sequence[dict], track, scenario: str) -> list[TrackEntry]:
    """The entries of ``track`` on ``scenario`` (its rows: ``track`` column = its name), ranked ones first by
    score (terminated last, as the main tables), then the ones over a budget, by name."""
    from ..tracks import BUDGET_COLUMNS, cap_note, over_budget

    mine: dict[str, list[dict]] = {}
    for r in rows:
        if r.get("track", "") == track.name and r["scenario"] == scenario and int(r["ic"]) >= 0:
            mine.setdefault(r["controller"], []).append(r)
    out = []
    for name, rs in mine.items():
        seeds = sorted({r["train_seed"] for r in rs}, key=lambda x: (x == "", int(x) if x.isdigit() else -1))
        worst = {c: max(_num(r[c]) if math.isfinite(_num(r[c])) else math.inf for r in rs) for c in BUDGET_COLUMNS}
        terminated = len({(r["train_seed"], r["seed"]) for r in rs if r["terminated"] == "1"})
        default_seed = int(seeds[0]) if seeds and seeds[0].isdigit() else None
        out.append(TrackEntry(name, _seed_mean(rs, "rmse_deg"), tuple(_seed_mean(rs, m.column) for m in window_metrics()),
                              len({(r["train_seed"], r["seed"]) for r in rs}), worst, tuple(over_budget(track, worst)),
                              terminated, cap_note(track, name, default_seed)))
    return sorted(out, key=lambda e: (not e.ranked, e.terminated > 0, e.score if e.ranked else 0.0, e.controller))


def _track_cell(e: TrackEntry, column: str, spec: str) -> str:
    text = fmt(e.worst[column], spec)
    return f"{text} {OVER_MARK}" if any(c == column for c, _, _ in e.over) else text


def track_table(rows: Sequence[dict], track, scenario: str) -> list[str]:
    """A track's table on one scenario: rank (or the mark), mean RMSE, the worst run's budgeted figures."""
    from ..tracks import BUDGET_COLUMNS

    entries = track_entries(rows, track, scenario)
    if not entries:
        return []
    score = _metrics.metric(SCORE)
    budgeted = [_metrics.metric(c) for c in BUDGET_COLUMNS]
    head = ["rank", "controller", RANKING_HEADER, *window_headers(),
            *[f"max {m.label} [{_unit(m)}]" for m in budgeted], "note"]
    body, r = [], 0
    for e in entries:
        r += e.ranked
        note = "; ".join(x for x in (e.note, f"terminated early in {e.terminated}/{e.n} runs: ranked last"
                                     if e.terminated and e.ranked else "") if x)
        body.append([str(r) if e.ranked else OVER_MARK, md_escape(e.controller), fmt(e.score, score.fmt),
                     *[fmt(v, m.fmt) for v, m in zip(e.windows, window_metrics(), strict=True)],
                     *[_track_cell(e, m.column, m.fmt) for m in budgeted], md_escape(note)])
    out = md_table(head, body, "rl" + "r" * (len(head) - 3) + "l", escape=False)
    over = [e for e in entries if not e.ranked]
    if over:
        def figures(e):
            return ", ".join(f"{c} {fmt(v, _metrics.metric(c).fmt)} > {_budget(b)}" for c, v, b in e.over)

        parts = [f"{md_escape(e.controller)} ({figures(e)})" for e in over]
        out += ["", f"{OVER_MARK} over the track's budget on {md_escape(scenario)}, shown with its figure and not ranked "
                f"here: {'; '.join(parts)}."]
    return out


def _budget(v: float) -> str:
    """A budget as written in tracks.yaml: '300,000' for a whole number, else '%g'."""
    return f"{v:,.0f}" if float(v).is_integer() else f"{v:g}"


def track_sections(rows: Sequence[dict], tracks: Sequence) -> list[str]:
    """"Effort tracks": per track its limit and budgets, then one table per scenario it ranks that has rows
    (the track's re-run, ``track`` column = its name); [] without tracks or rows."""
    present = {(r.get("track", ""), r["scenario"]) for r in rows}
    tracks = [t for t in tracks if any((t.name, sc) in present for sc in (HELDOUT_TEST, *t.scenarios))]
    if not tracks:
        return []
    lines = ["## Effort tracks", "",
             "Each track (configs/tracks.yaml, docs/tracks.md) is one actuator limit applied to every policy: its "
             "scenarios run again with tau_max = the limit on both joints (the env clips there; a trained agent's "
             "action scale is set to the limit, smc_gym.tracks.deploy), and budgets on the torque per run and joint, "
             "checked on every scenario the track ranks. Figures: max over runs and joints; mean RMSE as in the "
             "tables above. An entry over a budget on a scenario is marked " + OVER_MARK + " and not ranked there. "
             "An agent trained with another cap is noted 'trained at cap X N m': its torques are scaled to the "
             "track's limit, not as trained. Each track's first table is the held-out test split (the rows of "
             "results.csv with scenario test and that track), every policy under the one limit: the ranking at equal "
             "actuator on episodes no policy was trained, tuned or selected on.", ""]
    for t in tracks:
        budgets = ", ".join(f"{_metrics.metric(c).label} <= {_budget(v)} {_unit(_metrics.metric(c))}"
                            for c, v in t.budgets.values().items())
        lines += [f"### Track {md_escape(t.name)}: limit {t.tau_max:g} N m", "", md_escape(t.description), "",
                  f"Budgets per run and joint: {budgets}.", ""]
        for sc in (HELDOUT_TEST, *t.scenarios):
            table = track_table(rows, t, sc)
            if table:
                what = " (the held-out test split: every policy at this limit)" if sc == HELDOUT_TEST else ""
                lines += [f"#### {md_escape(t.name)} / {md_escape(sc)}{what}", "", *table, ""]
    return lines
