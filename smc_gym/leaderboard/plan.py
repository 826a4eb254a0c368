"""The plan: what runs, as picklable job specs, validated (every env and policy built once) before the first run.

A :class:`Job` is plain data: the scenario as a dict, the policy's name, and the rows of its batch
(seeds, initial states). A worker rebuilds the env and the policy from it (:meth:`Job.build`), so a job
can travel to another process or machine (a Ray worker) by pickling. In the planning process the env and
policy built for validation are kept in a process-local cache that forked workers inherit, so the local
backend builds each policy once.

Rows of a scenario's batch (docs/design.md section 3): every seed from every initial condition
(``scenario.evaluation.initial_conditions``, or the scenario's own q0), initial condition-major, then the
settling sweep's rows where ``scenario.evaluation.settling_sweep`` is true: starting on the reference's
velocity with a position error e0 of the same size on both joints, over :data:`SWEEP_ERRORS`. Row i is
reset with seed ``BASE + i``. Seeds per initial condition: ``--seeds`` when given on the command line
(it overrides every scenario), else ``scenario.evaluation.seeds``, else :data:`DEFAULT_SEEDS`.

A trained agent (a policy with a ``train_seed``) runs once per training seed found under
``smc_gym.policies.agents.AGENTS_DIR/<name>/seed-<k>/``: one job per (scenario, agent, training seed), each on
the same rows; :func:`smc_gym.leaderboard.run.run_all` merges them back into one result per agent. An
agent runs with every training seed or not at all: its default seed missing or damaged, it is skipped with
a notice; another seed damaged, or a ``seed-*`` entry that is not a seed (``seed-01``), is an EvalError
naming it, before any run. ``--controllers`` also takes controller YAML paths and agent folders.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config_io import ConfigError
from ..envs import make_env
from ..errors import UserError
from ..scenarios import Scenario, load_scenario, scenario_names
from ..tracks import Track, load_tracks
from .splits import HELDOUT_BATCH, SPLIT_NAMES, SplitBatch, declaration, split_batches

__all__ = [
    "DEFAULT_SEEDS",
    "SWEEP_ERRORS",
    "EvalError",
    "Job",
    "Plan",
    "PlanRequest",
    "batch_rows",
    "build_plan",
    "policy_api",
    "seeds_for",
    "select_tracks",
    "track_request",
    "trained_seeds",
]

DEFAULT_SEEDS = 5
#: [rad] initial position errors of the settling sweep (both joints), 1-2-5 steps over 3.3 decades
SWEEP_ERRORS = (1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2, 0.5, 1.0, 2.0)
MAX_SEEDS = 1000


class EvalError(UserError):
    """A problem the user can fix (bad argument, config, output folder) or a failed run: exit 2."""


def policy_api():
    """(policy_names, make_policy, PolicyUnavailable) from smc_gym.policies (tests may substitute)."""
    from .. import policies

    return policies.policy_names, policies.make_policy, policies.PolicyUnavailable


@dataclass
class Job:
    """One batch as plain, picklable data: a scenario, a policy and the rows of the vector env."""

    scenario: dict  #: Scenario.to_dict()
    controller: str  #: policy name (or a controller YAML path) for make_policy
    seeds: np.ndarray  #: (N,) seed of each row
    ic: np.ndarray  #: (N,) index into the scenario's initial conditions; -1 for sweep rows
    q0: np.ndarray  #: (N, 2) [rad]
    dq0: np.ndarray  #: (N, 2) [rad/s]
    sweep_e0: np.ndarray  #: (N,) [rad] the sweep's initial error; nan for leaderboard rows
    trace_rows: np.ndarray  #: rows whose time series are kept for the figures (first seed of each q0)
    settle_threshold_deg: float  #: [deg] settling band
    train_seed: int | None = None  #: a trained agent's training seed (make_policy(..., seed=k)); None: fixed
    track_limit: float | None = None  #: [N m] an effort track's actuator limit (smc_gym.tracks.deploy); None: none
    #: further per-row reset options of the rows (a held-out split's p (N, 5) and reference); None: q0, dq0 only
    options: dict | None = None
    #: a held-out split's episodes: ref_seed, start (N,) int, family (N,) str (smc_gym.leaderboard.heldout); None
    episodes: dict | None = None
    batch: int = 0  #: index of this job's batch among its split's batches (several while the env takes one reference)
    #: an agent's training seeds stacked in this one batch (row blocks in this order: :func:`_stacked`); None: one seed
    stack: tuple[int, ...] | None = None
    row_train_seeds: np.ndarray | None = None  #: (N,) each row's training seed (a stacked job); None: train_seed

    @property
    def scenario_name(self) -> str:
        return str(self.scenario["name"])

    @property
    def key(self) -> tuple[str, str]:
        return self.scenario_name, self.controller

    @property
    def cache_key(self) -> tuple[str, str, int | None]:
        """:attr:`key` and the training seed (None for a fixed controller)."""
        return self.scenario_name, self.controller, self.train_seed

    @property
    def cost(self) -> int:
        """Rows x steps: the planner runs the largest jobs first."""
        sc = self.scenario
        return len(self.seeds) * max(1, round(sc["horizon"] / sc["dt"]))

    def build(self):
        """(Scenario, env, policy): from the planning process's cache when there, else rebuilt."""
        stacked = self.stack is not None
        cached = _BUILT.pop(self.cache_key, None) if self.episodes is None and not stacked else None  # else built here
        if cached is not None:
            return cached
        sc = Scenario.from_dict(self.scenario)
        env = make_env(sc, len(self.seeds))
        make = _under_limit(policy_api()[1], self.track_limit)
        if not stacked:
            return sc, env, make(self.controller, env, **_seed_kw(self.train_seed))
        from ..policies.agents import StackedAgentPolicy

        sizes = [int(np.count_nonzero(self.row_train_seeds == k)) for k in self.stack]
        return sc, env, StackedAgentPolicy([make(self.controller, env, seed=int(k)) for k in self.stack], sizes)


