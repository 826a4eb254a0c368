r"""The study core: one Optuna driver under every search (controller gains, RL hyperparameters).

A search plugs in a *space* (:class:`Space`): what a trial samples, how a batch of candidates is
evaluated and which constraints decide whether an evaluated candidate is feasible. The core does the
rest, the same for every space:

* Storage: ``DIR/study.db`` (SQLite, write-ahead log); a run on an existing DIR loads the study and adds
  trials; the sampler is seeded with ``seed + trials already in the study`` (modulo 2^32), so a resumed
  run does not replay the first run's draws (:func:`seeded_study`).
* Trial 0 of a new study is the space's starting point (enqueued, user attr ``start``), evaluated alone.
* Batches: ``batch`` trials are asked at once, the space samples them (:meth:`Space.suggest`), evaluates
  the valid ones in one call (:meth:`Space.evaluate`), and each is told with its :class:`Outcome`
  (:meth:`Space.feasible`: state, objective values, constraints ``c <= 0`` passed to Optuna with
  ``trial.set_constraint``, user attrs). ``timeout`` [s] starts no batch after that much wall time.
* Objectives: a space declares one or more :class:`Objective` (user attr, trials.csv column, direction);
  several make a multi-objective study (Optuna ``directions``; NSGA-II's constrained domination reads
  the same constraints). trials.csv carries every objective; front.csv the non-dominated feasible
  COMPLETE trials (:func:`front`); the best trial is the feasible COMPLETE one lowest (highest when
  maximized) in the first objective, lowest number on ties (:func:`best_trial`).
* ``memory=True`` (the gain study, either sampler) runs the batches on an in-memory copy of the study
  (:class:`_Mirror`): ask, suggest and tell write nothing to SQLite, and each told batch is added to
  study.db in one transaction, so study.db never holds a RUNNING trial of such a run (a run killed
  mid-batch loses that batch; a rerun resumes after the last told one; a study with trials enqueued by
  hand (WAITING) runs on study.db instead, so they are asked first). The sampler sees the same trials
  in the same order, so its draws are those of a run that writes every suggest and tell to SQLite; a
  space whose workers report to study.db (the RL search's pruner) runs with ``memory=False``.
* Ownership: a run holds ``DIR/study.lock`` (an exclusive ``flock``, released by the kernel when the
  process ends) for its whole life, so a RUNNING trial belongs to the run holding the lock; a second run
  on the same DIR is refused with one line. On open every RUNNING trial is stale (its run was killed
  between ``ask`` and ``tell``) and is told FAIL with :data:`STALE_REASON`; on every exit of a run
  (error, dead worker, Ctrl-C, signal, storage fault) every asked, untold trial is told FAIL with the
  reason (``rejected``, ``worker died``, ``interrupted``, ``storage error``, ``error``). So no RUNNING
  trial reaches trials.csv, best.yaml or the sampler.
* Storage faults (a locked, non-SQLite, other-version or unwritable study.db, a full disk) are a
  :class:`TuneError` naming study.db, never a traceback. Time inside ask, evaluate and tell [s] is summed
  in the study's user attr ``time_s``, the run's wall time in ``wall_s``.
* Outputs (:func:`smc_gym.tuning.report.write_outputs`): trials.csv, front.csv (multi-objective
  studies), best.yaml (the space's text of the best trial) and the figures, as one output set.
"""
from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from smc_gym.config_io import ConfigError

__all__ = [
    "LOCK_NAME",
    "SAMPLERS",
    "STALE_REASON",
    "Candidate",
    "Interrupted",
    "Objective",
    "Outcome",
    "Space",
    "TuneError",
    "best_trial",
    "fail_running",
    "front",
    "make_sampler",
    "require_optuna",
    "run",
    "seeded_study",
    "storage_errors",
    "storage_fault",
    "storage_url",
    "study_lock",
    "trial_seed",
]

LOCK_NAME = "study.lock"  #: the file in DIR whose flock a live run holds
STALE_REASON = "stale: its run ended before telling it (killed?); failed on the next open"
SEED_MODULUS = 2**32  #: sampler seeds are taken modulo this (numpy's seed range)
SAMPLERS = ("tpe", "nsga2")  #: the samplers of :func:`make_sampler`
PHASES = ("ask", "evaluate", "tell")  #: the parts of a batch timed in the study's user attr ``time_s``
OPTUNA_MISSING = 'Optuna is not installed: pip install "smc-gym[tune]"'


