"""Running the plan: one batch per job on the native vector env, reduced to per-row metrics.

:func:`run_batch` runs the job's rows through :func:`smc_gym.closed_loop.closed_loop` (the closed loop
every tool shares: every metric of :data:`smc_gym.metrics.METRICS` streamed, O(N) memory whatever the
horizon, the episode return per row, its rule for a failed row: reduced over its own steps). The time
series of the job's trace rows (first seed of each initial condition) are kept for the figures, with
the policy's state where the policy says it is worth one (``policy.state_trace``: the SMC's adaptive
estimates).

:func:`run_all` runs every job of a plan through :func:`smc_gym.parallel.run_tasks` (local worker
processes that fail fast when one dies, or Ray: a :class:`~smc_gym.leaderboard.plan.Job` pickles, and the
worker rebuilds env and policy from it); results come back in plan order and do not depend on the
number of workers or the backend (trained agents run with one torch thread everywhere). The jobs of a
trained agent's training seeds on one scenario are merged by :func:`merge_seeds` into one result: its
leaderboard rows are every seed's (``train_seed`` per row); its settling-sweep rows and traces are the
default seed's (``plan.train_seeds``), so the figures show the deployed agent.
"""
from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..closed_loop import closed_loop
from ..parallel import blas_threads
from .plan import Job, Plan

__all__ = ["RunResult", "blas_threads", "merge_seeds", "run_all", "run_batch", "run_job"]


@dataclass
class RunResult:
    """What a batch produced: per-row metrics and the kept time series."""

    scenario: str
    controller: str
    dt: float  #: [s]
    max_steps: int
    seeds: np.ndarray  #: (N,)
    ic: np.ndarray  #: (N,) initial-condition index, -1 for sweep rows
    q0: np.ndarray  #: (N, 2) [rad]
    sweep_e0: np.ndarray  #: (N,) [rad], nan for leaderboard rows
    metrics: dict  #: column -> (N, 2)
    n_steps: np.ndarray  #: (N,) steps of each row's episode
    failure: list  #: (N,) "" or the failure reason
    trace_rows: np.ndarray
    trace: dict  #: t (T,), q, e, tau (R, T, 2), q_init, e_init (R, 2), v (R, T, 3, 2) or None, n_steps (R,)
    seconds: float = 0.0
    train_seed: np.ndarray | None = None  #: (N,) training seed of each row; None for a fixed controller
    episode_return: np.ndarray | None = None  #: (N,) the env's reward summed over each row's episode
    #: a held-out split's rows: ref_seed, start (N,) int, family (N,) str (smc_gym.leaderboard.splits); None
    episodes: dict | None = None

    @property
    def leaderboard_rows(self) -> np.ndarray:
        return np.flatnonzero(self.ic >= 0)

    @property
    def sweep_rows(self) -> np.ndarray:
        return np.flatnonzero(self.ic < 0)




def run_batch(job: Job) -> RunResult:
    """Run one job to the horizon (:func:`smc_gym.closed_loop.closed_loop`, every metric exact) and keep
    its trace rows' time series (see the module docstring); on one BLAS thread (:func:`blas_threads`)."""
    t_start = time.perf_counter()
    _, env, policy = job.build()
    if "torch" in sys.modules:  # one thread in every worker (a Ray worker imports torch in build())
        sys.modules["torch"].set_num_threads(1)
    N, R = len(job.seeds), job.trace_rows
    blas = blas_threads(1)
    try:
        res = closed_loop(env, policy, seeds=job.seeds, options={"q0": job.q0, "dq0": job.dq0, **(job.options or {})},
                          settle_threshold_deg=job.settle_threshold_deg, trace_rows=R)
    finally:
        env.close()
        if blas is not None:
            blas_threads(blas)
    tr = res.trace
    trace = {"t": tr["t"], "q": tr["q"].transpose(1, 0, 2).copy(), "e": tr["e"].transpose(1, 0, 2).copy(),
             "tau": tr["tau"].transpose(1, 0, 2).copy(), "q_init": tr["q_init"], "e_init": tr["q_init"] - tr["qd_init"],
             "v": None if tr["v"] is None else tr["v"].transpose(1, 0, 2, 3).copy(), "n_steps": res.n_steps[R].copy()}
    return RunResult(job.scenario_name, job.controller, res.dt, res.max_steps, job.seeds.copy(), job.ic.copy(),
                     job.q0.copy(), job.sweep_e0.copy(), res.metrics, res.n_steps, res.failure, R.copy(), trace,
                     time.perf_counter() - t_start,
                     (job.row_train_seeds.copy() if job.row_train_seeds is not None else
                      None if job.train_seed is None else np.full(N, int(job.train_seed))), res.episode_return,
                     None if job.episodes is None else {k: np.asarray(v).copy() for k, v in job.episodes.items()})