def _seed_kw(train_seed: int | None) -> dict:
    return {} if train_seed is None else {"seed": int(train_seed)}


def _under_limit(make_policy, limit: float | None):
    """``make_policy`` deploying every policy under an effort track's actuator limit (smc_gym.tracks.deploy)."""
    if limit is None:
        return make_policy
    from ..tracks import deploy

    return lambda name, env, **kw: deploy(make_policy(name, env, **kw), limit, name)


#: (scenario, controller, train seed) -> (Scenario, env, policy) built while planning; forked workers inherit it
_BUILT: dict[tuple[str, str, int | None], tuple] = {}


@dataclass(frozen=True)
class PlanRequest:
    """What the user asked for (the CLI's flags); ``seeds`` None: each scenario's own."""

    scenarios: tuple[str, ...] | None = None  #: names or YAML paths; None: every shipped scenario
    controllers: tuple[str, ...] | None = None  #: policy names; None: every known policy
    seeds: int | None = None  #: runs per initial condition, overriding every scenario
    seed_base: int = 0
    horizon: float | None = None  #: [s] override of every scenario's horizon
    settle_threshold_deg: float = 0.5  #: [deg]
    tau_max: float | None = None  #: [N m] an effort track's limit: every scenario's tau_max, every agent's cap
    splits: tuple[str, ...] = ()  #: held-out splits run for every policy (smc_gym.leaderboard.splits.SPLIT_NAMES)


@dataclass
class Plan:
    request: PlanRequest
    scenarios: list  #: [Scenario]
    controllers: list  #: [str] policies that run
    skipped: list  #: [(name, reason)]
    jobs: list  #: [Job]
    seeds: dict  #: scenario name -> seeds per initial condition
    config_hash: str
    bounds: dict = field(default_factory=dict)  #: controller -> (T1 (2,), T2 (2,)) where finite
    train_seeds: dict = field(default_factory=dict)  #: controller -> int, the default (deployed) training seed
    agent_seeds: dict = field(default_factory=dict)  #: controller -> tuple of every training seed that runs
    settings: dict = field(default_factory=dict)

    @property
    def seed_base(self) -> int:
        return self.request.seed_base

    @property
    def settle_threshold_deg(self) -> float:
        return self.request.settle_threshold_deg