class TuneError(ConfigError):
    """Bad input to a study (one line: the value and what is allowed); the CLIs exit 2."""


class Interrupted(Exception):
    """Ctrl-C (or a signal) during a study: the asked trials were told FAIL, the completed ones are kept.
    ``args`` = (message, study)."""


@dataclass(frozen=True)
class Objective:
    """One objective of a study: the user attr holding its value, its trials.csv column, its direction."""

    attr: str  #: user attr of the trial ("rmse_deg")
    column: str  #: trials.csv column ("rmse_deg", "peak_torque_Nm")
    direction: str = "minimize"  #: "minimize" or "maximize"


@dataclass
class Candidate:
    """One asked trial: the space's sampled values and the config they make (None: rejected, ``reason``)."""

    trial: Any
    values: dict[str, Any] = field(default_factory=dict)
    config: Any = None
    reason: str = ""


@dataclass
class Outcome:
    """How an evaluated (or rejected) candidate is told: ``state`` COMPLETE (with ``values``, one per
    objective), PRUNED or FAIL; ``constraints`` {name: c} (feasible when every c <= 0); user ``attrs``."""

    state: str
    values: list[float] | None = None
    constraints: dict[str, float] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        return self.state == "COMPLETE" and all(c <= 0 for c in self.constraints.values())


class Space(Protocol):
    """What a study searches (the one concept a search plugs into the core; see the module docstring)."""

    objectives: tuple[Objective, ...]  #: one or more; the first decides the best trial
    columns: tuple[str, ...]  #: trials.csv columns after number, state and the objectives

    def start_params(self) -> dict[str, Any]:
        """The Optuna parameters of the starting point (the study's trial 0)."""

    def suggest(self, cands: list[Candidate]) -> None:
        """Sample each candidate on its trial: set ``values`` and ``config`` (or ``reason``: rejected)."""

    def evaluate(self, cands: list[Candidate]) -> list[Any]:
        """One result per candidate (each has a config), the batch in one call."""

    def feasible(self, cand: Candidate, result: Any) -> Outcome:
        """The outcome of ``cand`` (``result`` None: rejected before evaluation)."""

    def row(self, trial) -> list[str]:
        """The trial's trials.csv cells of :attr:`columns`."""

    def best_yaml(self, study) -> str | None:
        """best.yaml's text (None: no best trial)."""


def require_optuna() -> None:
    """TuneError (one line naming the extra) unless Optuna can be imported."""
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise TuneError(OPTUNA_MISSING) from None


def _storage(path: Path):
    """Optuna's SQLite storage of ``path`` in write-ahead-log mode with ``synchronous=NORMAL``: a commit
    appends to the log instead of syncing the database file, which makes the many small writes of a
    study (every suggest, attribute and tell) several times cheaper. A killed run keeps every committed
    trial (the log is replayed on the next open); only a power loss may drop the last commits."""
    import sqlite3

    import optuna
    from sqlalchemy import event

    try:
        with sqlite3.connect(path) as con:
            con.execute("PRAGMA journal_mode=WAL")  # persistent: a property of the database file
        con.close()
    except sqlite3.Error as exc:
        raise TuneError(f"{path}: not a usable SQLite study ({exc})") from None
    try:
        storage = optuna.storages.RDBStorage(f"sqlite:///{path}")
    except RuntimeError as exc:  # Optuna's table-schema version check (a study.db of another Optuna)
        raise TuneError(f"{path}: not a usable study ({_one_line(exc)})") from None
    event.listen(storage.engine, "connect", lambda dbapi, _record: dbapi.execute("PRAGMA synchronous=NORMAL"))
    storage.engine.dispose()  # connections opened while creating the tables: reopened with the pragma
    return storage


def _study_db(out: str | Path) -> Path:
    """The SQLite file of a study folder: ``<out>/study.db`` (absolute)."""
    return Path(out).resolve() / "study.db"


