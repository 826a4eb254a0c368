"""leaderboard.md's first section: every policy ranked on the held-out test split (issue 21 item 3).

Built from results.csv's rows of the held-out splits (scenario ``test``, ``validation``, ``train``,
track '', :mod:`smc_gym.leaderboard.splits`). Per policy and split, a score is the mean over training
seeds (one for a fixed controller) of each seed's mean over the split's episodes of both joints' value,
for the whole episode (the ranking column on test) and for each window of :data:`smc_gym.metrics.WINDOWS`
(the first 1 s and after it). Beside the test scores: the train-distribution and validation scores, the
generalization gap = test / train and the ratio test / validation (of the whole episode's and of the
steady state's), the episodes that ended by a limit (the env's failure: joint-speed limit, non-finite
state) per split, and the mean test RMSE per reference family. A policy with a test episode ended by a
limit ranks after every policy without one (its RMSE is over its own steps), and is flagged.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import metrics as _metrics
from .report import RANKING_HEADER, fmt, md_escape, md_table, window_headers, window_metrics
from .splits import SPLIT_NAMES

__all__ = ["HeldoutEntry", "entries", "heldout_section", "score", "without_splits"]

RATIO_FMT = "{:.2f}"


def without_splits(csv_text: str) -> str:
    """results.csv's text without the held-out splits' rows (the scenarios' rows, for the paper's tables,
    aggregate and figures). A split's name is never quoted, and no scenario may carry one (the plan refuses it)."""
    lines = csv_text.splitlines(keepends=True)
    return "".join([lines[0], *(ln for ln in lines[1:] if ln.split(",", 1)[0] not in SPLIT_NAMES)]) if lines else ""


def _value(text: str) -> float:
    return float(text) if text not in ("", None) else math.nan


def score(rows: Sequence[dict], column: str) -> float:
    """Mean over training seeds of each seed's mean over its episodes (seed) of both joints' ``column``."""
    runs: dict[tuple[str, str], list[float]] = {}
    for r in rows:
        runs.setdefault((r["train_seed"], r["seed"]), []).append(_value(r[column]))
    per_seed: dict[str, list[float]] = {}
    for (ts, _), v in runs.items():
        per_seed.setdefault(ts, []).append(float(np.mean(v)))
    return float(np.mean([np.mean(v) for v in per_seed.values()])) if per_seed else math.nan


def _ended(rows: Sequence[dict]) -> tuple[int, int]:
    """(episodes ended by a limit, episodes) over every training seed."""
    runs = {(r["train_seed"], r["seed"]): r["terminated"] == "1" for r in rows}
    return sum(runs.values()), len(runs)


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.nan


@dataclass(frozen=True)
class HeldoutEntry:
    """One policy on the held-out splits, from its rows of results.csv."""

    controller: str
    scores: dict  #: split -> {column: score} (rmse_deg and each window metric) [deg]
    ended: dict  #: split -> (episodes ended by a limit, episodes)
    families: dict  #: reference family -> {column: test score} [deg]
    train_seeds: int  #: training seeds pooled (1 for a fixed controller)

    def ratio(self, num: str, den: str, column: str = "rmse_deg") -> float:
        """scores[num][column] / scores[den][column] (nan where a split did not run)."""
        return _ratio(self.scores.get(num, {}).get(column, math.nan), self.scores.get(den, {}).get(column, math.nan))

    @property
    def gap(self) -> float:
        """The generalization gap: whole-episode test RMSE / train-distribution RMSE."""
        return self.ratio("test", "train")


def _columns() -> list[str]:
    return ["rmse_deg", *[m.column for m in window_metrics()]]


def entries(rows: Sequence[dict], track: str = "") -> list[HeldoutEntry]:
    """Every policy with test rows, ranked: no test episode ended by a limit first, then by test score.
    ``track``: the effort track's rows ('' the main run's)."""
    mine: dict[str, dict[str, list[dict]]] = {}
    for r in rows:
        if r.get("track", "") == track and r["scenario"] in SPLIT_NAMES:
            mine.setdefault(r["controller"], {}).setdefault(r["scenario"], []).append(r)
    out = []
    for name, by_split in mine.items():
        if "test" not in by_split:
            continue
        fams: dict[str, list[dict]] = {}
        for r in by_split["test"]:
            fams.setdefault(r.get("family", ""), []).append(r)
        out.append(HeldoutEntry(name, {s: {c: score(rs, c) for c in _columns()} for s, rs in by_split.items()},
                                {s: _ended(rs) for s, rs in by_split.items()},
                                {f: {c: score(rs, c) for c in _columns()} for f, rs in sorted(fams.items())},
                                len({r["train_seed"] for r in by_split["test"]})))
    return sorted(out, key=lambda e: (e.ended["test"][0] > 0, e.scores["test"]["rmse_deg"], e.controller))