def seeds_for(scenario: Scenario, cli_seeds: int | None) -> int:
    """Seeds per initial condition: the command line's, else the scenario's, else :data:`DEFAULT_SEEDS`."""
    if cli_seeds is not None:
        return cli_seeds
    return scenario.evaluation.seeds or DEFAULT_SEEDS


def batch_rows(scenario: Scenario, n_seeds: int, seed_base: int, reference0=None):
    """(seeds, ic, q0, dq0, sweep_e0, trace_rows) of the scenario's batch. ``reference0`` = (q_d(0),
    dq_d(0)) is needed for the settling sweep (default: the scenario's reference at t = 0)."""
    ics = [tuple(c) for c in scenario.evaluation.initial_conditions] or [tuple(scenario.q0)]
    q0 = np.repeat(np.array(ics, dtype=np.float64), n_seeds, axis=0)
    ic = np.repeat(np.arange(len(ics)), n_seeds)
    dq0 = np.tile(np.array(scenario.dq0, dtype=np.float64), (len(q0), 1))
    sweep = np.full(len(q0), np.nan)
    if scenario.evaluation.settling_sweep:
        qd0, dqd0 = reference0 if reference0 is not None else _reference0(scenario)
        e0 = np.array(SWEEP_ERRORS)
        q0 = np.vstack([q0, qd0 + e0[:, None]])
        dq0 = np.vstack([dq0, np.tile(dqd0, (len(e0), 1))])
        ic = np.concatenate([ic, np.full(len(e0), -1)])
        sweep = np.concatenate([sweep, e0])
    seeds = seed_base + np.arange(len(q0))
    trace_rows = np.arange(len(ics)) * n_seeds
    return seeds, ic, q0, dq0, sweep, trace_rows


def _reference0(scenario: Scenario):
    """(q_d(0), dq_d(0)) [rad, rad/s] from the scenario's reference (exact, what the env observes at t = 0)."""
    from ..references import make_reference, reference_columns

    qd = np.asarray(reference_columns(make_reference(scenario.reference), 0.0), dtype=np.float64)
    return qd[0:2], qd[2:4]


def _jsonable(v: Any) -> Any:
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return _jsonable(dataclasses.asdict(v))
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    return repr(v)


def _describe_policy(policy) -> Any:
    """A JSON-able description of a policy's configuration, for the config hash."""
    cfg = getattr(policy, "config", None)
    if cfg is not None and hasattr(cfg, "to_dict"):
        return _jsonable(cfg.to_dict())
    if cfg is not None:
        return _jsonable(cfg)
    return {"type": f"{type(policy).__module__}.{type(policy).__qualname__}",
            "path": Path(os.fspath(policy.path)).name if getattr(policy, "path", None) else None}  # no machine path


def _bound(policy):
    """(T1, T2) [s] per joint, the policy's fixed-time bound where it states a finite one
    (``policy.fixed_time_bound()``, :class:`smc_gym.control.base.BasePolicy`); else None."""
    ask = getattr(policy, "fixed_time_bound", None)
    bound = ask() if callable(ask) else None
    if bound is None:
        return None
    T1, T2 = (np.asarray(b, dtype=np.float64) for b in bound)
    return T1, T2


def _train_seed(policy) -> int | None:
    v = getattr(policy, "train_seed", None)
    return int(v) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) else None