def storage_url(out: str | Path) -> str:
    """The Optuna storage of a study folder: SQLite ``<out>/study.db``."""
    return f"sqlite:///{_study_db(out)}"


def _one_line(exc: BaseException) -> str:
    text = str(getattr(exc, "orig", None) or exc)  # sqlalchemy: the driver's message, without the SQL
    return " ".join(text.split())[:300] or type(exc).__name__


def storage_errors() -> tuple[type[BaseException], ...]:
    """The exceptions of a storage fault (SQLite, SQLAlchemy, Optuna's storage layer)."""
    import sqlite3

    import optuna
    import sqlalchemy.exc

    return sqlite3.Error, sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError


def storage_fault(out: str | Path, exc: BaseException) -> TuneError:
    """The one-line TuneError of storage fault ``exc`` on ``out/study.db`` (Optuna's wrapper: its cause)."""
    import optuna

    if isinstance(exc, optuna.exceptions.StorageInternalError):
        exc = exc.__cause__ or exc.__context__ or exc
    return TuneError(f"{_study_db(out)}: storage error ({_one_line(exc)})")


#: resolved lock path -> [fd, depth] of the study locks this process holds
_HELD: dict[Path, list[int]] = {}


@contextlib.contextmanager
def study_lock(out: str | Path) -> Iterator[None]:
    """Hold ``out/study.lock`` (exclusive flock) for the block: this run owns the study's RUNNING trials.
    Re-entrant within a process; held by another process: a TuneError (one line), the run is refused."""
    import fcntl
    import stat

    path = Path(out).resolve() / LOCK_NAME
    held = _HELD.get(path)
    if held is not None:
        held[1] += 1
        try:
            yield
        finally:
            held[1] -= 1
        return
    try:  # O_NONBLOCK: a FIFO planted as study.lock must not hang the open
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise TuneError(f"{path}: cannot open the study lock ({exc.strerror or exc})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise TuneError(f"{path}: the study lock is not a regular file; remove it")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise TuneError(f"--out {out}: another run is using this study (it holds {LOCK_NAME}); "
                            "wait for it to end or use another --out") from None
        _HELD[path] = [fd, 1]
        try:
            yield
        finally:
            del _HELD[path]
    finally:
        os.close(fd)  # releases the flock



def fail_running(study, reason: str) -> int:
    """Tell every RUNNING trial of ``study`` FAIL with user attr ``reason`` (call only under the study
    lock: then no live run owns them); returns how many."""
    import optuna
    from optuna.trial import TrialState

    running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    for t in running:
        optuna.trial.Trial(study, t._trial_id).set_user_attr("reason", reason)
        study.tell(t.number, state=TrialState.FAIL)
    return len(running)



def trial_seed(seed: int, n: int) -> int:
    """The sampler seed of a run that starts with ``n`` trials in the study: ``seed + n`` modulo 2^32
    (numpy's range; equal to ``seed + n`` whenever that fits, so every earlier study replays)."""
    return (int(seed) + int(n)) % SEED_MODULUS



def make_sampler(sampler: str, seed: int, population: int, **tpe):
    """The Optuna sampler named ``sampler`` (one of SAMPLERS) seeded ``seed``: TPE (multivariate,
    constant liar, ``tpe`` further arguments) or NSGA-II with ``population_size = population``."""
    import optuna

    if sampler == "nsga2":
        return optuna.samplers.NSGAIISampler(population_size=population, seed=seed)
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True, **tpe)



