"""leaderboard.md's section on the RL agents' training: per agent, what it was trained on and selected on,
its actuator, its training budget and its seeds, read from each seed folder's train_info.json and config.yaml
(written by ``python -m smc_gym.train``), so that every agent's figures stand beside the budget that made them.

Columns: algorithm (and residual base), trained on (the protocol's train split or a scenario), selected on
(the split or scenario of its checkpoint selection), cap [N m] (the largest torque it could command in
training, :func:`smc_gym.tracks.trained_cap`), budget [control periods] (1 ms env steps summed over the
training envs, as trained), decisions (budget / the action repeat), seeds, best selection score per seed
[deg, or relative to its base for a residual agent selected by ``mean_relative``] and training time per seed
[s, validation evaluations excluded].
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..config_io import load_yaml

__all__ = ["AGENTS_HEADING", "VERDICT_START", "agent_rows", "agents_section", "test_verdict"]

AGENTS_HEADING = "## RL agents: training budgets"
#: how the sentence under the agents' held-out verdict table starts (README's agents-test block ends with it)
VERDICT_START = "Measured on the test split:"
GAP_MAX = 1.5  #: issue 21's bound on an agent's test / validation RMSE


def _seed_info(folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    info = json.loads((folder / "train_info.json").read_text(encoding="utf-8"))
    return info, load_yaml(folder / "config.yaml")


def agent_rows(agents: dict[str, Sequence[int]]) -> list[dict[str, Any]]:
    """One row per agent ({name: its training seeds}) with the section's columns; an agent whose seed
    folders lack train_info.json or config.yaml (deployed from elsewhere) is left out."""
    from ..tracks import trained_cap
    from .plan import _agent_folder

    rows = []
    for name, seeds in agents.items():
        folder = _agent_folder(name)
        try:
            per = {int(k): _seed_info(folder / f"seed-{int(k)}") for k in seeds}
        except (OSError, ValueError, TypeError):
            continue
        if not per:
            continue
        info0, cfg0 = per[min(per)]
        cap = {trained_cap(name, k)[0] for k in per}
        budgets = {int(i["control_periods_trained"]) for i, _ in per.values()}
        repeat = int(cfg0.get("action_repeat", 1))
        rows.append({
            "agent": name,
            "algorithm": info0["algo"] + (f" residual on {info0['residual']}" if info0.get("residual") else ""),
            "trained on": (f"{cfg0['train_split']} split on {cfg0['scenario']}" if cfg0.get("train_split")
                           else str(cfg0["scenario"])),
            "selected on": (f"{cfg0['eval_split']} split" if cfg0.get("eval_split")
                            else ", ".join(cfg0.get("eval_scenarios") or [cfg0["scenario"]])),
            "best_by": str(cfg0.get("best_by", "first")),
            "track": str(cfg0.get("track") or ""),
            "residual": info0.get("residual"),
            "cap": sorted(c for c in cap if c is not None),
            "budget": sorted(budgets),
            "decisions": sorted(b // repeat for b in budgets),
            "action_repeat": repeat,
            "seeds": sorted(per),
            "scores": [_selection(per[k][0]) for k in sorted(per)],
            "train_s": [float(per[k][0]["wall_time_s"]) - float(per[k][0].get("eval_time_s", 0.0)) for k in sorted(per)],
        })
    return rows


def _selection(info: dict[str, Any]) -> tuple[float, int]:
    """(score, validation episodes ended by a limit) of the shipped checkpoint: its best_score, or where a
    failed episode made that inf, the mean RMSE [deg] over the episodes' own steps (best_eval)."""
    score, best = float(info["best_score"]), info.get("best_eval") or {}
    split = info.get("eval_split") or "eval"
    failed = int(best.get(f"{split}/failed", 0))
    if not math.isfinite(score):
        score = float(best.get(f"{split}/rmse_mean", math.inf))
    return score, failed


def _scores(values: Sequence[tuple[float, int]]) -> str:
    return ", ".join(f"{v:.4g}" + (f" ({n} failed)" if n else "") for v, n in values)


def _nums(values: Sequence[float], spec: str) -> str:
    return ", ".join(spec.format(v) for v in values)


def test_verdict(rows: list[dict[str, Any]], results: Sequence[dict]) -> list[dict[str, Any]]:
    """Per agent of :func:`agent_rows` with test rows in ``results`` (results.csv's rows), under the track it
    was trained under (the main run's where none): ``test`` and ``validation`` RMSE [deg], their ``ratio``,
    ``ended`` / ``episodes`` (test episodes ended by a limit / run) and, for a residual agent, its
    ``base``, the base's ``base_test`` RMSE under the same limit and ``vs_base`` = test / base_test (nan
    where there is none)."""
    from .heldout import _ratio, entries

    by_track: dict[str, dict[str, Any]] = {}
    out = []
    for r in rows:
        if r["track"] not in by_track:
            by_track[r["track"]] = {e.controller: e for e in entries(results, r["track"])}
        mine = by_track[r["track"]]
        e, base = mine.get(r["agent"]), mine.get(r["residual"]) if r["residual"] else None
        if e is None:
            continue
        test = e.scores["test"]["rmse_deg"]
        b = base.scores["test"]["rmse_deg"] if base is not None else math.nan
        out.append({"agent": r["agent"], "track": r["track"], "test": test,
                    "validation": e.scores.get("validation", {}).get("rmse_deg", math.nan),
                    "ratio": e.ratio("test", "validation"), "ended": e.ended["test"][0], "episodes": e.ended["test"][1],
                    "base": r["residual"] if base is not None else None, "base_test": b,
                    "vs_base": _ratio(test, b)})
    return out