def _check_request(req: PlanRequest) -> None:
    if req.seeds is not None and not 1 <= req.seeds <= MAX_SEEDS:
        raise EvalError(f"--seeds={req.seeds}: allowed 1..{MAX_SEEDS}")
    if not 0 <= req.seed_base <= 2**31 - 1:
        raise EvalError(f"--seed={req.seed_base}: allowed 0..2147483647")
    if not (math.isfinite(req.settle_threshold_deg) and req.settle_threshold_deg > 0):
        raise EvalError(f"--settle-threshold={req.settle_threshold_deg}: must be a finite angle > 0 deg")
    if req.horizon is not None and not math.isfinite(req.horizon):
        raise EvalError(f"--horizon={req.horizon}: must be finite")
    if req.tau_max is not None and not (math.isfinite(req.tau_max) and req.tau_max > 0):
        raise EvalError(f"tau_max={req.tau_max}: must be a finite torque > 0 N m")
    bad = [s for s in req.splits if s not in SPLIT_NAMES]
    if bad or len(set(req.splits)) != len(req.splits):
        raise EvalError(f"--splits: {bad[0] + ': unknown split' if bad else 'a split is given twice'}; allowed: "
                        f"{', '.join(SPLIT_NAMES)}, or none")


def _load_scenarios(req: PlanRequest) -> list[Scenario]:
    names = list(req.scenarios) if req.scenarios is not None else scenario_names()
    if not names:
        raise EvalError("no scenarios: configs/scenarios/ is empty and --scenarios was not given")
    overrides = {} if req.horizon is None else {"horizon": req.horizon}
    if req.tau_max is not None:
        overrides["tau_max"] = (req.tau_max, req.tau_max)
    scenarios, seen = [], set()
    for name in names:
        sc = load_scenario(name, **overrides)
        if sc.name in seen:
            raise EvalError(f"--scenarios: scenario {sc.name!r} given twice")
        seen.add(sc.name)
        scenarios.append(sc)
    clash = sorted(seen & {*req.splits, HELDOUT_BATCH} if req.splits else set())
    if clash:
        raise EvalError(f"--scenarios: scenario {clash[0]!r} has the name of a held-out split, whose rows results.csv "
                        f"names so; rename it or pass --splits none")
    return scenarios


def _is_path(name: str) -> bool:
    """A controller YAML path or an agent folder (a folder with agent.json or seed-<k>/agent.json)."""
    return Path(name).suffix in (".yaml", ".yml") or Path(name).is_dir()


def _wanted(req: PlanRequest, known: Sequence[str]) -> list[str]:
    wanted = list(req.controllers) if req.controllers is not None else list(known)
    for name in wanted:
        if name not in known and not _is_path(name):
            raise EvalError(f"--controllers: unknown controller {name!r}; known: {', '.join(known)}; or a controller "
                            "YAML path or an agent folder")
    if len(set(wanted)) != len(wanted):
        raise EvalError("--controllers: a controller is given twice")
    return wanted


def _build(name: str, sc: Scenario, n: int, make_policy, train_seed: int | None = None, unavailable=()):
    """(env, policy); a policy that cannot be built is an EvalError naming it (a missing agent's
    ``unavailable`` error passes through: the caller skips it). Plugins are trusted code, but whatever
    their factory raises ends in one line."""
    env = make_env(sc, n)
    try:
        return env, make_policy(name, env, **_seed_kw(train_seed))
    except unavailable:
        env.close()
        raise
    except (ConfigError, ValueError) as exc:
        env.close()
        raise EvalError(f"controller {name!r}: {exc}") from None
    except Exception as exc:  # a plugin's factory (or a damaged agent file) failing in its own way
        env.close()
        raise EvalError(f"controller {name!r}: building it failed: {type(exc).__name__}: {exc}") from None


def _agent_folder(name: str) -> Path:
    """Where agent ``name``'s seed folders are: the folder itself when ``name`` is a path to one, else
    ``smc_gym.policies.agents.AGENTS_DIR/<name>`` (read at call time)."""
    from ..policies import agents as deploy

    return Path(name) if Path(name).is_dir() else Path(deploy.AGENTS_DIR) / str(name)