def _insert_trials(study, trials) -> None:
    """Add finished ``trials`` (numbered on from the study's last trial) to ``study``'s SQLite storage in
    one transaction with one multi-row insert per table: what ``study.add_trials`` stores (state, dates,
    value, params, user and system attrs), without its per-parameter queries (about 50 ms a trial)."""
    import json

    from optuna.distributions import distribution_to_json
    from optuna.storages._rdb import models
    from optuna.storages._rdb.storage import _create_scoped_session
    from sqlalchemy import insert

    rdb = getattr(study._storage, "_backend", study._storage)
    with _create_scoped_session(rdb.scoped_session) as session:
        models.StudyModel.find_or_raise_by_id(study._study_id, session, for_update=True)
        rows = [models.TrialModel(study_id=study._study_id, number=t.number, state=t.state,
                                  datetime_start=t.datetime_start, datetime_complete=t.datetime_complete)
                for t in trials]
        session.add_all(rows)
        session.flush()  # the trial ids
        values, params, user, system = [], [], [], []
        for t, row in zip(trials, rows, strict=True):
            for k, v in enumerate(t.values or ()):
                stored, kind = models.TrialValueModel.value_to_stored_repr(v)
                values.append(dict(trial_id=row.trial_id, objective=k, value=stored, value_type=kind))
            for name, v in t.params.items():
                dist = t.distributions[name]
                params.append(dict(trial_id=row.trial_id, param_name=name, param_value=dist.to_internal_repr(v),
                                   distribution_json=distribution_to_json(dist)))
            user += [dict(trial_id=row.trial_id, key=k, value_json=json.dumps(v)) for k, v in t.user_attrs.items()]
            system += [dict(trial_id=row.trial_id, key=k, value_json=json.dumps(v)) for k, v in t.system_attrs.items()]
        for model, data in ((models.TrialValueModel, values), (models.TrialParamModel, params),
                            (models.TrialUserAttributeModel, user), (models.TrialSystemAttributeModel, system)):
            if data:
                session.execute(insert(model), data)


@contextlib.contextmanager
def _timed(clock: dict[str, float], phase: str) -> Iterator[None]:
    """Add the block's wall time [s] to ``clock[phase]``."""
    t = time.perf_counter()
    try:
        yield
    finally:
        clock[phase] += time.perf_counter() - t


def seeded_study(out: str | Path, name: str, seed: int, n_existing: int | None = None, pruner=None,
                 sampler: str = "tpe", population: int = 32, directions: Sequence[str] = ("minimize",), **tpe):
    """Study ``name`` in ``out/study.db`` (created if absent, else loaded: a rerun resumes it) with
    ``directions`` (one per objective) and a sampler (:func:`make_sampler`, TPE by default) seeded
    ``seed + trials already in the study`` (modulo 2^32); ``tpe`` are further TPESampler arguments. Stale
    RUNNING trials (a killed run's) are failed first. Storage faults and other directions than the
    stored study's are a TuneError."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with study_lock(out):
        try:
            study = optuna.create_study(storage=_storage(_study_db(out)), study_name=name, directions=list(directions),
                                        load_if_exists=True, pruner=pruner)
            stored = [d.name.lower() for d in study.directions]
            if stored != list(directions):
                raise TuneError(f"--out {out}: its study has objectives {', '.join(stored)}; this run asks for "
                                f"{', '.join(directions)}: use a new --out")
            fail_running(study, STALE_REASON)
            n = len(study.get_trials(deepcopy=False)) if n_existing is None else n_existing
        except storage_errors() as exc:
            raise storage_fault(out, exc) from None
    study.sampler = make_sampler(sampler, trial_seed(seed, n), population, **tpe)
    return study


def _first(t) -> float:
    """A trial's first objective as a number to minimize (sign-flipped when maximized: see :func:`_signs`)."""
    return float(t.values[0])


def _signs(study) -> np.ndarray:
    """+1 per minimized objective, -1 per maximized one."""
    return np.array([1.0 if d.name == "MINIMIZE" else -1.0 for d in study.directions])


def _feasible_complete(study) -> list:
    from optuna.trial import TrialState

    return [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
            if t.user_attrs.get("feasible", True)]


def best_trial(study):
    """The feasible COMPLETE trial best in the first objective (lowest number on ties), or None. A trial
    without user attr ``feasible`` (a space without constraints) is feasible."""
    ok = _feasible_complete(study)
    sign = _signs(study)[0]
    return min(ok, key=lambda t: (sign * _first(t), t.number)) if ok else None