def run_job(job: Job) -> RunResult:
    """The worker function (module level, so Ray can import it): :func:`run_batch`."""
    return run_batch(job)  # looked up at call time, so a test can wrap it


def _describe(job: Job) -> str:
    return f"{job.scenario_name}/{job.controller} ({len(job.seeds)} rows)"


def run_all(plan: Plan, n_jobs: int, progress: bool = True, backend: str = "local",
            address: str | None = None) -> list[RunResult]:
    """Every job of the plan through :func:`smc_gym.parallel.run_tasks` (largest first); results in plan
    order. A dead worker raises :class:`smc_gym.parallel.WorkerDied`; Ctrl-C / SIGTERM stop every worker."""
    from ..parallel import run_tasks

    order = sorted(range(len(plan.jobs)), key=lambda i: -plan.jobs[i].cost)
    torch = sys.modules.get("torch")  # trained agents: one thread everywhere, so --jobs cannot change a bit
    torch_threads = torch.get_num_threads() if torch is not None else None
    try:
        done = run_tasks(run_job, [plan.jobs[i] for i in order], jobs=n_jobs, backend=backend, address=address,
                         progress=progress, describe=_describe, desc="runs")
    finally:
        if torch is not None:
            torch.set_num_threads(torch_threads)
    results: list = [None] * len(plan.jobs)
    for i, res in zip(order, done, strict=True):
        results[i] = res
    return merge_seeds(results, plan.train_seeds)


def _cat(parts: list, name: str):
    vals = [getattr(p, name) for p in parts]
    return None if any(v is None for v in vals) else np.concatenate(vals)


def _rows(res: RunResult, k: np.ndarray) -> RunResult:
    """A copy of ``res`` holding only rows ``k`` (its trace untouched)."""
    fields = {f: None if getattr(res, f) is None else getattr(res, f)[k]
              for f in ("seeds", "ic", "q0", "sweep_e0", "n_steps", "train_seed", "episode_return")}
    episodes = None if res.episodes is None else {c: v[k] for c, v in res.episodes.items()}
    return dataclasses.replace(res, metrics={c: v[k] for c, v in res.metrics.items()},
                               failure=[res.failure[int(i)] for i in k], episodes=episodes, **fields)


def merge_seeds(results: list[RunResult], default_seeds: dict) -> list[RunResult]:
    """One result per (scenario, controller): an agent's per-seed results (and a held-out split's batches,
    in order) concatenated on their leaderboard rows, with the default seed's (``default_seeds[controller]``)
    sweep rows and traces."""
    groups: dict[tuple[str, str], list[RunResult]] = {}
    for res in results:
        groups.setdefault((res.scenario, res.controller), []).append(res)
    out = []
    for (_, name), parts in groups.items():
        if len(parts) == 1:
            out.append(parts[0])
            continue
        d = next((i for i, p in enumerate(parts)
                  if p.train_seed is not None and p.train_seed[0] == default_seeds.get(name)), 0)
        default = parts[d]
        kept = [p.leaderboard_rows for p in parts]
        kept[d] = np.arange(len(default.seeds))  # its sweep rows too
        sliced = [_rows(p, k) for p, k in zip(parts, kept, strict=True)]
        offset = sum(len(k) for k in kept[:d])
        out.append(RunResult(default.scenario, name, default.dt, default.max_steps, _cat(sliced, "seeds"), _cat(sliced, "ic"),
                             _cat(sliced, "q0"), _cat(sliced, "sweep_e0"),
                             {c: np.concatenate([p.metrics[c] for p in sliced]) for c in default.metrics},
                             _cat(sliced, "n_steps"), [f for p in sliced for f in p.failure], default.trace_rows + offset,
                             default.trace, sum(p.seconds for p in parts), _cat(sliced, "train_seed"),
                             _cat(sliced, "episode_return"),
                             None if default.episodes is None else
                             {c: np.concatenate([p.episodes[c] for p in sliced]) for c in default.episodes}))
    return out
