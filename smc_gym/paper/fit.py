r"""The search that explains the paper's Table 1: ``python -m smc_gym.paper_fit`` (the entry of this module).

Table 1 of Zhang et al. (2022) gives 16 numbers (RMSE and AAE, Eq. 58-59, of joints 1 and 2 for the
four controllers, case 2) labelled "(Degree)", but the paper does not state the arm, the initial
state, the noise or the horizon. This command runs the four controllers over a grid of what the
paper leaves open and ranks every setting by how well it reproduces the table, under two readings
of its unit:

- ``degrees``: the numbers as labelled;
- ``radians``: the numbers are radians printed under a degree label (paper value x 180/pi deg).

The grid (:class:`Grid`; ``--quick``: :data:`QUICK_GRID`), on the ``case2`` scenario (the paper's
trajectory and disturbance, 1 ms control period, RK4):

==============  ==========================================================================================
axis            values of the default grid
==============  ==========================================================================================
arm             preset ``heavy``, ``light``, ``unit`` times a mass scale 0.5, 1, 2 (all of p1..p5 scaled);
                controllers use the plant as their model (no mismatch)
initial error   e0 = q0 - q_d(0) per joint [rad], each joint in -1.5, -0.5, -0.05, 0.05, 0.5, 1.5
initial rate    ``rest``: dq0 = 0; ``matched``: dq0 = dq_d(0) (initial rate error 0)
noise           Gaussian on the measured q and dq (case 2's kind), (sigma_q [rad], sigma_dq [rad/s]) in
                (0, 0), (1e-3, 1e-2) (case 2), (1e-2, 1e-1); noisy settings averaged over seeds 0, 1
horizon         2, 3, 4, 5, 6, 8 s
window          ``whole``: every sample of the episode; ``second-half``: samples k >= T // 2 (as
                :func:`smc_gym.metrics.rmse_second_half_deg`)
==============  ==========================================================================================

How it runs: one vector-env batch per arm setting (:func:`smc_gym.envs.make_env`; the controllers
take the arm as their model, so the arm is the batch's scenario, not a per-row ``p``), its rows the four
controllers x initial states x noise levels x seeds, each controller predicting on its own block of
rows, through :func:`smc_gym.closed_loop.closed_loop`; every horizon is a prefix of the longest episode
(nothing in the closed loop depends on the horizon), so one run to the longest horizon gives all of
them: each (horizon, window) is a window of steps the closed loop reduces on its own (the metrics of
:mod:`smc_gym.metrics`), never stored as traces. The noise level of a row is the env's ``noise_scale``
reset option on case 2's sigmas (a grid noise level must be a multiple of them), so a row with sigma s
and seed k sees exactly the noise of an env with sigma s and seed k (tested). A setting in which any row
leaves the episode early (joint speed limit, non-finite state) before the window ends is marked failed
and ranked last (its numbers are still the closed loop's, over its own steps).

Scoring (:func:`score`): for each setting the relative deviations |measured / paper - 1| of the 16
numbers and of the 12 ratios controller k / proposed (k = 2..4; RMSE and AAE; both joints); its score
is the worst of the 28. The ratios do not depend on the reading; the 16 numbers do.

Measured (``python -m smc_gym.paper_fit --jobs 2``, 2026-12-14, 23,328 settings; 127 CPU s, 521 s wall on a
shared 2-core machine at load 5-16; the CSV byte-identical over two runs): read as radians, the
unit arm with e0 = [1.5, -1.5] rad from rest over the whole 4 s ranks 1st without noise (score 0.169),
2nd with case-2 noise (0.169: 16 numbers within 16.9%, 12 ratios within 6.8%; the shipped scenario
``table1-radians``) and 3rd with 10x that noise (0.174); the best other arm scores 0.218. Read in
degrees the best score is 1.37 (heavy arm x 2, e0 = [0.05, -0.05] rad, matched rate, case-2 noise,
6 s): no setting of this grid reproduces the table as labelled.

Outputs in ``--out DIR`` (default ``paper_fit/``), each written atomically:

- ``paper_fit.csv``: one row per setting and reading, ranked within the reading (columns
  :data:`CSV_SETTING_COLUMNS`, the 16 measured numbers in deg, then the scores);
- ``paper_fit.md``: the grid, the top ``--top`` settings of each reading, where the shipped scenario
  ``table1-radians`` ranks, the command and versions (wall time and load go to stderr).
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ..config_io import ConfigError
from . import fit_grid
from .fit_grid import DEFAULT_GRID, QUICK_GRID, Grid, closed_loop, run_arm
from .fit_score import CONTROLLERS, READINGS, Score, paper_table1, rank_order, score
from .fit_search import CSV_SETTING_COLUMNS, MEASURED_COLUMNS, SCORE_COLUMNS, fit, markdown, reference_setting

__all__ = ["CONTROLLERS", "CSV_SETTING_COLUMNS", "DEFAULT_GRID", "MEASURED_COLUMNS", "QUICK_GRID", "READINGS",
           "SCORE_COLUMNS", "Grid", "Score", "closed_loop", "fit", "main", "paper_table1", "rank_order",
           "reference_setting", "run_arm", "score"]

DEFAULT_OUT = "paper_fit"
DEFAULT_TOP = 10
CSV_FLOAT = "%.8g"


def _versions() -> str:
    from ..provenance import versions

    return ", ".join(f"{k} {v}" for k, v in versions(("smc-gym", "numpy", "gymnasium", "numba", "pandas")).items())


def _parser() -> argparse.ArgumentParser:
    from ..cli import Parser, add_jobs, add_out, add_quiet

    p = Parser(prog="python -m smc_gym.paper_fit",
                description="Search the settings the paper leaves open (arm, initial error and rate, noise, "
                            "horizon, window) for the one that reproduces its Table 1, read in degrees and in "
                            "radians; write DIR/paper_fit.csv (all settings, ranked) and DIR/paper_fit.md (top K).")
    p.add_argument("--quick", action="store_true", help="the small test grid (unit arm, 2 settings, 2 and 4 s)")
    add_out(p, default=DEFAULT_OUT, help="output folder")
    p.add_argument("--top", type=int, default=DEFAULT_TOP, metavar="K",
                   help=f"settings shown per reading (default {DEFAULT_TOP})")
    add_jobs(p, help="processes (default min(2, CPUs)); results do not depend on it")
    add_quiet(p, help="no progress bar and no report on stdout")
    return p


def _check_args(args) -> Path:
    if args.top < 1:
        raise ConfigError(f"--top {args.top}: allowed >= 1")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {args.out}: exists and is not a folder")
    from ..output import check_out_dir

    return check_out_dir(args.out)  # the text as given: Path("") would be "."


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok; 2 bad input, an unwritable DIR or a dead worker; 128 + N
    for signal N: :func:`smc_gym.parallel.cli_main`)."""
    from ..parallel import cli_main

    return cli_main(lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    from ..output import OutputSet

    t0 = time.perf_counter()
    load0 = os.getloadavg()
    args = _parser().parse_args(argv)
    out = _check_args(args)
    outputs = OutputSet(out, tool="paper-fit", targets=["paper_fit.csv", "paper_fit.md"])
    grid = QUICK_GRID if args.quick else DEFAULT_GRID
    jobs = args.jobs or min(2, os.cpu_count() or 1)
    df = fit(grid, jobs, progress=not args.quiet)
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    cpu = sum(getattr(resource.getrusage(who), f) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
              for f in ("ru_utime", "ru_stime"))
    provenance = [
        f"command: python -m smc_gym.paper_fit{' --quick' if args.quick else ''} --top {args.top} --jobs {jobs}",
        f"base scenario: {fit_grid.BASE_SCENARIO}; controllers: {', '.join(CONTROLLERS)}; "
        f"{len(grid.arm_settings)} batches, {grid.n_settings} settings",
        f"versions: {_versions()}",
    ]  # no wall time or load here: the file is byte-identical over reruns; they go to stderr below
    text = markdown(df, grid, args.top, provenance)
    with outputs:  # both files replaced together, or neither
        outputs.write_text("paper_fit.csv", df.to_csv(index=False, float_format=CSV_FLOAT))
        outputs.write_text("paper_fit.md", text)
        outputs.commit()
    if not args.quiet:
        print(text)
    print(f"wrote {out / 'paper_fit.csv'} ({len(df)} rows) and {out / 'paper_fit.md'} in {wall:.1f} s on {jobs} processes "
          f"({cpu:.1f} CPU s, {os.cpu_count()} CPUs; load average (1, 5, 15 min) at start "
          f"{', '.join(f'{x:.1f}' for x in load0)}, at end {', '.join(f'{x:.1f}' for x in load1)})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