def front(study) -> list:
    """The non-dominated feasible COMPLETE trials, by number: no other such trial is at least as good in
    every objective and better in one (the directions respected)."""
    ok = _feasible_complete(study)
    if not ok:
        return []
    f = np.array([t.values for t in ok], dtype=float) * _signs(study)
    le = (f[:, None, :] <= f[None, :, :]).all(axis=2)  # le[j, i]: j at least as good as i everywhere
    lt = (f[:, None, :] < f[None, :, :]).any(axis=2)
    dominated = (le & lt).any(axis=0)
    return sorted((t for t, d in zip(ok, dominated, strict=True) if not d), key=lambda t: t.number)


def _close(study, pending: list[Candidate], reason: str) -> None:
    """Tell every asked, untold trial FAIL with ``reason``, and any other RUNNING trial too (one asked or
    popped when the run was interrupted: under the study lock every RUNNING trial is this run's)."""
    from optuna.trial import TrialState

    for c in pending:
        c.trial.set_user_attr("reason", c.reason or reason)
        study.tell(c.trial, state=TrialState.FAIL)
    pending.clear()
    fail_running(study, reason)


def _close_quietly(study, pending: list[Candidate], reason: str, mirror: list | None = None) -> None:
    """:func:`_close`, when the storage itself may be failing: what cannot be told stays RUNNING, and the
    next open fails it (stale). With a ``mirror`` (:class:`_Mirror`, in a list) the asked trials are its
    in-memory study's: told FAIL there, then written to ``study`` with the rest of the mirror."""
    try:
        if mirror:
            _close(mirror[0].memory, pending, reason)
            mirror[0].flush()
        _close(study, pending, reason)
    except (Exception, KeyboardInterrupt):  # a full disk, a second Ctrl-C: the next open repairs
        pass


class _Mirror:
    """An in-memory copy of ``study`` (same trials, same sampler) that a population sampler's batches run
    on: ask, suggest and tell cost no SQLite write; :meth:`flush` adds the finished trials to ``study``
    (one transaction), after every batch, so ``study.db`` holds every told batch and never a RUNNING
    trial (a run killed mid-batch loses that batch only; a rerun resumes from the last flush)."""

    def __init__(self, study):
        import optuna
        from optuna.trial import TrialState

        self.study = study
        self.memory = optuna.create_study(storage=optuna.storages.InMemoryStorage(), sampler=study.sampler,
                                          study_name=study.study_name, directions=study.directions)
        done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL))
        if len(done) != len(study.get_trials(deepcopy=False)):  # the trial numbers must match the copy's
            raise TuneError(f"study {study.study_name!r}: has waiting trials; use a new --out")
        for t in done:  # as stored, unvalidated (a rejected hand-enqueued trial may hold a value off its range)
            self.memory._storage.create_new_trial(self.memory._study_id, template_trial=t)
        self.written = len(done)

    def flush(self) -> None:
        new = self.memory.get_trials(deepcopy=False)[self.written:]
        if new:
            _insert_trials(self.study, new)
        self.written += len(new)


def _ask(study, space: Space, n: int, pending: list[Candidate]) -> None:
    """Ask ``n`` trials, each appended to ``pending`` as soon as it exists (so Ctrl-C can close it), then
    let the space sample them."""
    batch = []
    for _ in range(n):
        cand = Candidate(study.ask())
        pending.append(cand)
        batch.append(cand)
    space.suggest(batch)


def _tell(study, space: Space, cand: Candidate, result: Any) -> None:
    from optuna.trial import TrialState

    out = space.feasible(cand, result)
    t = cand.trial
    for k, v in out.attrs.items():
        t.set_user_attr(k, v)
    for k, c in out.constraints.items():  # the constrained samplers read these (c <= 0: feasible)
        t.set_constraint(k, c)
    if out.state == "COMPLETE":
        if out.constraints:
            t.set_user_attr("feasible", out.feasible)
        study.tell(t, out.values if len(out.values) > 1 else out.values[0])
    else:
        if out.state == "PRUNED" and out.constraints:
            t.set_user_attr("feasible", False)
        study.tell(t, state=TrialState[out.state])


def _finished(study, cand: Candidate):
    """The told trial of ``cand`` as a FrozenTrial, from the storage's cache (``study.trials`` would copy
    every trial of the study, per trial told)."""
    return study._storage.get_trial(cand.trial._trial_id)


