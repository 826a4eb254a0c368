"""Keep the README's generated blocks current: ``python -m smc_gym.readme [--check]``.

These blocks of README.md are generated, each between HTML comment markers:

- ``<!-- leaderboard-table:begin -->`` ... ``end``: one row per policy (in case1's rank order), one column
  per scenario, the whole-episode mean RMSE [deg] (the ranking column) and the rank on that scenario, then the
  RMSE over the transient and the steady state (:data:`smc_gym.metrics.WINDOWS`; left out for a leaderboard.md
  written before they were recorded), read from leaderboard/leaderboard.md (``python -m smc_gym.evaluate``
  writes it); an agent's cell is its mean over training seeds;
- ``<!-- bench:begin -->`` ... ``end``: leaderboard/bench.md (``python -m smc_gym.bench``) without its
  title;
- ``<!-- baselines:begin -->`` ... ``end``: the verdict of paper_check.md's section on the textbook baselines
  (whole episode, and the transient and steady state beside it);
- ``<!-- tuned:begin -->`` ... ``end``: the measured summary of leaderboard.md's "Tuned at equal effort"
  (:func:`smc_gym.leaderboard.report.tuned_summary`: RMSE and peak torque beside the base's, the budget kept
  or not, the order on each scenario);
- ``<!-- claims:begin -->`` ... ``end``: the claim and verdict columns of paper_check.md's claims table, and its
  finding on Fig. 7's tracking times;
- ``<!-- heldout:begin -->`` ... ``end``: the ranking table of leaderboard.md's held-out test split section
  (:mod:`smc_gym.leaderboard.heldout`: test RMSE whole / first 1 s / after 1 s, train and validation, the gaps);
- ``<!-- track-test:begin -->`` ... ``end``: each effort track's table on the held-out test split (every
  policy at the track's one actuator limit, budgets checked), from leaderboard.md's "Effort tracks";
- ``<!-- agents:begin -->`` ... ``end``: the table of leaderboard.md's "RL agents: training budgets"
  (:mod:`smc_gym.leaderboard.agents_card`);
- ``<!-- robustness:begin -->`` ... ``end``: the findings paragraph of leaderboard/robustness/robustness.md
  (:func:`smc_gym.leaderboard.robustness_report.findings`).

The prose around them is written by hand. ``--check`` writes nothing and exits 1 when a block differs
from what its source gives (the tests run it), 0 otherwise.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from .metrics import WINDOWS

__all__ = [
    "BASELINES_HEADING",
    "SCENARIO_ORDER",
    "agents_block",
    "agents_test_block",
    "baselines_block",
    "bench_block",
    "claims_block",
    "heldout_block",
    "leaderboard_table",
    "main",
    "robustness_block",
    "tuned_block",
    "update",
]

#: the columns of the summary table, in this order (scenarios absent from leaderboard.md are left out)
SCENARIO_ORDER = ("case1", "case2", "light-arm", "mismatch", "randomized", "initial-conditions")  # ranked ones only
_NOT_SCENARIOS = {"Tuned at equal effort", "Paper check", "Figures", "Normalized aggregate"}


def _ranked_tables(text: str) -> dict[str, dict[str, tuple[int, str, tuple[str, ...]]]]:
    """{scenario: {policy: (rank, mean RMSE cell, (transient, steady) cells or ())}} from leaderboard.md's ranked
    tables (the window cells are those of the columns headed by the labels of :data:`smc_gym.metrics.WINDOWS`)."""
    out = {}
    for sec in re.split(r"^## ", text, flags=re.M)[1:]:
        name = sec.splitlines()[0].strip()
        if name in _NOT_SCENARIOS:
            continue
        table, where = {}, ()
        for line in sec.splitlines():
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if line.startswith("| rank |"):
                found = [next((i for i, c in enumerate(cells) if f"RMSE {label} [" in c), None) for _k, label, _p in WINDOWS]
                where = tuple(found) if None not in found else ()
            if line.startswith("| ") and len(cells) >= 3 and cells[0].isdigit():
                table[cells[1]] = (int(cells[0]), cells[2], tuple(cells[i] for i in where))
        if table:
            out[name] = table
    return out


def _number(cell: str) -> str:
    return cell.split(" [")[0].split(" ±")[0]


def leaderboard_table(text: str) -> str:
    """The README's summary table from the text of leaderboard.md: per scenario the whole-episode mean RMSE (the
    ranking column) and its rank, then, where leaderboard.md reports them, the transient / steady-state RMSE."""
    scen = _ranked_tables(text)
    if "case1" not in scen:
        raise ValueError("leaderboard.md has no ranked case1 table")
    cols = [s for s in SCENARIO_ORDER if s in scen]
    windows = all(r[2] for s in cols for r in scen[s].values())
    lines = []
    if windows:
        lines += [f"Each cell: mean RMSE of both joints over the whole episode [deg] (the ranking column; rank), then "
                  f"over the {WINDOWS[0][1]} / {WINDOWS[1][1]} (transient / steady state).", ""]
    lines += ["| controller | " + " | ".join(cols) + " |", "| --- | " + " | ".join("---:" for _ in cols) + " |"]
    for name in sorted(scen["case1"], key=lambda c: scen["case1"][c][0]):
        cells = []
        for s in cols:
            r = scen[s].get(name)
            if r is None:
                cells.append("-")
            else:
                cells.append(f"{_number(r[1])} ({r[0]})" + (f"; {' / '.join(map(_number, r[2]))}" if windows else ""))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


BASELINES_HEADING = "## Against the textbook baselines"


def baselines_block(text: str) -> str:
    """The verdict paragraph of paper_check.md's section :data:`BASELINES_HEADING` (the paper's controller against
    the textbook baselines, over the whole episode and both windows)."""
    if BASELINES_HEADING not in text:
        raise ValueError(f"paper_check.md has no section '{BASELINES_HEADING}'")
    body = text.split(BASELINES_HEADING, 1)[1].strip()
    return body.split("\n\n", 1)[0].strip()


HELDOUT_HEADING = "## Held-out test split"


def _section_table(text: str, heading: str, first_cell: str, absent: str, what: str) -> str:
    """The first table (its header row starting ``first_cell``) of leaderboard.md's section ``heading``;
    ``absent`` when there is no such section, a ValueError when the section has no such table."""
    if heading + "\n" not in text:
        return absent
    sec = text.split(heading + "\n", 1)[1].split("\n## ", 1)[0]
    table = next((b.strip() for b in sec.split("\n\n") if b.strip().startswith(first_cell)), None)
    if table is None:
        raise ValueError(f"leaderboard.md's section '{heading}' has no {what}")
    return table


def heldout_block(text: str) -> str:
    """The first table of leaderboard.md's section :data:`HELDOUT_HEADING` (every policy ranked on the test split)."""
    # a run of chosen scenarios only (--scenarios): no split ran
    return _section_table(text, HELDOUT_HEADING, "| rank |",
                          f"(No held-out split ran: leaderboard.md has no section '{HELDOUT_HEADING}'.)", "ranking table")


