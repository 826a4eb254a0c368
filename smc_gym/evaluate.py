r"""The leaderboard CLI: run every policy on every scenario, rank by tracking accuracy, check the paper.

Usage::

    python -m smc_gym.evaluate [--scenarios a,b] [--controllers x,y] [--seeds N] [--out DIR]
                               [--seed BASE] [--horizon S] [--settle-threshold DEG] [--jobs J]
                               [--backend local|ray] [--address ADDR] [--tracks T,U|all|FILE|none]
                               [--splits S,T|none] [--no-figures] [--quiet]

Defaults: every scenario under configs/scenarios/, every policy :func:`smc_gym.policies.make_policy`
knows (a trained agent whose files are missing is skipped with a one-line notice), each scenario's own
number of seeds (``evaluation.seeds``; 5 where it leaves it open; ``--seeds`` overrides every scenario),
``--out leaderboard``. ``--scenarios`` also takes YAML paths; ``--horizon`` overrides every scenario's
horizon (short runs for tests and quick looks).

Effort tracks (:mod:`smc_gym.tracks`, configs/tracks.yaml; ``--tracks`` picks some, ``all``, a YAML
file's, or none, the default: they re-run the scenarios and more than double the run's time): after the
main run, each track's scenarios run again with every policy under the track's actuator limit (the env's
tau_max on both joints; an agent's action scale set to it). Their rows are results.csv's rows with
``track`` = the track's name (the main run's have ''), and leaderboard.md ranks each track separately: an
entry over one of its budgets on a scenario is shown with its figure, marked and not ranked there. Where
a track's limit is its scenarios' own tau_max, a fixed controller's main-run rows are its rows (the same
run); only the trained agents run again.

Held-out splits (configs/protocol.yaml, :mod:`smc_gym.leaderboard.splits`; ``--splits`` picks some or
none; default: test, validation and train without ``--scenarios``, none with it): every policy (and
training seed) runs the test split's episodes, the validation split's and a declared fixed sample of the
train split as one vector-env batch; their rows are results.csv's rows with ``scenario`` = the split and
``ref_seed``, ``start``, ``family`` naming the episode, and leaderboard.md's first section ranks every
policy on the test split (:mod:`smc_gym.leaderboard.heldout`) with its train and validation figures, the
generalization gap and the episodes ended by a limit. The paper's tables, aggregate, figures and check
are the scenarios' alone.

This module composes the generic core :mod:`smc_gym.leaderboard` (plan, run, summary, report, staging)
with the paper's reproduction :mod:`smc_gym.paper` (Table 1, the claims, the figures); see both for how
a scenario is run (one batch per scenario and policy on the native vector env, seeds BASE + i per row,
the settling sweep where a scenario asks for it) and what is reported.

Outputs in DIR, replaced all-or-nothing as one set (:class:`smc_gym.output.OutputSet`; a manifest
``.smc-gym-evaluate.json`` lists the set): ``results.csv`` (long format,
one row per scenario, controller, seed, joint; a plain CSV), ``provenance.json`` (command, seeds, config
sha256, versions, platform), ``leaderboard.md``, ``paper_check.md``, ``settling_sweep.csv`` (where a
scenario has the sweep) and ``figures/*.png``; leaderboard.md shows the per-arm tables of DIR/arms.csv
where ``python -m smc_gym.leaderboard.arms --out DIR`` wrote it. The text files are byte-identical across runs of the same
command (fixed float formats, sorted rows, no timestamps, no paths of the machine). Files of the earlier
set that this run does not produce are removed (only the evaluator's own files; ``--no-figures`` keeps the
old figures). ``--backend ray`` sends each job (a picklable spec) to Ray; results do not depend on it.

Bad input (unknown scenario or controller, malformed YAML, unknown key, parameter out of range,
unwritable DIR), a run that fails midway or a worker that dies: exit status 2, one line on stderr, no
file in DIR changed. Ctrl-C, SIGTERM, SIGHUP: workers stopped, staging removed, exit 130 / 128 + N.
A run whose estimated peak memory exceeds the limit (``SMC_GYM_MEMORY_LIMIT`` bytes, else 80 % of the
available memory) is refused before any work, exit 2: :mod:`smc_gym.leaderboard.budget`.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from types import SimpleNamespace
from collections.abc import Sequence
from pathlib import Path

from .config_io import ConfigError
from .leaderboard import agents_card, budget, heldout, page, report, stats
from .leaderboard.plan import (DEFAULT_SEEDS, SWEEP_ERRORS, EvalError, Job, Plan, PlanRequest, build_plan,
                                select_tracks, track_request)
from .leaderboard.run import RunResult, run_all, run_batch
from .leaderboard.splits import SPLIT_NAMES
from .leaderboard.summary import rank
from .metrics import DEFAULT_SETTLE_THRESHOLD_DEG
from .output import OutputError, OutputSet
from .paper.check import paper_check_md
from .paper.evidence import gather
from .paper.figures import FIGURE_CAPTIONS, captions
from .parallel import add_backend_arguments, cli_main
from .cli import Parser, add_jobs, add_out, add_quiet, add_seeds
from .provenance import portable_command
from .tracks import Track

__all__ = [
    "OUTPUT_FILES",
    "PROG",
    "SWEEP_ERRORS",
    "EvalError",
    "Job",
    "RunResult",
    "main",
    "run_batch",
    "write_outputs",
]

PROG = "python -m smc_gym.evaluate"
DEFAULT_OUT = "leaderboard"
OUTPUT_FILES = ("results.csv", "provenance.json", "leaderboard.md", "paper_check.md", "settling_sweep.csv", "index.html")


def _parser() -> argparse.ArgumentParser:
    p = Parser(prog=PROG,
                description="Run every policy on every scenario (one batch each), rank them by tracking "
                            "RMSE (Eq. 58) into DIR/leaderboard.md and results.csv, draw the paper's figures "
                            "and check its claims (paper_check.md).")
    p.add_argument("--scenarios", default=None,
                   help="comma-separated scenario names or YAML paths (default: every configs/scenarios/*.yaml)")
    p.add_argument("--controllers", default=None,
                   help="comma-separated policy names (default: every policy make_policy knows)")
    add_seeds(p, help=f"seeds per initial condition, for every scenario (default: each scenario's evaluation.seeds, "
                      f"else {DEFAULT_SEEDS})")
    p.add_argument("--seed", type=int, default=0, help="base seed: row i of a batch gets seed BASE + i (default: 0)")
    add_out(p, default=DEFAULT_OUT, help="output folder")
    p.add_argument("--horizon", type=float, default=None, metavar="S",
                   help="override every scenario's horizon [s] (short runs for tests)")
    p.add_argument("--settle-threshold", type=float, default=DEFAULT_SETTLE_THRESHOLD_DEG, metavar="DEG",
                   help=f"settling band |e| < DEG degrees (default: {DEFAULT_SETTLE_THRESHOLD_DEG})")
    add_jobs(p)
    add_backend_arguments(p)
    p.add_argument("--tracks", default=None,
                   help="comma-separated effort tracks of configs/tracks.yaml, 'all', a tracks YAML path, or 'none': "
                        "each track's scenarios run again under its actuator limit and are ranked per track (default: "
                        "none; the committed leaderboard runs --tracks all)")
    p.add_argument("--splits", default=None,
                   help="comma-separated held-out splits of configs/protocol.yaml (test, validation, train) each policy "
                        "runs, or 'none' (default: all three without --scenarios, none with it)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    add_quiet(p)
    return p


def _split(text: str | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    if not items:
        raise EvalError("expected a comma-separated list of names, got an empty one")
    return items


def _splits(args: argparse.Namespace) -> tuple[str, ...]:
    """The held-out splits to run: --splits, else every split for the default leaderboard (no --scenarios)."""
    if args.splits is None:
        return SPLIT_NAMES if args.scenarios is None else ()
    return () if args.splits.strip() == "none" else _split(args.splits)


def _request(args: argparse.Namespace) -> PlanRequest:
    return PlanRequest(_split(args.scenarios), _split(args.controllers), args.seeds, args.seed, args.horizon,
                       args.settle_threshold, splits=_splits(args))


def write_outputs(plan: Plan, results: list[RunResult], staging: Path, figures: bool, jobs: int = 1,
                  command: str = PROG, robustness: Path | None = None, arms: Path | None = None,
                  track_results: dict[str, list[RunResult]] | None = None, tracks: Sequence[Track] = (),
                  split_results: Sequence[RunResult] = ()) -> list[Path]:
    """Write every output into ``staging``; returns the relative paths written. ``robustness``: the
    robustness study's CSV (``python -m smc_gym.robustness``) the paper check judges its robustness claim
    on, when it exists; ``arms``: the per-arm leaderboard's CSV (``python -m smc_gym.leaderboard.arms``),
    shown as a section of leaderboard.md when it exists. ``track_results``: track name -> the results of its
    re-run under its limit (rows of results.csv with that ``track``), ranked per track in leaderboard.md.
    ``split_results``: the held-out splits' results (rows of results.csv named after the split), ranked
    first (:mod:`smc_gym.leaderboard.heldout`); the paper's tables, aggregate and figures are the scenarios' alone."""
    from .paper import figures as paper_figures

    ranked = rank(results)
    prov = report.provenance(plan, command)
    if tracks:  # the tracks the track tables were ranked by, as declared
        prov["tracks"] = [dataclasses.asdict(t) for t in tracks]
    if "heldout" in plan.settings:  # the held-out splits run, the declared train sample, each split's episodes
        prov["heldout"] = plan.settings["heldout"]
    written: list[Path] = []
    figure_names: list[str] = []
    if figures:
        (staging / "figures").mkdir(exist_ok=True)
        figure_names = paper_figures.make_figures(results, plan.bounds, staging / "figures", plan.settle_threshold_deg, jobs)
        written += [Path("figures") / name for name in figure_names]
    csv_text = report.results_csv(plan, results, track_results, split_results)
    # the statistics read the main-run rows (track '') of the ranked scenarios: no held-out split, no unranked
    # scenario (table1-radians)
    ranked_csv = report.ranked_results(heldout.without_splits(csv_text), plan)
    extra_figures = stats.write_figures(ranked_csv, staging / "figures") if figures else []
    written += [Path("figures") / name for name, _caption in extra_figures]
    has_sweep = any(len(r.sweep_rows) for r in results)
    link = ["## Paper check", "", "The paper's Table 1 beside ours (under both readings of its unit) and a verdict on "
            "each claim of its simulation section: [paper_check.md](paper_check.md)."
            + (" Settling sweep data: settling_sweep.csv." if has_sweep else ""), ""]
    rows = report.read_results(csv_text)
    link = [*report.track_sections(rows, tracks), *agents_card.agents_section(plan.agent_seeds, rows), *_arms_section(arms),
            *link]
    files = {
        "results.csv": csv_text,
        "provenance.json": report.provenance_json(prov),
        "leaderboard.md": report.leaderboard_md(plan, ranked, prov, [*report.aggregate_section(ranked_csv), *link],
                                                [*captions(figure_names), *extra_figures], generator=PROG,
                                                first=heldout.heldout_section(rows)),
        "paper_check.md": paper_check_md(gather(plan, results, robustness), prov, generator=PROG),
    }
    if has_sweep:
        files["settling_sweep.csv"] = report.sweep_csv(plan, results)
    for name, text in files.items():
        (staging / name).write_text(text, encoding="utf-8")
        written.append(Path(name))
    final = robustness.parent.parent if robustness is not None else staging  # DIR: the page reads robustness/, tuning/
    (staging / "index.html").write_text(page.page_html(staging, final, extra=final), encoding="utf-8")
    return [*written, Path("index.html")]


def _arms_section(path: Path | None) -> list[str]:
    """The per-arm tables (smc_gym.leaderboard.arms) from DIR/arms.csv, when that tool has written it."""
    if path is None or not path.is_file():
        return []
    from .leaderboard import arms

    return [arms.to_markdown(arms.read_csv(path.read_text(encoding="utf-8")), level=2), ""]


def _fail(msg: object) -> int:
    print(f"error: {' '.join(str(msg).split())}", file=sys.stderr)
    return 2


def _output_set(args: argparse.Namespace) -> OutputSet:
    """The output set in DIR (validated now, before any run): our files; old figures kept with --no-figures."""
    return OutputSet(args.out, tool="evaluate", targets=[*OUTPUT_FILES, "figures/"],
                     legacy=[*OUTPUT_FILES, *(f"figures/{n}" for n in FIGURE_CAPTIONS)],
                     keep=["figures/*"] if args.no_figures else [])


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI under :func:`smc_gym.parallel.cli_main`; returns the exit status (0 ok, 2 bad input or a
    failed run, 130 / 128 + N for Ctrl-C / signal N, workers stopped and staging removed)."""
    return cli_main(lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    t0 = time.perf_counter()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = _parser().parse_args(argv)
        out = _output_set(args)  # DIR checked before any work
        tracks = select_tracks(args.tracks)
        n_jobs = args.jobs or min(2, os.cpu_count() or 1)
        plan = build_plan(_request(args), notice=lambda m: print(m, file=sys.stderr),
                          precheck=lambda jobs: budget.check(SimpleNamespace(jobs=jobs), n_jobs))  # before building
        budget.check(plan, n_jobs)  # memory estimate vs limit, before any run
    except (EvalError, ConfigError, OutputError) as exc:
        return _fail(exc)
    try:
        with out:
            try:
                results = run_all(plan, n_jobs, progress=not args.quiet, backend=args.backend, address=args.address)
                split_results = [r for r in results if r.episodes is not None]  # the held-out splits' rows
                results = [r for r in results if r.episodes is None]
            except ConfigError as exc:  # e.g. --backend ray without Ray installed
                return _fail(exc)
            except Exception as exc:  # a run failed midway (or a worker died): nothing in DIR changes
                return _fail(f"a run failed: {type(exc).__name__}: {exc}")
            track_results, track_jobs = {}, 0
            for track in tracks:  # each track's scenarios again, every policy under its limit (smc_gym.tracks)
                treq, reuse = track_request(plan.request, plan, track)
                track_results[track.name] = [r for r in [*results, *split_results]
                                             if r.scenario in reuse and r.controller not in plan.train_seeds]
                if treq is None:
                    continue
                try:
                    tplan = build_plan(treq, notice=lambda m: None)
                    budget.check(tplan, n_jobs)
                    track_jobs += len(tplan.jobs)
                except (EvalError, ConfigError) as exc:
                    return _fail(f"track {track.name!r}: {exc}")
                try:
                    track_results[track.name] += run_all(tplan, n_jobs, progress=not args.quiet, backend=args.backend,
                                                         address=args.address)
                except Exception as exc:
                    return _fail(f"a run of track {track.name!r} failed: {type(exc).__name__}: {exc}")
            try:
                written = write_outputs(plan, results, out.dir, figures=not args.no_figures, jobs=n_jobs,
                                        command=portable_command(PROG, argv),
                                        robustness=out.out / "robustness" / "robustness.csv",
                                        arms=out.out / "arms.csv",
                                        track_results=track_results, tracks=tracks, split_results=split_results)
            except Exception as exc:
                return _fail(f"writing the outputs failed: {type(exc).__name__}: {exc}")
            out.commit()
    except OutputError as exc:
        return _fail(exc)
    if not args.quiet:
        report.print_summary(plan, rank(results))
        print(f"wrote {len(written)} files to {out.out}/ in {time.perf_counter() - t0:.1f} s "
              f"({len(plan.jobs)} runs and {track_jobs} runs of {len(track_results)} tracks, {n_jobs} "
              f"processes, backend {args.backend})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
