"""Memory budget of a plan: an estimate of the evaluator's peak memory, checked before any work.

A batch (:func:`smc_gym.leaderboard.run.run_batch`) streams its metrics
(:class:`smc_gym.metrics.MetricStream`): per row it holds the stream's buffers of e, tau and the action
for :data:`~smc_gym.metrics.CHUNK_STEPS` steps and the temporaries of their reduction (:data:`STREAM_ARRAYS`
arrays of CHUNK_STEPS x 2 x 8 bytes), plus the env's and the policy's per-row state
(:data:`ROW_STATE_BYTES`), whatever the horizon; where the scenario has measurement noise, the env also
holds each row's block of :data:`~smc_gym.disturbances.NOISE_BLOCK` x 4 float64 draws (32 KB a row).
Its R trace rows (first seed of each initial condition) keep q, e, tau (R, T, 2) and, for a policy with
an adaptive state, v (R, T, 3, 2), recorded and copied once when returned; the trace goes back to the
parent and stays there until the outputs are written. The estimate is

    peak = BASE_BYTES + sum of the ``jobs`` largest batch working sets + sum of every job's trace

(``jobs`` batches run at once, the largest first). The limit is ``SMC_GYM_MEMORY_LIMIT`` (bytes, a
positive integer) when set, else :data:`AVAILABLE_FRACTION` of the memory the machine has available
now (``MemAvailable`` of /proc/meminfo, else ``os.sysconf``; no limit where neither is known).
:func:`check` refuses a plan whose estimate exceeds the limit with one line naming both and what to
reduce (``--seeds``, ``--horizon``, the initial conditions, ``--jobs``); the evaluator exits 2 then.

Measured (``/usr/bin/time -v python -m smc_gym.evaluate --scenarios initial-conditions --controllers
proposed --seeds S --no-figures --quiet --out /tmp/hb``, peak RSS, 4,000 steps, 4 trace rows): S = 50
(211 rows): 177 MiB, estimate above the base 17.9 MiB; S = 1000 (4,011 rows): 228 MiB, estimate above the
base 77.3 MiB; the same with ``--horizon 0.01`` (the base): 169 MiB. From 211 to 4,011 rows the peak grew
51 MiB (14 KB per row; the estimate counts 16.4 KB per row). Keeping (T, N, 2) arrays, as the evaluator
did before it streamed, S = 200 (811 rows) took 1189 MB. :data:`BASE_BYTES` is set for a run with trained
agents (importing torch and SB3 with the envs: 297 MB). Forked local workers share the base with the
parent; a Ray worker has its own, not counted.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..config_io import ConfigError
from ..disturbances import NOISE_BLOCK
from ..metrics import CHUNK_STEPS

__all__ = ["AVAILABLE_FRACTION", "BASE_BYTES", "ENV_VAR", "RESULT_ROW_BYTES", "ROW_STATE_BYTES", "STREAM_ARRAYS", "check",
           "check_bytes", "estimate_bytes", "limit_bytes", "rollout_bytes"]

ENV_VAR = "SMC_GYM_MEMORY_LIMIT"
AVAILABLE_FRACTION = 0.8  #: share of the available memory a run may take by default
BASE_BYTES = 400 * 2**20  #: interpreter, numpy, numba, torch and the envs, per run (parent and workers) [B]
STREAM_ARRAYS = 6  #: (CHUNK_STEPS, N, 2) float64 arrays per batch: the buffers of e, tau, a and temporaries
ROW_STATE_BYTES = 4096  #: [B] per row: the env's state, reference, plant and effects, the policy's state
_SAMPLE = 2 * 8  #: bytes of one (2,) float64 sample
_TRACE_ARRAYS = 6  #: q, e, tau recorded and copied per trace row (R, T, 2)
_V_ARRAYS = 2 * 3  #: v recorded and copied, (R, T, 3, 2)


def _steps(job) -> int:
    sc = job.scenario
    return max(1, round(sc["horizon"] / sc["dt"]))


def _trace_bytes(job) -> int:
    """[B] the time series a job returns: q, e, tau per trace row, and v (assumed present)."""
    return _steps(job) * len(job.trace_rows) * _SAMPLE * (_TRACE_ARRAYS + _V_ARRAYS)


def _noise_bytes(job) -> int:
    """[B] per row: the env's block of measurement noise, (NOISE_BLOCK, 4) float64, where the scenario has
    noise (the vector env allocates it for every row then; none otherwise)."""
    noise = job.scenario.get("noise") or {}
    sigmas = [*noise.get("sigma_q", ()), *noise.get("sigma_dq", ())]
    return NOISE_BLOCK * 4 * 8 if sigmas and max(sigmas) > 0 else 0


def _batch_bytes(job) -> int:
    """[B] what a batch holds while it runs: every row's stream, state and noise block, and its trace."""
    per_row = min(CHUNK_STEPS, _steps(job)) * _SAMPLE * STREAM_ARRAYS + ROW_STATE_BYTES + _noise_bytes(job)
    return len(job.seeds) * per_row + _trace_bytes(job)


