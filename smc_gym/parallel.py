"""Process control for the CLIs: fan-out over worker processes or Ray that fails fast when a worker dies,
SIGTERM/SIGHUP handled like Ctrl-C, and one wrapper that turns the project's errors into one line.

Usage::

    from smc_gym.parallel import add_backend_arguments, cli_main, run_tasks, session

    def work(job):                       # module level, so Ray (and spawn) can import it
        return simulate(job)

    results = run_tasks(work, jobs_list, jobs=2)                      # local processes (default)
    results = run_tasks(work, jobs_list, jobs=2, backend="ray")       # a local Ray instance, 2 CPUs
    results = run_tasks(work, jobs_list, backend="ray", address="ray://head:10001")  # a cluster

    with session("ray", jobs=2):         # several fan-outs on one Ray instance (tune: one per batch)
        for batch in batches:
            run_tasks(work, batch, backend="ray")

    add_backend_arguments(parser)        # --backend local|ray, --address ADDR
    if __name__ == "__main__":
        sys.exit(cli_main(main))         # main() -> int; exit codes below

:func:`run_tasks` returns ``[fn(x) for x in items]``, in the order of ``items``, whatever the backend:

- ``backend="local"``, ``jobs=1`` (or one item): in this process, in order.
- ``backend="local"``, ``jobs>1``: ``min(jobs, len(items))`` worker processes (``fork`` on Linux, so
  ``items`` and ``fn`` are inherited and need not pickle; results must pickle), items handed out in
  the order given (put the longest first). A worker that dies (SIGKILL, the OOM killer, ``os._exit``,
  a segfault) is noticed at once through its process sentinel and raises :class:`WorkerDied` naming the
  item it ran and the signal or exit status; an exception in ``fn`` is re-raised in the parent with
  the worker's traceback as its cause. On any error, Ctrl-C or :class:`Terminated`, every worker is
  stopped (SIGTERM, then SIGKILL after 2 s) before the exception propagates. Workers ignore SIGINT
  (the parent stops them: one message, not one traceback per process) and, on Linux, receive SIGKILL
  if the parent dies, so no orphan keeps computing.
- ``backend="ray"``: each item one Ray task (``max_retries=0``: a dead Ray worker is a
  :class:`WorkerDied`, not a silent rerun). ``address=None`` starts a local instance with
  ``num_cpus=jobs`` and no dashboard (shut down afterwards unless a :func:`session` or the caller
  already started Ray); an address connects to an existing cluster. ``fn`` and ``items`` must pickle;
  ``fn`` must not depend on state set in the driver (e.g. ``torch.set_num_threads``: set it inside
  ``fn``), then results equal the local backend's. Ray is optional: without it, ``--backend ray`` is a
  one-line :class:`~smc_gym.config_io.ConfigError` saying ``pip install "smc-gym[ray]"``.

``progress=True`` shows a tqdm bar on stderr (never stdout); a callable is called as
``progress(done, total)`` after each item.

:func:`cli_main` exit statuses: 0 (or what ``main`` returns); 2 with ``error: <one line>`` on stderr for
every :class:`~smc_gym.errors.UserError` (:class:`~smc_gym.config_io.ConfigError`,
:class:`~smc_gym.output.OutputError`, :class:`WorkerDied`, ...) and for a disk that cannot take the
outputs (ENOSPC, EDQUOT, EROFS, EIO); 130 with ``interrupted`` for Ctrl-C; 128 + N with ``terminated by
SIGTERM`` (143) or SIGHUP (129), also with Ray (its handler, installed by ``ray.init``, is replaced by
ours again). An ``--address`` that takes no connection within :data:`RAY_CONNECT_S` is one line.
"""
from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import traceback
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.connection import wait

from .config_io import ConfigError
from .errors import UserError

BACKENDS = ("local", "ray")
RAY_MISSING = 'the Ray backend needs Ray: pip install "smc-gym[ray]"'
RAY_CONNECT_S = 10.0  #: [s] longest wait for a Ray cluster at --address to take a connection
_STOP_GRACE_S = 2.0  #: [s] from SIGTERM to SIGKILL when stopping workers
#: [s] longest the parent blocks in one wait. A signal can be delivered to any thread of the process (numba,
#: torch and tqdm start threads); the main thread, blocked in a wait that the signal did not interrupt, runs
#: the Python handler only when it wakes: it must wake often, or a SIGTERM would wait for the next result.
_WAKE_S = 0.2