def agents_block(text: str) -> str:
    """The table of leaderboard.md's section :data:`smc_gym.leaderboard.agents_card.AGENTS_HEADING` (what each
    agent was trained on, selected on, its cap, budget and seeds)."""
    from .leaderboard.agents_card import AGENTS_HEADING

    return _section_table(text, AGENTS_HEADING, "| agent |",
                          f"(No RL agent ran: leaderboard.md has no section '{AGENTS_HEADING}'.)", "table")


def agents_test_block(text: str) -> str:
    """The held-out verdict table of :data:`smc_gym.leaderboard.agents_card.AGENTS_HEADING` (each agent on the
    test split under its training limit, test / validation, episodes ended by a limit, agent / base)."""
    from .leaderboard.agents_card import AGENTS_HEADING, VERDICT_START

    absent = "(No RL agent ran on the test split: leaderboard.md's section '" + AGENTS_HEADING + "' has no verdict table.)"
    try:
        table = _section_table(text, AGENTS_HEADING, "| agent | evaluated under |", absent, "verdict table")
    except ValueError:  # the section without test rows (a run of chosen scenarios)
        return absent
    if table == absent:
        return absent
    after = text.split(table, 1)[1].lstrip("\n").split("\n\n", 1)[0]
    return table + (f"\n\n{after.strip()}" if after.startswith(VERDICT_START) else "")


def track_test_block(text: str) -> str:
    """Each effort track's table on the held-out test split (leaderboard.md's "#### <track> / test ..."), under a
    line naming the track: every policy ranked at one actuator limit."""
    parts = []
    for m in re.finditer(r"^### Track (\S+): limit (\S+) N m$", text, flags=re.M):
        sec = text[m.end():].split("\n### ", 1)[0].split("\n## ", 1)[0]
        head = re.search(rf"^#### {re.escape(m[1])} / test \(.*\)$", sec, flags=re.M)
        if head is None:
            continue
        table = sec[head.end():].strip().split("\n\n", 1)[0].strip()
        if not table.startswith("| rank |"):
            raise ValueError(f"leaderboard.md's track {m[1]}: its test-split heading has no ranking table")
        parts.append(f"Track {m[1]}, every policy at {m[2]} N m on the test split:\n\n{table}")
    return "\n\n".join(parts) or "(No effort track ran on the test split: leaderboard.md has no table '#### <track> / test'.)"


