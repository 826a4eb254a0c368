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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..config_io import load_yaml

__all__ = ["AGENTS_HEADING", "agent_rows", "agents_section"]

AGENTS_HEADING = "## RL agents: training budgets"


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
            "cap": sorted(c for c in cap if c is not None),
            "budget": sorted(budgets),
            "decisions": sorted(b // repeat for b in budgets),
            "action_repeat": repeat,
            "seeds": sorted(per),
            "scores": [float(per[k][0]["best_score"]) for k in sorted(per)],
            "train_s": [float(per[k][0]["wall_time_s"]) - float(per[k][0].get("eval_time_s", 0.0)) for k in sorted(per)],
        })
    return rows


def _nums(values: Sequence[float], spec: str) -> str:
    return ", ".join(spec.format(v) for v in values)


def agents_section(agents: dict[str, Sequence[int]]) -> list[str]:
    """The Markdown section :data:`AGENTS_HEADING` (empty when no agent has its training record)."""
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
              _nums(r["seeds"], "{}"), _nums(r["scores"], "{:.4g}"), _nums(r["train_s"], "{:.0f}")] for r in rows]
    return [AGENTS_HEADING, "",
            "What each agent's figures were bought with, read from its seed folders (train_info.json, config.yaml; "
            "smc_gym.leaderboard.agents_card): the agents here have " + ", ".join(same) + ". The cap is the largest "
            "torque the agent could command in training; the budget counts 1 ms control periods summed over the "
            "training envs; the selection score is the best periodic evaluation's, the checkpoint shipped.", "",
            *md_table(header, table, align="lllllrrlrr"), ""]