class WorkerDied(UserError, RuntimeError):
    """A worker process (local or Ray) died before returning its item's result."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived; raised in the main thread like KeyboardInterrupt for SIGINT."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum

    def __str__(self) -> str:
        return f"terminated by {signal.Signals(self.signum).name}"


class _RemoteTraceback(Exception):
    def __init__(self, tb: str):
        super().__init__(tb)
        self.tb = tb

    def __str__(self) -> str:
        return self.tb


# --- signals --------------------------------------------------------------------------------------
#: the signal number that ended this run, once :func:`terminate_as_interrupt`'s handler fired
_terminated: int | None = None


@contextlib.contextmanager
def signal_handlers(signums: Sequence[int], handler) -> Iterator[dict | None]:
    """Inside the block, ``handler`` handles ``signums``; after it, the earlier handlers again. Yields
    the earlier handlers by signal number; outside the main thread (where signals cannot be handled)
    a no-op that yields None."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield None
        return
    old = {s: signal.signal(s, handler) for s in signums}
    try:
        yield old
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextlib.contextmanager
def terminate_as_interrupt(signums: Sequence[int] = (signal.SIGTERM, signal.SIGHUP)) -> Iterator[None]:
    """Inside the block, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread (as SIGINT
    raises KeyboardInterrupt), so ``finally`` blocks run: workers stop, staging is removed. Further
    such signals during that cleanup are ignored. Outside the main thread this is a no-op.

    Python runs a signal handler at the next bytecode of the main thread, which may be inside a
    finalizer (``__del__``, a gc callback): an exception raised there is printed and dropped. So the
    signal is also recorded, and the fan-out's wait loops re-raise it (:func:`raise_if_terminated`)."""
    global _terminated

    def handler(signum, frame):
        global _terminated
        if _terminated is not None:
            return
        _terminated = signum
        raise Terminated(signum)

    old = None
    try:
        with signal_handlers(signums, handler) as old:
            yield
    finally:
        if old is not None:
            _terminated = None


def raise_if_terminated() -> None:
    """Raise :class:`Terminated` if a SIGTERM/SIGHUP came (its first raise may have been dropped)."""
    if _terminated is not None:
        raise Terminated(_terminated)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def cli_main(main: Callable[[], int | None], stream=None) -> int:
    """Run a CLI's ``main()`` under :func:`terminate_as_interrupt`; returns the exit status: ``main``'s,
    2 with one line for a :class:`~smc_gym.errors.UserError` or a disk that cannot take the outputs
    (full, over quota, read-only, I/O error), 130 for Ctrl-C, 128 + N for signal N, argparse's status for
    ``--help`` and ``--version``. Other exceptions (bugs) keep their traceback. Every tool's ``main(argv)``
    runs through it, so ``smc-gym X`` and ``python -m smc_gym.X`` behave alike; nesting is harmless."""
    from .errors import disk_error

    stream = stream or sys.stderr
    try:
        with terminate_as_interrupt():
            try:
                status = main()
            except KeyboardInterrupt as exc:  # Ray turns our Terminated into a KeyboardInterrupt
                if not isinstance(exc, Terminated) and _terminated is not None:
                    raise Terminated(_terminated) from None
                raise
        return 0 if status is None else int(status)
    except Terminated as exc:
        print(str(exc), file=stream)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print("interrupted", file=stream)
        return 130
    except UserError as exc:
        print(f"error: {_one_line(exc)}", file=stream)
        return 2
    except SystemExit as exc:  # argparse's --help and --version, or a main that calls sys.exit
        if exc.code is None or isinstance(exc.code, int):
            return exc.code or 0
        print(exc.code, file=stream)
        return 1
    except OSError as exc:
        message = disk_error(exc)
        if message is None:
            raise
        print(f"error: {message}", file=stream)
        return 2