def _ended_cell(e: HeldoutEntry) -> str:
    parts = [f"{s} {e.ended[s][0]}/{e.ended[s][1]}" for s in SPLIT_NAMES if s in e.ended]
    return ", ".join(parts)


def heldout_section(rows: Sequence[dict]) -> list[str]:
    """"Held-out test split": the ranking table, the per-window table and the per-family table; [] without
    test rows."""
    ranked = entries(rows)
    if not ranked:
        return []
    score_fmt = _metrics.metric("rmse_deg").fmt
    steady = window_metrics()[-1]
    n_test = max(e.ended["test"][1] // max(e.train_seeds, 1) for e in ranked)

    def s(e: HeldoutEntry, split: str, column: str = "rmse_deg") -> str:
        return fmt(e.scores.get(split, {}).get(column, math.nan), score_fmt)

    head = ["rank", "policy", f"test: {RANKING_HEADER}", *window_headers("test: "),
            "train: mean RMSE, whole episode [deg]", "validation: mean RMSE, whole episode [deg]",
            "gap test / train", "test / validation", "ended by a limit (episodes)", "note"]
    body = []
    for r, e in enumerate(ranked, 1):
        notes = [f"mean over {e.train_seeds} training seeds" if e.train_seeds > 1 else ""]
        if e.ended["test"][0]:
            notes.append(f"{e.ended['test'][0]} test episode{'s' if e.ended['test'][0] > 1 else ''} ended by a limit: "
                         "ranked after every policy without one")
        body.append([str(r), md_escape(e.controller), s(e, "test"), *[s(e, "test", m.column) for m in window_metrics()],
                     s(e, "train"), s(e, "validation"), fmt(e.gap, RATIO_FMT), fmt(e.ratio("test", "validation"), RATIO_FMT),
                     _ended_cell(e), md_escape("; ".join(x for x in notes if x))])
    wins = window_metrics()
    head2 = ["policy", *[f"{sp}: mean {m.label} [deg]" for sp in ("train", "validation") for m in wins],
             f"gap test / train, {steady.label}", f"test / validation, {steady.label}"]
    body2 = [[md_escape(e.controller), *[s(e, sp, m.column) for sp in ("train", "validation") for m in wins],
              fmt(e.ratio("test", "train", steady.column), RATIO_FMT),
              fmt(e.ratio("test", "validation", steady.column), RATIO_FMT)] for e in ranked]
    families = sorted({f for e in ranked for f in e.families})
    head3 = ["policy", *[f"{md_escape(f)} [deg]" for f in families]]
    body3 = [[md_escape(e.controller), *[_family_cell(e, f, score_fmt) for f in families]] for e in ranked]
    first, after = (m.label for m in wins)
    return ["## Held-out test split", "",
            f"Every policy on the protocol's held-out episodes (configs/protocol.yaml; smc_gym.protocol): the test "
            f"split's {n_test} episodes (reference x start state x plant, no policy trained, tuned or selected on "
            "them), the validation split's and a fixed sample of the train split (the first seeds x starts of its "
            "range, the test split's shape; smc_gym.leaderboard.splits), each split one batch per policy and "
            "training seed (rows of results.csv named test, validation, train). Ranked by the test split's "
            f"whole-episode RMSE (the column '{RANKING_HEADER}'), beside it the same RMSE over the {first} and "
            f"{after}; each score the mean over training seeds of each seed's mean over the episodes of both "
            "joints' RMSE. Gap = test / train and test / validation, of the whole episode's RMSE here and of "
            f"the {after} below. Ended by a limit: episodes the env ended early (joint-speed limit, non-finite "
            "state), per split; such an episode's RMSE is over its own steps.", "",
            *md_table(head, body, "rl" + "r" * (len(head) - 4) + "ll", escape=False), "",
            f"The train-distribution and validation RMSE per window, and the {after} ratios:", "",
            *md_table(head2, body2, escape=False), "",
            f"Mean test RMSE per reference family, whole episode ({first} / {after}) [deg]:", "",
            *md_table(head3, body3, escape=False), ""]


def _family_cell(e: HeldoutEntry, family: str, spec: str) -> str:
    v = e.families.get(family)
    if v is None:
        return "-"
    w = [fmt(v[m.column], spec) for m in window_metrics()]
    return f"{fmt(v['rmse_deg'], spec)} ({' / '.join(w)})"