def estimate_bytes(plan, jobs: int = 1) -> int:
    """[B] the estimated peak memory of running ``plan`` with ``jobs`` concurrent batches (module docstring)."""
    working = sorted((_batch_bytes(j) for j in plan.jobs), reverse=True)[:max(1, int(jobs))]
    return BASE_BYTES + sum(working) + sum(_trace_bytes(j) for j in plan.jobs)


def _available_bytes() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def limit_bytes() -> int | None:
    """[B] the memory a run may take: ``$SMC_GYM_MEMORY_LIMIT``, else a fraction of the available memory."""
    text = os.environ.get(ENV_VAR)
    if text is not None and text.strip():
        try:
            value = int(text.strip())
        except ValueError:
            value = 0
        if value <= 0:
            raise ConfigError(f"{ENV_VAR}={text!r}: expected a positive integer number of bytes")
        return value
    avail = _available_bytes()
    return None if avail is None else int(avail * AVAILABLE_FRACTION)


def _gb(n: int) -> str:
    return f"{n / 1e9:.2f} GB"


def check_bytes(need: int, reduce: str) -> int:
    """``need`` [B] if it fits :func:`limit_bytes`; else :class:`ConfigError` with one line naming both and
    what to ``reduce`` (e.g. "--seeds or --jobs")."""
    limit = limit_bytes()
    if limit is not None and need > limit:
        source = ENV_VAR if os.environ.get(ENV_VAR, "").strip() else f"{AVAILABLE_FRACTION:.0%} of available memory"
        raise ConfigError(f"this run needs an estimated {_gb(need)} of memory, more than the limit {_gb(limit)} "
                          f"({source}); reduce {reduce}, or set {ENV_VAR}")
    return need


def check(plan, jobs: int = 1) -> int:
    """The estimate [B] if it fits the limit; else :class:`ConfigError` with one line naming both."""
    return check_bytes(estimate_bytes(plan, jobs), "--seeds, --horizon, the initial conditions or --jobs")


#: [B] per run of a robustness study kept in the parent until the outputs are written: its two long-format
#: rows (dicts of numpy scalars, one per metric of the registry: 1.87 KB measured with tracemalloc for 9
#: metrics), their copy in transit and CSV line
RESULT_ROW_BYTES = 4096


def rollout_bytes(n_rows: int, noisy: bool) -> int:
    """[B] a batch of :func:`smc_gym.closed_loop.closed_loop` (the robustness study) while it runs: per row
    the env's and the policy's state, the metric stream's buffers and, where the scenario has noise, its
    noise block. Measured (tracemalloc, peak of ``run_param`` on case1 with noise, 991 rows, 0.3 s): 45.0 KB
    per row; the estimate 48.4 KB."""
    return int(n_rows) * (ROW_STATE_BYTES + STREAM_ARRAYS * CHUNK_STEPS * _SAMPLE + (NOISE_BLOCK * 4 * 8 if noisy else 0))