def _batches(study, space: Space, remaining: int, batch: int, pending: list[Candidate], on_trial, clock, mirror,
             memory: bool, timeout: float | None, t0: float) -> None:
    """Ask, evaluate, tell until ``remaining`` trials are done (or ``timeout`` [s] since ``t0``)."""
    from optuna.trial import TrialState

    target = study
    if memory and remaining > 0 and not study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
        mirror.append(_Mirror(study))  # (trials enqueued by hand are asked from study.db, one write each)
        target = mirror[0].memory
    while remaining > 0 and (timeout is None or time.perf_counter() - t0 < timeout):
        with _timed(clock, "ask"):
            _ask(target, space, min(batch, remaining), pending)
        valid = [c for c in pending if c.config is not None]
        with _timed(clock, "evaluate"):
            results = space.evaluate(valid) if valid else []
        by_id = {id(c): r for c, r in zip(valid, results, strict=True)}
        while pending:
            c = pending[0]
            with _timed(clock, "tell"):
                _tell(target, space, c, by_id.get(id(c)))
            pending.pop(0)
            remaining -= 1
            if on_trial:
                on_trial(_finished(target, c))
        if mirror:
            with _timed(clock, "tell"):
                mirror[0].flush()


def _start(study, space: Space, pending: list[Candidate], on_trial) -> int:
    """Trial 0 of a new study: the starting point, enqueued (unless a killed run enqueued it) and
    evaluated alone; returns the trials done (0 or 1)."""
    from optuna.trial import TrialState

    if any(t.user_attrs.get("start") and t.state != TrialState.WAITING for t in study.get_trials(deepcopy=False)):
        return 0
    waiting = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
    if not any(t.user_attrs.get("start") for t in waiting):
        study.enqueue_trial(space.start_params(), user_attrs={"start": True})
    _batches(study, space, 1, 1, pending, on_trial, dict.fromkeys(PHASES, 0.0), [], False, None, 0.0)
    return 1


def run(study, space: Space, trials: int, out: str | Path, batch: int = 32, memory: bool = False,
        on_trial: Callable[[Any], None] | None = None, timeout: float | None = None, jobs_session=None):
    """Add ``trials`` trials to ``study`` (opened by :func:`seeded_study` on ``out``) in batches of ``batch``,
    under the study lock; returns ``study``. ``memory``: run the batches on an in-memory mirror (a
    population sampler); ``jobs_session``: a context manager kept open around the batches (a backend
    session). Raises TuneError on a dead worker or a storage fault, Interrupted on Ctrl-C or a signal
    (the study stays consistent: every asked trial is told on every exit path)."""
    from smc_gym.parallel import WorkerDied

    with study_lock(out):
        pending: list[Candidate] = []
        clock = dict.fromkeys(PHASES, 0.0)
        mirror: list[_Mirror] = []  #: set by _batches when the batches run on an in-memory mirror
        t0 = time.perf_counter()
        try:
            with jobs_session or contextlib.nullcontext():
                done = _start(study, space, pending, on_trial)
                _batches(study, space, trials - done, batch, pending, on_trial, clock, mirror, memory, timeout, t0)
        except TuneError:
            _close_quietly(study, pending, "rejected", mirror)
            raise
        except WorkerDied as exc:
            _close_quietly(study, pending, "worker died", mirror)
            raise TuneError(_one_line(exc)) from None
        except KeyboardInterrupt:
            _close_quietly(study, pending, "interrupted", mirror)
            msg = f"interrupted: {len(study.get_trials(deepcopy=False))} trials kept in {Path(out) / 'study.db'}"
            raise Interrupted(msg, study) from None
        except storage_errors() as exc:
            _close_quietly(study, pending, "storage error", mirror)
            raise storage_fault(out, exc) from None
        except BaseException:
            _close_quietly(study, pending, "error", mirror)
            raise
        finally:
            with contextlib.suppress(Exception):  # the study's wall time [s], kept in study.db only
                study.set_user_attr("wall_s", float(study.user_attrs.get("wall_s", 0.0)) + time.perf_counter() - t0)
                spent = study.user_attrs.get("time_s", {})
                study.set_user_attr("time_s", {k: float(spent.get(k, 0.0)) + v for k, v in clock.items()})
    return study