# --- local workers --------------------------------------------------------------------------------
def _describe(item, describe: Callable | None) -> str:
    if describe is not None:
        return str(describe(item))
    text = repr(item)
    return text if len(text) <= 80 else text[:77] + "..."


def _how(exitcode: int | None) -> str:
    if exitcode is None:
        return "unknown status"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = "?"
        hint = ": killed, e.g. by the out-of-memory killer" if -exitcode == signal.SIGKILL else ""
        return f"signal {-exitcode}, {name}{hint}"
    return f"exit status {exitcode}"


def _die_with_parent() -> None:
    """Linux: have the kernel SIGKILL this process when its parent dies (no orphans after a SIGKILL)."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1


def _worker_main(conn, fn, items) -> None:
    """One worker: receive (index, item) until None; send (index, ok, result or (exception, traceback))."""
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        idx, item = msg
        try:
            result = fn(items[idx] if items is not None else item)
            conn.send((idx, True, result))
        except Exception as exc:
            tb = traceback.format_exc()
            try:
                conn.send((idx, False, (exc, tb)))
            except Exception:  # the exception does not pickle
                conn.send((idx, False, (RuntimeError(f"{type(exc).__name__}: {exc}"), tb)))


def _stop(procs) -> None:
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(_STOP_GRACE_S)
        if p.is_alive():
            p.kill()
            p.join()


def _run_local(fn, items: list, jobs: int, tick, describe, start_method: str | None) -> list:
    ctx = multiprocessing.get_context(start_method or ("fork" if sys.platform.startswith("linux") else "spawn"))
    inherit = ctx.get_start_method() == "fork"
    n = len(items)
    results: list = [None] * n
    procs, conns = [], []
    pending = iter(range(n))
    running: dict[int, int | None] = {}  # worker -> index it runs (None: idle / told to stop)
    try:
        for w in range(min(jobs, n)):
            parent_end, child_end = ctx.Pipe()
            p = ctx.Process(target=_worker_main, args=(child_end, fn, items if inherit else None),
                            name=f"smc-gym-worker-{w}", daemon=True)
            p.start()
            child_end.close()
            procs.append(p)
            conns.append(parent_end)

        def hand_out(w: int) -> None:
            idx = next(pending, None)
            running[w] = idx
            with contextlib.suppress(OSError):  # a worker that just died: its sentinel reports it
                conns[w].send(None if idx is None else (idx, None if inherit else items[idx]))

        for w in range(len(procs)):
            hand_out(w)
        done = 0
        while done < n:
            ready = wait([c for w, c in enumerate(conns) if running.get(w) is not None]
                         + [p.sentinel for w, p in enumerate(procs) if running.get(w) is not None], timeout=_WAKE_S)
            raise_if_terminated()
            for w in range(len(procs)):
                if running.get(w) is None:
                    continue
                conn, proc = conns[w], procs[w]
                if conn not in ready and proc.sentinel not in ready:
                    continue
                try:
                    has_msg = conn.poll()
                    msg = conn.recv() if has_msg else None
                except (EOFError, OSError):
                    msg = None
                if msg is None:
                    proc.join(1.0)
                    raise WorkerDied(f"worker running {_describe(items[running[w]], describe)} died "
                                     f"({_how(proc.exitcode)})")
                idx, ok, payload = msg
                if not ok:
                    exc, tb = payload
                    raise exc from _RemoteTraceback(tb)
                results[idx] = payload
                done += 1
                tick(idx, payload)
                hand_out(w)
        return results
    finally:
        _stop(procs)
        for c in conns:
            c.close()


# --- Ray ------------------------------------------------------------------------------------------
def _import_ray():
    try:
        import ray
    except ImportError:
        raise ConfigError(RAY_MISSING) from None
    return ray


def _check_address(address: str) -> None:
    """A ConfigError within :data:`RAY_CONNECT_S` when ``address`` (``HOST:PORT`` or ``ray://HOST:PORT``)
    takes no TCP connection; Ray itself would retry for minutes. ``auto`` and other forms go to Ray."""
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit() or "/" in host:
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=RAY_CONNECT_S).close()
    except OSError as exc:
        raise ConfigError(f"--address {address}: no Ray cluster there ({exc.strerror or type(exc).__name__}; "
                          f"tried {RAY_CONNECT_S:g} s); start one with `ray start --head` or give --address auto") from None


def _ray_init(ray, jobs: int, address: str | None) -> bool:
    """Start or connect to Ray unless it is running; returns True if this call started it. Ray installs
    its own SIGTERM handler in ``ray.init``: ours (:func:`terminate_as_interrupt`) is put back."""
    if ray.is_initialized():
        return False
    kw = dict(include_dashboard=False, log_to_driver=False, logging_level="WARNING")
    if address is None:
        kw["num_cpus"] = jobs
    else:
        _check_address(address)
        os.environ.setdefault("RAY_gcs_rpc_server_connect_timeout_s", str(int(RAY_CONNECT_S)))
    import threading

    main_thread = threading.current_thread() is threading.main_thread()
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)} if main_thread else {}
    try:
        ray.init(address=address, **kw)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ConfigError(f"--address {address}: cannot start or reach Ray ({_one_line(exc)})") from None
    except SystemExit:  # a SIGTERM during ray.init ran Ray's handler (sys.exit) before ours was back
        raise Terminated(signal.SIGTERM) from None
    finally:
        for s, h in saved.items():
            if h is not None:
                signal.signal(s, h)
    return True


@contextlib.contextmanager
def session(backend: str = "local", jobs: int = 1, address: str | None = None) -> Iterator[None]:
    """Keep one backend up for several :func:`run_tasks` calls (Ray starts once, not per call)."""
    _check_backend(backend, jobs)
    if backend != "ray":
        yield
        return
    ray = _import_ray()
    owned = _ray_init(ray, jobs, address)
    try:
        yield
    finally:
        if owned:
            ray.shutdown()


def _ray_call(fn, item):
    return fn(item)


def _run_ray(fn, items: list, jobs: int, address, tick, describe) -> list:
    ray = _import_ray()
    from ray import exceptions as rex

    owned = _ray_init(ray, jobs, address)
    remote = ray.remote(num_cpus=1, max_retries=0)(_ray_call)
    left: list = []
    try:
        fn_ref = ray.put(fn)
        refs = [remote.remote(fn_ref, item) for item in items]
        index = {r: i for i, r in enumerate(refs)}
        results: list = [None] * len(items)
        left = list(refs)
        while left:
            ready, left = ray.wait(left, num_returns=1, timeout=_WAKE_S)  # wakes for signals too
            raise_if_terminated()
            for r in ready:
                i = index[r]
                try:
                    results[i] = ray.get(r)
                except rex.RayTaskError as exc:  # fn raised: re-raise what it raised
                    cause = getattr(exc, "cause", None)
                    raise (cause if isinstance(cause, BaseException) else exc) from None
                except rex.RayError as exc:  # worker crashed, killed (OOM), node lost, ...
                    raise WorkerDied(f"Ray worker running {_describe(items[i], describe)} died "
                                     f"({type(exc).__name__}: {_one_line(exc)[:200]})") from None
                tick(i, results[i])
        return results
    finally:
        for r in left:  # only unfinished tasks: cancelling a finished one trips a check in Ray 2.x
            with contextlib.suppress(Exception):
                ray.cancel(r, force=True)
        if owned:
            ray.shutdown()


def add_backend_arguments(parser) -> None:
    """``--backend`` and ``--address``, the same in every CLI that fans out (``--jobs`` is the CLI's own)."""
    parser.add_argument("--backend", default="local", choices=BACKENDS,
                        help='where the runs go: local processes or Ray (pip install "smc-gym[ray]") (default: local)')
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="with --backend ray: an existing cluster (e.g. auto, ray://HEAD:10001); "
                             "default: a local Ray instance with --jobs CPUs")


# --- the fan-out ----------------------------------------------------------------------------------
def _check_backend(backend: str, jobs: int) -> None:
    if backend not in BACKENDS:
        raise ConfigError(f"--backend {backend}: unknown; allowed: {', '.join(BACKENDS)}")
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise ConfigError(f"--jobs {jobs}: must be an integer >= 1")


def run_tasks(fn: Callable, items: Sequence, *, jobs: int = 1, backend: str = "local", address: str | None = None,
              progress: bool | Callable[[int, int], None] | None = None, describe: Callable | None = None,
              desc: str = "runs", start_method: str | None = None,
              on_result: Callable[[int, object], None] | None = None) -> list:
    """``[fn(x) for x in items]`` on the chosen backend, in the order of ``items`` (see the module doc).

    ``describe(item)`` names an item in :class:`WorkerDied` messages (default: its repr, cut to 80
    characters); ``desc`` labels the progress bar; ``start_method`` overrides the local backend's
    multiprocessing start method (default ``fork`` on Linux, ``spawn`` elsewhere); ``on_result(index,
    result)`` is called in the parent as each item finishes, in completion order (an exception it raises
    stops the fan-out like a failed item)."""
    _check_backend(backend, jobs)
    if backend == "local" and address is not None:
        raise ConfigError("--address is only used with --backend ray")
    items = list(items)
    bar = None
    if progress is True:
        from tqdm import tqdm

        bar = tqdm(total=len(items), desc=desc, unit="run", file=sys.stderr, dynamic_ncols=True, leave=False)
    count = [0]

    def tick(index: int, result) -> None:
        if on_result is not None:
            on_result(index, result)
        count[0] += 1
        if bar is not None:
            bar.update()
        elif callable(progress):
            progress(count[0], len(items))

    try:
        if backend == "ray":
            return _run_ray(fn, items, jobs, address, tick, describe)
        if jobs == 1 or len(items) <= 1:
            out = []
            for i, item in enumerate(items):
                out.append(fn(item))
                tick(i, out[-1])
                raise_if_terminated()
            return out
        return _run_local(fn, items, jobs, tick, describe, start_method)
    finally:
        if bar is not None:
            bar.close()


_BLAS_SYMBOLS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
                 "openblas_set_num_threads")