def trained_seeds(name: str, default: int) -> tuple[int, ...]:
    """Every training seed of agent ``name`` (its folder: :func:`_agent_folder`), or ``(default,)`` when
    it has no folder there (an agent deployed from elsewhere). An entry named ``seed-*`` that is not a
    seed (a non-canonical name such as ``seed-01``, a seed folder without agent.json) is an EvalError
    naming it: the agent runs with every training seed or not at all, never with a silent subset."""
    from ..policies import agents as deploy

    folder = _agent_folder(name)
    seeds = deploy.agent_seeds(folder)
    if default not in seeds:
        return (default,)
    problems = deploy.seed_folder_problems(folder)
    if problems:
        raise EvalError(f"agent {name!r}: in {folder.name}/, {problems[0]}"
                        + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
    return tuple(seeds)


def _build_all(name: str, scenarios: list, rows: dict, make_policy, seeds: Sequence = (None,), unavailable=()) -> dict:
    """(scenario name, train seed or None for the default) -> (Scenario, env, policy), for every scenario."""
    return {(sc.name, k): (sc, *_build(name, sc, len(rows[sc.name][0]), make_policy, k, unavailable))
            for k in seeds for sc in scenarios}


def _build_seeds(name: str, scenarios: list, rows: dict, make_policy, seeds: Sequence, unavailable) -> dict:
    """:func:`_build_all` for an agent's other training seeds: one that cannot be deployed is an EvalError
    naming its folder (dropping it would bias the agent's mean over seeds)."""
    try:
        return _build_all(name, scenarios, rows, make_policy, seeds, unavailable)
    except unavailable as exc:
        raise EvalError(f"{' '.join(str(exc).split())} (a training seed of {name!r} that cannot be deployed; "
                        "fix or remove its seed folder)") from None


def build_plan(req: PlanRequest, notice: Callable[[str], Any] = print,
               precheck: Callable[[list[Job]], Any] | None = None) -> Plan:
    """Validate everything and build every env and policy once; raises EvalError / ConfigError.
    ``precheck`` sees one job per (scenario, policy name) before anything is built (the memory budget
    refuses a study there that could not even be built); the caller checks the full plan after."""
    _check_request(req)
    scenarios = _load_scenarios(req)
    names_fn, make_policy, unavailable = policy_api()
    make_policy = _under_limit(make_policy, req.tau_max)
    known = names_fn()
    wanted = _wanted(req, known)
    seeds = {sc.name: seeds_for(sc, req.seeds) for sc in scenarios}
    rows = {sc.name: batch_rows(sc, seeds[sc.name], req.seed_base) for sc in scenarios}
    if precheck is not None:
        precheck([Job(sc.to_dict(), name, *rows[sc.name], req.settle_threshold_deg) for name in wanted for sc in scenarios])
    _BUILT.clear()
    proto = _protocol() if req.splits else None
    split_rows = split_batches(proto, req.splits, req.horizon) if req.splits else []
    jobs, skipped, runnable, bounds, descriptions, train_seeds, all_seeds = [], [], [], {}, {}, {}, {}
    for name in wanted:
        try:
            built = _build_all(name, scenarios, rows, make_policy, unavailable=unavailable)
        except unavailable as exc:
            skipped.append((name, str(exc).splitlines()[0] if str(exc) else type(exc).__name__))
            notice(f"notice: skipping {name}: {skipped[-1][1]}")
            continue
        policy = built[(scenarios[0].name, None)][2]
        descriptions[name], bounds[name], train_seeds[name] = _describe_policy(policy), _bound(policy), _train_seed(policy)
        runnable.append(name)
        if train_seeds[name] is None:
            run_seeds: tuple = (None,)
        else:
            run_seeds = all_seeds[name] = trained_seeds(name, train_seeds[name])
            built.update(_build_seeds(name, scenarios, rows, make_policy, [k for k in run_seeds if k != train_seeds[name]],
                                      unavailable))
            if len(run_seeds) > 1:
                descriptions[name] = {"default": descriptions[name], "train_seeds": list(run_seeds)}
        if len(run_seeds) > 1 and _stackable([built[(scenarios[0].name, None if k == train_seeds[name] else k)][2]
                                              for k in run_seeds]):
            jobs += [_stacked(Job(sc.to_dict(), name, *rows[sc.name], req.settle_threshold_deg, train_seeds[name],
                                  req.tau_max), run_seeds) for sc in scenarios]
            jobs += [_stacked(_split_job(b, i, name, req, train_seeds[name]), run_seeds) for i, b in enumerate(split_rows)]
            continue
        for k in run_seeds:
            for sc in scenarios:
                sc_env_policy = built[(sc.name, None if k == train_seeds[name] else k)]
                _BUILT[(sc.name, name, k)] = sc_env_policy
                jobs.append(Job(sc.to_dict(), name, *rows[sc.name], req.settle_threshold_deg, k, req.tau_max))
            jobs += [_split_job(b, i, name, req, k) for i, b in enumerate(split_rows)]
    if not runnable:
        raise EvalError("no controller to run" + (" (all were skipped)" if skipped else "")
                        + ("" if req.controllers is not None else f"; known: {', '.join(known)}"))
    settings = {"seeds": seeds, "seed_base": req.seed_base, "settle_threshold_deg": req.settle_threshold_deg,
                "horizon_override": req.horizon, "sweep_errors_rad": list(SWEEP_ERRORS)}
    if proto is not None:  # the held-out episodes (the protocol's content is recorded with its sha256 in provenance.json)
        settings["heldout"] = declaration(proto, req.splits)
    blob = json.dumps({"scenarios": {sc.name: _jsonable(sc.to_dict()) for sc in scenarios},
                       "controllers": {n: descriptions[n] for n in runnable}, "evaluator": settings},
                      sort_keys=True, separators=(",", ":"))
    return Plan(req, scenarios, runnable, skipped, jobs, seeds, hashlib.sha256(blob.encode()).hexdigest(),
                {k: v for k, v in bounds.items() if v is not None}, {k: v for k, v in train_seeds.items() if v is not None},
                all_seeds, settings)


def _protocol():
    """configs/protocol.yaml (smc_gym.protocol), whose splits the held-out rows run."""
    from ..protocol import load_protocol

    return load_protocol()


def _stackable(policies: Sequence) -> bool:
    """An agent's seeds can share one batch (:class:`~smc_gym.policies.agents.StackedAgentPolicy`): every
    seed an AgentPolicy with the same residual base."""
    from ..policies.agents import AgentPolicy

    return (all(isinstance(p, AgentPolicy) for p in policies)
            and len({(p.config.residual, p.base is None) for p in policies}) == 1)


def _tile(value: Any, n: int, blocks: Sequence[np.ndarray]) -> Any:
    """A per-row value of ``n`` rows (an array or a list with a leading axis n) taken at each block's rows, in
    order; anything else (one value for every row) as it is."""
    if isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == n:
        return np.concatenate([value[b] for b in blocks])
    if isinstance(value, (list, tuple)) and len(value) == n:
        return [value[i] for b in blocks for i in b]
    return value


def _stacked(job: Job, seeds: Sequence[int]) -> Job:
    """``job`` (of the default training seed ``job.train_seed``) for every training seed in ``seeds`` as one
    batch: a block of rows per seed, in order; the default seed's block has every row (its settling-sweep rows
    and traces), the others only the leaderboard rows (what :func:`smc_gym.leaderboard.run.merge_seeds` keeps
    of a per-seed job). Each row keeps its reset seed, options and episode, so each block equals that seed's
    own job row by row."""
    n = len(job.seeds)
    ranked = np.flatnonzero(job.ic >= 0)
    blocks = [np.arange(n) if k == job.train_seed else ranked for k in seeds]
    offset = sum(len(b) for b in blocks[:list(seeds).index(job.train_seed)])  # the default block's first row
    return dataclasses.replace(
        job, seeds=_tile(job.seeds, n, blocks), ic=_tile(job.ic, n, blocks), q0=_tile(job.q0, n, blocks),
        dq0=_tile(job.dq0, n, blocks), sweep_e0=_tile(job.sweep_e0, n, blocks), trace_rows=job.trace_rows + offset,
        options=None if job.options is None else {k: _tile(v, n, blocks) for k, v in job.options.items()},
        episodes=None if job.episodes is None else {k: _tile(v, n, blocks) for k, v in job.episodes.items()},
        stack=tuple(int(k) for k in seeds),
        row_train_seeds=np.concatenate([np.full(len(b), int(k), dtype=np.int64) for b, k in zip(blocks, seeds, strict=True)]))


def _split_job(b: SplitBatch, i: int, name: str, req: PlanRequest, train_seed: int | None) -> Job:
    """The job of one held-out batch: row r reset with seed BASE + its episode index; no trace rows."""
    n = len(b.index)
    sc = b.scenario if req.tau_max is None else b.scenario.with_overrides(tau_max=(req.tau_max, req.tau_max))  # a track's
    return Job(sc.to_dict(), name, req.seed_base + b.index, b.index.copy(), b.q0, b.dq0, np.full(n, np.nan),
               np.zeros(0, dtype=np.int64), req.settle_threshold_deg, train_seed, req.tau_max, b.options, b.episodes, i)


def select_tracks(text: str | None) -> tuple[Track, ...]:
    """The tracks --tracks asks for: none (None, the default: the tracks re-run every scenario set, more
    than doubling the run's time), every track ('all'), a YAML file's, or the named ones."""
    if text is None or text.strip() == "none":
        return ()
    if Path(text.strip()).suffix in (".yaml", ".yml"):
        return load_tracks(text.strip())
    tracks = load_tracks()
    if text.strip() == "all":
        return tracks
    by_name = {t.name: t for t in tracks}
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    if not names:
        raise EvalError("expected a comma-separated list of names, got an empty one")
    for name in names:
        if name not in by_name:
            raise EvalError(f"--tracks: unknown track {name!r}; known: {', '.join(by_name)}, or all, a YAML path, or none")
    if len(set(names)) != len(names):
        raise EvalError("--tracks: a track is given twice")
    return tuple(by_name[n] for n in names)


def track_request(req: PlanRequest, plan: Plan, track: Track) -> tuple[PlanRequest | None, set[str]]:
    """(the request that runs ``track``'s scenarios of ``plan`` and the main run's held-out splits under its
    limit, or None when nothing needs to run; the scenarios (:data:`HELDOUT_BATCH` for the splits' batch) whose
    fixed controllers' main-run results are the track's as they are). Where the
    limit is every one of those scenarios' own tau_max, a fixed controller runs exactly as in the main run, so
    only the trained agents (whose action scale the track sets) run again."""
    names = list(req.scenarios) if req.scenarios is not None else scenario_names()
    mine = [(n, sc) for n, sc in zip(names, plan.scenarios, strict=True) if sc.name in track.scenarios]
    if not mine:
        return None, set()
    # the held-out splits of the main run under the track's limit too (their rows' track = its name), so that
    # the test split is ranked at one actuator for every policy; their batch counts as one more scenario
    limits = [tuple(sc.tau_max) for _, sc in mine]
    if req.splits:
        limits.append(tuple(_protocol().base.tau_max))
    same = all(lim == (track.tau_max, track.tau_max) for lim in limits)
    controllers = [c for c in plan.controllers if not same or c in plan.train_seeds]
    reuse = ({sc.name for _, sc in mine} | ({HELDOUT_BATCH} if req.splits else set())) if same else set()
    if not controllers:
        return None, reuse
    return dataclasses.replace(req, scenarios=tuple(n for n, _ in mine), controllers=tuple(controllers),
                               tau_max=float(track.tau_max)), reuse
