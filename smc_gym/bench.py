"""Speed benchmark: ratios against Gymnasium's own environments, measured in one process.

    python -m smc_gym.bench [--repeats 5] [--out leaderboard/bench.md]

The table replaces ``--out`` all-or-nothing (:class:`smc_gym.output.OutputSet`, tool "bench"), and
``--out`` is checked before measuring: a bad one is ``error: <one line>`` and exit status 2.

Rows (docs/design.md section 6; the targets are those of issues 2, 3 and 11):

- single env: steps/s of ``gym.make("TwoLinkTracking-v0")`` / steps/s of ``gym.make("Acrobot-v1")``
  (both with gym.make's default wrappers), target >= 3;
- vector env, N = 1024: env-steps/s of our native vector env / those of
  ``gym.make_vec("CartPole-v1", 1024, vectorization_mode="vector_entry_point")``, target >= 0.6
  (issue 23; every robustness feature off);
- the same with one robustness feature on each (per-row plants, friction, a 3-step delay, a torque
  rate limit, encoder quantization, measurement noise), without a target: what the feature costs;
- closed loop: time of 10,000 Acrobot-v1 steps / time of a 10 s case1 episode (10,000 steps) of the
  ``proposed`` controller on the single env, target >= 1/3 (the closed loop costs at most 3x);
- batched closed loop: env-steps/s of :func:`smc_gym.closed_loop.closed_loop` (1,000 control periods of
  N = 1024 case1 rows, its reset and every metric included; the fused loop of :mod:`smc_gym.fused_loop`)
  / CartPole's vector env over as many env-steps: ``proposed`` on one plant (no target), on 1,024
  different plants (``options={"p": (1024, 5)}``, p = heavy's p1..p5 times per-parameter factors
  log-uniform in 0.5-2), target >= 0.45 (issue 23), and ``computed-torque`` on those plants (no target);
- tuning: trials/s of a fresh ``python -m smc_gym.tune`` study of ``proposed`` on light-arm (the
  starting config and two batches of 32 candidates as rows of one vector env, one worker, TPE and its
  SQLite study included); the ratio is its env-steps/s over CartPole's vector env's, without a target
  (best of at most 2 runs: a run takes tens of seconds);
- batched tuning: the same with ``--sampler nsga2`` (the starting config and 2 NSGA-II generations of 128,
  study.db written once per generation), target >= 0.2 (issue 23);
- PPO training: control periods/s of ``PPO.learn`` (3 rollouts of n_envs = 8 x n_steps = 128,
  updates included, MlpPolicy 128x128, one torch thread) on :class:`smc_gym.envs.sb3_vec_env.TrackingVecEnv`
  against DummyVecEnv of single envs (what smc_gym.train builds, without its wrappers) and against
  PPO on CartPole-v1 with the same n_envs and n_steps, without a target;
- memory and the study's wall time: peak RSS [MB] (largest process) of the default leaderboard run and of
  a 1,000-trial ``--sampler nsga2 --jobs 2`` study of ``proposed`` on light-arm, and that study's wall
  time [s] (start-up included), target <= 60 s (issue 23), each run once in a child process.
- the n-DOF arms' rows of smc_gym.arms.bench (ArmTracking-v0 Panda, single and N = 1,024 vector env /
  Pusher-v5, targets 2 and 15).

A row short of its target stays, with the reason in its last column (each target row's ``why``: the
measured diagnosis, from the docs it names).

Each measurement alternates ours and the reference ``--repeats`` times and keeps the best of each,
which makes the ratio robust to other load on the machine. Absolute numbers are printed for scale
only; the ratios are what the project tracks.
"""
from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

from .output import OutputError, OutputSet
from .cli import Parser, add_out, add_quiet
from .parallel import cli_main
from . import bench_rows
from .bench_rows import run

__all__ = ["main", "run", "to_markdown"]


def to_markdown(rows: list[dict], repeats: int) -> str:
    lines = [
        "# smc-gym speed benchmark",
        "",
        f"`python -m smc_gym.bench --repeats {repeats}`; ratio = ours / reference in one process "
        f"(best of {repeats} alternating runs); higher is faster.",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"gymnasium {gym.__version__}, numpy {np.__version__}.",
        "",
        "| measurement | ours | reference | reference value | ratio | target | met | why short of the target |",
        "|---|---:|---|---:|---:|---:|:---:|---|",
    ]
    for r in rows:
        at_most = r.get("at_most", False)  # a target on ``ours`` itself (a time [s]), not on the ratio
        target = "-" if r["target"] is None else f"{'<=' if at_most else '>='} {r['target']:.2f}"
        met = "-" if r["target"] is None else \
            ("yes" if (r["ours"] <= r["target"] if at_most else r["ratio"] >= r["target"]) else "NO")
        ours = f"{r['ours']:,.0f}" if r["ours"] >= 100 else f"{r['ours']:.2f}"
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}" if r["ratio"] >= 0.1 else f"{r['ratio']:.3f}"
        ref = "-" if r["ref"] is None else f"{r['ref']:,.0f}"
        why = (r.get("why") or "not diagnosed") if met == "NO" else ""  # the measured diagnosis, only where not met
        lines.append(f"| {r['what']} | {ours} | {r['reference']} | {ref} | "
                     f"{ratio} | {target} | {met} | {why} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """The CLI under :func:`smc_gym.parallel.cli_main`: 0 ok, 2 bad input (one line), 130 / 128 + N."""
    return cli_main(lambda: _main(argv))


def _parser() -> Parser:
    p = Parser(prog="python -m smc_gym.bench", description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=5, help="alternating runs per row (default 5)")
    add_out(p, default="leaderboard/bench.md", metavar="FILE", help="markdown table to write")
    add_quiet(p, help="no progress bar on stderr and no table on stdout")
    return p


def _main(argv: list[str] | None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats={args.repeats}: must be >= 1")
    if not Path(args.out).name or args.out.endswith(("/", os.sep)):
        raise OutputError(f"--out {args.out!r}: give a file name, e.g. --out leaderboard/bench.md")
    out = Path(args.out)
    # checked before the minutes of measuring; replaced all-or-nothing (smc_gym.output)
    outputs = OutputSet(out.parent, tool="bench", targets=[out.name], legacy=[out.name])
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(desc="bench", unit="pair", file=sys.stderr, dynamic_ncols=True, leave=False)
        bench_rows._TICK = bar.update
    try:
        text = to_markdown(run(args.repeats), args.repeats)
    finally:
        bench_rows._TICK = None
        if bar is not None:
            bar.close()
    if not args.quiet:
        print(text)
    with outputs:
        outputs.write_text(out.name, text)
        outputs.commit()
    return 0


if __name__ == "__main__":
    sys.exit(cli_main(main))