def _openblas():
    """(set, get) of the OpenBLAS numpy loaded (its threads), or None where it is another BLAS."""
    import ctypes

    try:
        with open("/proc/self/maps", encoding="utf-8") as f:
            paths = sorted({ln.split()[-1] for ln in f if "openblas" in ln.lower() and ln.split()[-1].startswith("/")})
    except OSError:  # pragma: no cover - not Linux
        return None
    for path in paths:
        lib = ctypes.CDLL(path)
        for name in _BLAS_SYMBOLS:
            if hasattr(lib, name):
                get = name.replace("set_num_threads", "get_num_threads")
                return getattr(lib, name), getattr(lib, get) if hasattr(lib, get) else None
    return None


def blas_threads(n: int | None) -> int | None:
    """Set OpenBLAS's threads to ``n`` (None: leave them); returns the number before, None without OpenBLAS.
    A batch runs its matrix products (an agent's layers, n rows x width) on one thread: from 32 rows on
    OpenBLAS would start its threads per product, and on shared cores their spinning took 40x the CPU time
    of one thread (a 36-row ppo batch: 78 s instead of 2 s CPU). One thread also makes the float32 sums
    the same on every machine (with threads they depend on how many; below 32 rows OpenBLAS used one anyway)."""
    global _BLAS
    if _BLAS is False:
        _BLAS = _openblas()
    if _BLAS is None:
        return None
    set_, get = _BLAS
    before = int(get()) if get is not None else None
    if n is not None:
        set_(int(n))
    return before


_BLAS = False  #: not looked up yet; then (set, get) or None


@contextlib.contextmanager
def single_thread() -> Iterator[None]:
    """Run the block on one torch thread and one OpenBLAS thread (:func:`blas_threads`), restoring both
    after: a batch's matrix products (an agent's layers) then cost the same CPU time on shared cores and
    give the same float32 sums on every machine."""
    torch = sys.modules.get("torch")
    torch_before = torch.get_num_threads() if torch is not None else None
    if torch is not None:
        torch.set_num_threads(1)
    blas = blas_threads(1)
    try:
        yield
    finally:
        if blas is not None:
            blas_threads(blas)
        if torch is not None:
            torch.set_num_threads(torch_before)