def agents_section(agents: dict[str, Sequence[int]], results: Sequence[dict] = ()) -> list[str]:
    """The Markdown section :data:`AGENTS_HEADING` (empty when no agent has its training record);
    ``results``: results.csv's rows, for the held-out verdict table (:func:`test_verdict`)."""
    from .report import md_table

    rows = agent_rows(agents)
    if not rows:
        return []
    budgets = {b for r in rows for b in r["budget"]}
    caps = {c for r in rows for c in r["cap"]}
    seeds = {len(r["seeds"]) for r in rows}
    same = [("the same training budget" if len(budgets) == 1 else "different training budgets"),
            ("the same cap" if len(caps) == 1 else "different caps"),
            (f"{next(iter(seeds))} seeds each" if len(seeds) == 1 else "different numbers of seeds")]
    header = ["agent", "algorithm", "trained on", "selected on", "cap [N m]", "budget [control periods]",
              "decisions (action held)", "seeds", "best selection score per seed", "training time per seed [s]"]
    table = [[r["agent"], r["algorithm"], r["trained on"], r["selected on"] + (" (relative to its base)"
              if r["best_by"] == "mean_relative" else " [deg]"), _nums(r["cap"], "{:g}"),
              _nums(r["budget"], "{:,}"), f"{_nums(r['decisions'], '{:,}')} ({r['action_repeat']} ms)",
              _nums(r["seeds"], "{}"), _scores(r["scores"]), _nums(r["train_s"], "{:.0f}")] for r in rows]
    return [AGENTS_HEADING, "",
            "What each agent's figures were bought with, read from its seed folders (train_info.json, config.yaml; "
            "smc_gym.leaderboard.agents_card): the agents here have " + ", ".join(same) + ". The cap is the largest "
            "torque the agent could command in training; the budget counts 1 ms control periods summed over the "
            "training envs; the selection score is the best periodic evaluation's, the checkpoint shipped, with the "
            "validation episodes it ended by a limit (k failed; its RMSE then over those episodes' own steps).", "",
            *md_table(header, table, align="lllllrrlrr"), "", *_verdict_lines(rows, results)]


def _summary(verdict: list[dict[str, Any]]) -> str:
    """One sentence over :func:`test_verdict` (README's agents-test block ends with it)."""
    def names(vs: list[dict[str, Any]]) -> str:
        return ", ".join(v["agent"] for v in vs) or "none"

    clean = [v for v in verdict if v["ended"] == 0]
    within = [v for v in verdict if v["ratio"] <= GAP_MAX]  # nan compares False
    better = [v for v in verdict if v["vs_base"] < 1.0]
    return (VERDICT_START + " no test episode ended by a limit for " + names(clean)
            + f" ({len(clean)} of {len(verdict)}); test / validation at most {GAP_MAX:g} for " + names(within)
            + f" ({len(within)} of {len(verdict)}); better than its base under the same limit: "
            + (", ".join(f"{v['agent']} ({v['vs_base']:.2f})" for v in better) or "none") + ".")


def _verdict_lines(rows: list[dict[str, Any]], results: Sequence[dict]) -> list[str]:
    from .heldout import RATIO_FMT
    from .report import fmt, md_escape, md_table

    verdict = test_verdict(rows, results)
    if not verdict:
        return []
    header = ["agent", "evaluated under", "test: mean RMSE [deg]", "validation: mean RMSE [deg]",
              "test / validation", "test episodes ended by a limit", "base under the same limit: test RMSE [deg]",
              "agent / base"]
    body = [[md_escape(v["agent"]), f"track {v['track']}" if v["track"] else "the scenarios' limits",
             fmt(v["test"], "{:.4f}"), fmt(v["validation"], "{:.4f}"), fmt(v["ratio"], RATIO_FMT),
             f"{v['ended']}/{v['episodes']}",
             f"{md_escape(v['base'])}: {fmt(v['base_test'], '{:.4f}')}" if v["base"] else "",
             fmt(v["vs_base"], RATIO_FMT) if v["base"] else ""] for v in verdict]
    return ["On the held-out test split, each agent under the limit it was trained under (the held-out table and "
            "the track's test table, read again; every training seed pooled): test / validation is the gap from "
            "the episodes its checkpoint was selected on, and a residual agent's base is the controller it adds "
            "to, at the same actuator limit.", "", *md_table(header, body, align="llrrrrlr"), "",
            _summary(verdict), ""]