def tuned_block(text: str) -> str:
    """The paragraph of leaderboard.md's "Tuned at equal effort" that starts with
    :data:`smc_gym.leaderboard.report.TUNED_SUMMARY` (every figure in it generated from the tables)."""
    from .leaderboard.report import TUNED_SUMMARY

    sec = next((x for x in re.split(r"^## ", text, flags=re.M) if x.startswith("Tuned at equal effort")), None)
    if sec is None:
        return "(No tuned controller ran: leaderboard.md has no section 'Tuned at equal effort'.)"
    para = next((p.strip() for p in sec.split("\n\n") if p.strip().startswith(TUNED_SUMMARY)), None)
    if para is None:
        raise ValueError(f"leaderboard.md has no paragraph '{TUNED_SUMMARY} ...' in its section 'Tuned at equal effort'")
    return para


def claims_block(text: str) -> str:
    """paper_check.md's claims as a table of three columns (#, claim, verdict), then its finding on Fig. 7's
    tracking times (the 'Reproduced:' sentence of that section)."""
    if "## Claims" not in text:
        raise ValueError("paper_check.md has no section '## Claims'")
    sec = text.split("## Claims", 1)[1].split("\n## ", 1)[0]
    rows = [[c.strip() for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])] for line in sec.splitlines()
            if re.match(r"^\| [0-9]+ \|", line)]  # cells split at the | not escaped
    lines = ["| # | claim (paper) | verdict |", "| --- | --- | --- |"]
    lines += [f"| {r[0]} | {r[1]} | {r[4]} |" for r in rows if len(r) >= 6]
    fig7 = re.search(r"^### Fig\. 7's tracking times\n\n.*?(Reproduced: .*)$", text, flags=re.M)
    if fig7:
        lines += ["", f"Fig. 7's tracking times, {fig7[1][0].lower()}{fig7[1][1:]}"]
    return "\n".join(lines)


def robustness_block(text: str) -> str:
    """The paragraph of robustness.md that starts with :data:`smc_gym.leaderboard.robustness_report.FINDINGS`."""
    from .leaderboard.robustness_report import FINDINGS

    para = next((p.strip() for p in text.split("\n\n") if p.strip().startswith(FINDINGS)), None)
    if para is None:
        raise ValueError(f"robustness.md has no paragraph '{FINDINGS} ...' (python -m smc_gym.robustness writes it)")
    return para


def bench_block(text: str) -> str:
    """bench.md without its title line."""
    return "\n".join(line for line in text.strip().splitlines() if not line.startswith("# ")).strip()


def _replace(readme: str, marker: str, body: str) -> str:
    begin, end = f"<!-- {marker}:begin -->", f"<!-- {marker}:end -->"
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), flags=re.S)
    if len(pattern.findall(readme)) != 1:
        raise ValueError(f"README.md: expected one {begin} ... {end} block")
    return pattern.sub(lambda _m: f"{begin}\n{body}\n{end}", readme)


def update(root: Path) -> tuple[str, str]:
    """(current README text, README text with both blocks regenerated) of the checkout at ``root``."""
    readme = (root / "README.md").read_text(encoding="utf-8")
    new = _replace(readme, "leaderboard-table", leaderboard_table((root / "leaderboard" / "leaderboard.md").read_text()))
    new = _replace(new, "bench", bench_block((root / "leaderboard" / "bench.md").read_text()))
    check = (root / "leaderboard" / "paper_check.md").read_text()
    board = (root / "leaderboard" / "leaderboard.md").read_text()
    new = _replace(new, "baselines", baselines_block(check))
    new = _replace(new, "tuned", tuned_block(board))
    new = _replace(new, "heldout", heldout_block(board))
    new = _replace(new, "track-test", track_test_block(board))
    new = _replace(new, "agents", agents_block(board))
    new = _replace(new, "agents-test", agents_test_block(board))
    new = _replace(new, "claims", claims_block(check))
    new = _replace(new, "robustness", robustness_block((root / "leaderboard" / "robustness" / "robustness.md").read_text()))
    return readme, new


def main(argv: list[str] | None = None) -> int:
    """The CLI under :func:`smc_gym.parallel.cli_main`: 0 ok, 1 out of date (``--check``), 2 bad input."""
    from .parallel import cli_main

    return cli_main(lambda: _main(argv))


def _main(argv: list[str] | None) -> int:
    from .cli import Parser

    p = Parser(prog="python -m smc_gym.readme", description=__doc__.splitlines()[0])
    p.add_argument("--root", default=".", help="the checkout (default: the current folder)")
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if a block is out of date")
    args = p.parse_args(argv)
    root = Path(args.root)
    try:
        old, new = update(root)
    except (OSError, ValueError) as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    if args.check:
        if old != new:
            print("README.md: a generated block is out of date; run python -m smc_gym.readme", file=sys.stderr)
            return 1
        return 0
    if old != new:
        tmp = root / "README.md.tmp"
        tmp.write_text(new, encoding="utf-8")
        tmp.replace(root / "README.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
