"""All-or-nothing replacement of a CLI's set of output files in a folder, also under SIGKILL at any instant.

Usage::

    from smc_gym.output import OutputSet, OutputError

    out = OutputSet(args.out, tool="evaluate", targets=["results.csv", "leaderboard.md", "figures/"])
    # the constructor validated --out (one-line OutputError); do the long work now, then:
    with out:                                  # recovers an interrupted earlier run, makes the staging
        out.write_text("results.csv", csv_text)
        make_figures(..., out.path("figures"))  # any file written under out.dir is part of the new set
        out.commit()                           # the new set replaces the old one; without it: nothing changes

    python -m smc_gym.output recover DIR [--tool evaluate]   # finish or undo an interrupted commit now

The new set is written into ``DIR/.<tool>-staging-<random>/files/``. :meth:`OutputSet.commit`, holding an
exclusive ``flock`` on DIR (so two runs never commit at once):

1. checks every target (no target is a directory, no parent is a file, every folder is writable) and
   raises a one-line :class:`OutputError` with DIR untouched if one fails;
2. fsyncs the staged files and writes ``COMMIT`` (the list of new files, the old files to delete and the
   new manifest) atomically into the staging folder: **the point of no return**;
3. moves the new files into DIR (``os.replace``: each name is the old or the new file, never a partial
   one; files in sub-folders first, top-level ones last), deletes the files of the old set that are not
   in the new one, and replaces ``DIR/.smc-gym-<tool>.json`` (the manifest: each file of the set and its
   sha256) last;
4. deletes ``COMMIT``, then the staging folder.

The old set is what the manifest lists (or, in a folder from before manifests, the existing files
matching ``legacy``); files matching ``keep`` stay in the set even when not rewritten. Other files in DIR
are never touched. A folder named in ``units`` (e.g. an agent's ``seed-0``) is installed whole: the old
folder, whatever it holds, and the staged one swap names in one step (Linux ``renameat2``
``RENAME_EXCHANGE``; elsewhere two renames, which recovery completes), so a reader finds the old folder
or the new one, never a mix and never none. ``manifest=False`` keeps no manifest (the set is what is
staged; nothing else is deleted). Every :class:`OutputSet` entry (and :func:`recover`) first finishes a
``COMMIT``-ed staging folder whose run died (roll forward) and deletes one without ``COMMIT`` (roll
back); a run that is alive holds an ``flock`` on its staging folder and is left alone.

Crafted folders: every name read from a ``COMMIT`` plan or a manifest is checked like a run's own
names (relative, no ``..``, no NUL, inside DIR also after resolving symlinked folders) and every staged
file must be a regular file; plan, manifest and ``LOCK`` are opened without following symlinks and
without blocking (a FIFO never hangs a run). A staging folder or manifest that fails is *corrupt*: it
is renamed to ``.<tool>-corrupt-<random>`` (nothing in it is run or deleted), one line on stderr says
so, and the run goes on.

What a reader sees: outside a commit, exactly one run's complete set, as listed in the manifest. During
the few milliseconds of step 3 (or after a SIGKILL there, until the next run or ``recover``), single
files are always whole, but a reader of several files may see some new beside some old; a reader that
needs a consistent set checks :func:`verify` (the files against the manifest), or takes a shared
``flock`` on DIR and recovers first. The guarantee tested: after a SIGKILL at any step of a commit and
a recovery, DIR holds exactly the old set or exactly the new set.
"""
from __future__ import annotations

import contextlib
import ctypes
import errno
import fnmatch
import hashlib
import json
import os
import secrets
import shutil
import signal
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path, PurePosixPath

from .errors import UserError

_HOOK = None  #: tests only: called with each commit step's name (fault injection)
_PSEUDO_FS = ("/proc", "/sys", "/dev")
_MAX_PLAN_BYTES = 64 << 20  #: [bytes] largest COMMIT plan or manifest read
_EXCHANGE = True  #: tests only: False forces the two-rename install of units


class OutputError(UserError, RuntimeError):
    """The output folder cannot take the outputs; the message (one line) says which path and why."""


class _Corrupt(Exception):
    """A staging folder or manifest that no run of this module wrote; the message says what is wrong."""


def _step(name: str) -> None:
    if _HOOK is not None:
        _HOOK(name)


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


def manifest_name(tool: str) -> str:
    return f".smc-gym-{tool}.json"


def staging_prefix(tool: str) -> str:
    return f".{tool}-staging-"


# --- validation -----------------------------------------------------------------------------------
def _writable(d: Path) -> str | None:
    """None if folder ``d`` can be written into, else why not. Root bypasses permission bits, so a folder
    without any write bit counts as read-only for root too (it was made so on purpose)."""
    try:
        st = d.stat()
    except OSError as exc:
        return _why(exc)
    if not stat.S_ISDIR(st.st_mode):
        return "not a directory"
    if st.st_mode & 0o222 == 0 or not os.access(d, os.W_OK | os.X_OK):
        return f"read-only (mode {stat.S_IMODE(st.st_mode):04o})"
    try:
        if os.statvfs(d).f_flag & os.ST_RDONLY:
            return "on a read-only file system"
    except OSError:
        pass
    return None


def _existing_ancestor(p: Path) -> Path:
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _bad_name(rel: object, tool: str | None = None) -> str | None:
    """Why ``rel`` cannot name a file of an output set (None: it can): it must be a non-empty relative
    POSIX name without ``..``, NUL or blank parts, and not the tool's own staging or manifest."""
    if not isinstance(rel, str) or not rel.strip("/"):
        return "not a file name"
    if "\0" in rel:
        return "contains NUL"
    parts = PurePosixPath(rel).parts
    if PurePosixPath(rel).is_absolute():
        return "absolute"
    if ".." in parts:
        return "contains .."
    if any(not part.strip() for part in parts):
        return "a blank part"
    if tool is not None and parts[0].startswith((staging_prefix(tool), manifest_name(tool))):
        return "the tool's own bookkeeping"
    return None


def _escapes(root: Path, rel: str) -> bool:
    """True if the folder of ``root / rel`` is not inside ``root`` once symlinks are resolved."""
    base, parent = root.resolve(), (root / rel).parent.resolve()
    return parent != base and base not in parent.parents


def _check_target(out: Path, rel: str, flag: str) -> None:
    """``rel`` (a file, or a folder if it ends with "/") can be created or replaced under ``out``."""
    why = _bad_name(rel)
    if why:
        raise OutputError(f"{flag} {out}: {rel!r} is not a valid output name ({why})")
    is_dir = rel.endswith("/")
    target = out / rel.rstrip("/")
    for parent in reversed(target.relative_to(out).parents):
        q = out / parent
        if q.exists() and not q.is_dir():
            raise OutputError(f"{flag} {out}: {q} exists and is not a directory")
    if is_dir:
        if target.exists() and not target.is_dir():
            raise OutputError(f"{flag} {out}: {target} exists and is not a directory")
        folder = target
    else:
        if target.is_dir():
            raise OutputError(f"{flag} {out}: {target} is a directory, where the file {rel} must go")
        folder = target.parent
    why = _writable(_existing_ancestor(folder))
    if why:
        raise OutputError(f"{flag} {out}: {_existing_ancestor(folder)} is {why}")


def check_out_dir(path: str | os.PathLike, targets: Iterable[str] = (), flag: str = "--out") -> Path:
    """Validate an output folder before any work: DIR is a folder (or can be made one) that is writable,
    and each target name (``"name"`` a file, ``"name/"`` a folder) can be replaced. Creates nothing;
    returns DIR as a Path; raises a one-line :class:`OutputError`."""
    if str(path).strip() == "" or any(not part.strip() for part in Path(path).parts):
        raise OutputError(f"{flag} {str(path)!r}: empty or blank; give a folder (e.g. {flag} results)")
    out = Path(path)
    resolved = out.resolve()
    for pseudo in _PSEUDO_FS:
        if resolved == Path(pseudo) or Path(pseudo) in resolved.parents:
            if not (pseudo == "/dev" and Path("/dev/shm") in (resolved, *resolved.parents)):
                raise OutputError(f"{flag} {path}: {pseudo} is a kernel file system, not a place for outputs")
    if out.exists() and not out.is_dir():
        raise OutputError(f"{flag} {path}: exists and is not a directory")
    anc = _existing_ancestor(out)
    if not anc.is_dir():
        raise OutputError(f"{flag} {path}: {anc} exists and is not a directory")
    why = _writable(anc)
    if why:
        raise OutputError(f"{flag} {path}: {anc} is {why}")
    for rel in targets:
        _check_target(out, rel, flag)
    return out


# --- the protocol ---------------------------------------------------------------------------------
def _fsync(path: Path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _open_regular(path: Path) -> int:
    """A read-only fd of regular file ``path``: never follows a symlink, never blocks on a FIFO;
    _Corrupt for anything but a regular file (FileNotFoundError passes through)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
    except FileNotFoundError:
        raise
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.ENXIO, errno.EISDIR):
            raise _Corrupt(f"{path.name} is not a regular file") from None
        raise
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise _Corrupt(f"{path.name} is not a regular file")
    return fd


def _read_regular(path: Path) -> str:
    """The UTF-8 text of regular file ``path`` (see :func:`_open_regular`), at most _MAX_PLAN_BYTES."""
    fd = _open_regular(path)
    try:
        if os.fstat(fd).st_size > _MAX_PLAN_BYTES:
            raise _Corrupt(f"{path.name} is larger than {_MAX_PLAN_BYTES} bytes")
        chunks = []
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
    finally:
        os.close(fd)
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError:
        raise _Corrupt(f"{path.name} is not UTF-8 text") from None


def _read_json(path: Path) -> object:
    text = _read_regular(path)
    try:
        return json.loads(text)
    except ValueError:
        raise _Corrupt(f"{path.name} is not JSON") from None


def _set_aside(out: Path, path: Path, tool: str, why: str) -> str:
    """Rename corrupt ``path`` (a staging folder or a manifest) in DIR to ``.<tool>-corrupt-<random>``."""
    while True:
        dest = out / f".{tool}-corrupt-{secrets.token_hex(4)}"
        if not os.path.lexists(dest):
            break
    os.rename(path, dest)
    return f"set aside corrupt {path.name} as {dest.name} ({why}); nothing in it was run"


@contextlib.contextmanager
def _signals_deferred(signums=(signal.SIGINT, signal.SIGTERM, signal.SIGHUP)) -> Iterator[None]:
    """Hold SIGINT/SIGTERM/SIGHUP until the block ends, then act on the first one that came (its
    earlier handler runs: KeyboardInterrupt, Terminated, or the default action), so Ctrl-C or a
    ``timeout`` never stops a commit between its steps; SIGKILL still can, which recovery covers.
    Outside the main thread signals cannot be handled there anyway: a no-op."""
    from .parallel import signal_handlers

    pending: list[int] = []
    old = None
    try:
        with signal_handlers(signums, lambda signum, frame: pending.append(signum)) as old:
            yield
    finally:
        if pending:
            first, handler = pending[0], old[pending[0]]
            if callable(handler):
                handler(first, None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), first)


@contextlib.contextmanager
def _locked(path: Path, exclusive: bool = True, blocking: bool = True, regular: bool = False) -> Iterator[bool]:
    """flock on a file or folder for the block; yields False if non-blocking and held elsewhere.
    ``regular``: ``path`` must be a regular file (a staging folder's LOCK; else _Corrupt)."""
    import fcntl

    fd = _open_regular(path) if regular else os.open(path, os.O_RDONLY)
    try:
        flags = (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | (0 if blocking else fcntl.LOCK_NB)
        try:
            fcntl.flock(fd, flags)
        except BlockingIOError:
            yield False
            return
        yield True
    finally:
        os.close(fd)  # releases the lock


def _order(rels: Iterable[str]) -> list[str]:
    """Files in sub-folders first (figures before the tables that cite them), then by name."""
    return sorted(rels, key=lambda r: ("/" not in r, r))


def _under(rel: str, units: Iterable[str]) -> bool:
    return any(rel == u or rel.startswith(u + "/") for u in units)


def _inode(path: Path) -> int | None:
    """The inode of folder ``path`` (not followed if a symlink), None if it is no folder."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    return st.st_ino if stat.S_ISDIR(st.st_mode) else None


def _regular_tree(root: Path) -> str | None:
    """None if every entry under folder ``root`` is a regular file or a real folder, else the first other."""
    for folder, dirs, names in os.walk(root):
        for n in dirs + names:
            mode = os.lstat(Path(folder) / n).st_mode
            if not (stat.S_ISREG(mode) or (n in dirs and stat.S_ISDIR(mode))):
                return (Path(folder) / n).relative_to(root).as_posix()
    return None


def _exchange(a: Path, b: Path) -> bool:
    """Swap the names ``a`` and ``b`` in one step (Linux renameat2 RENAME_EXCHANGE); False where the
    system or file system cannot (the caller falls back to two renames)."""
    if not _EXCHANGE or not sys.platform.startswith("linux"):
        return False
    fn = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    if fn is None:
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _install_unit(out: Path, staging: Path, unit: str, ino: int) -> None:
    """Put the staged folder ``unit`` (inode ``ino``) in place of DIR/unit; idempotent (the inode says
    whether it is in place already). The old folder ends in the staging folder, deleted with it."""
    src, dst = staging / "files" / unit, out / unit
    if _inode(dst) == ino:
        return
    if _inode(src) != ino:
        raise _Corrupt(f"the staged folder {unit} is missing")
    odd = _regular_tree(src)
    if odd is not None:
        raise _Corrupt(f"{unit}/{odd} is not a regular file")
    dst.parent.mkdir(parents=True, exist_ok=True)
    if not os.path.lexists(dst):
        os.rename(src, dst)
    elif not _exchange(src, dst):
        hidden = staging / "old"
        hidden.mkdir(exist_ok=True)
        os.rename(dst, hidden / secrets.token_hex(4))
        _step(f"hide {unit}")
        os.rename(src, dst)  # a SIGKILL before this: recovery does it (the new folder is kept)
    _step(f"install {unit}")


def _load_plan(out: Path, staging: Path, tool: str) -> dict:
    """The COMMIT plan of ``staging``, every name checked (see the module doc); _Corrupt otherwise."""
    plan = _read_json(staging / "COMMIT")
    if not isinstance(plan, dict):
        raise _Corrupt("COMMIT is not a JSON object")
    plan = {"dirs": [], "units": {}, "manifest": None, **plan}
    for key in ("new", "delete", "dirs"):
        if not isinstance(plan.get(key), list) or not all(isinstance(r, str) for r in plan[key]):
            raise _Corrupt(f"COMMIT: {key!r} is not a list of names")
    units = plan["units"]
    if not isinstance(units, dict) or not all(isinstance(v, int) and not isinstance(v, bool) for v in units.values()):
        raise _Corrupt("COMMIT: 'units' is not a mapping of folders to inodes")
    if plan["manifest"] not in (None, manifest_name(tool)):
        raise _Corrupt(f"COMMIT: manifest {plan['manifest']!r} is not {manifest_name(tool)}")
    for rel in [*plan["new"], *plan["delete"], *plan["dirs"], *units]:
        why = _bad_name(rel, tool) or ("it leads outside the folder" if _escapes(out, rel) else None)
        if why:
            raise _Corrupt(f"COMMIT: name {rel!r}: {why}")
    files = staging / "files"
    if _inode(files) is None:
        raise _Corrupt("files is not a folder")
    for rel in plan["new"]:
        src = files / rel
        if _under(rel, units) or not os.path.lexists(src):
            continue
        if not stat.S_ISREG(os.lstat(src).st_mode) or _escapes(files, rel):
            raise _Corrupt(f"the staged {rel} is not a regular file")
        if _inode(out / rel) is not None:
            raise _Corrupt(f"{rel} is a folder in {out.name}")
    staged_manifest = staging / "manifest.json"
    if os.path.lexists(staged_manifest) and not stat.S_ISREG(os.lstat(staged_manifest).st_mode):
        raise _Corrupt("manifest.json is not a regular file")
    return plan


def _roll_forward(out: Path, staging: Path, plan: dict) -> None:
    """Steps 3 and 4 of checked ``plan``; idempotent (a staged file already moved is skipped)."""
    files = staging / "files"
    for unit, ino in sorted(plan["units"].items()):
        _install_unit(out, staging, unit, ino)
    for rel in _order(plan["new"]):
        src = files / rel
        if not _under(rel, plan["units"]) and os.path.lexists(src):
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, out / rel)
            _step(f"move {rel}")
    for rel in plan["delete"]:
        if os.path.lexists(out / rel) and not stat.S_ISDIR(os.lstat(out / rel).st_mode):
            (out / rel).unlink()
            _step(f"delete {rel}")
        for parent in (out / rel).relative_to(out).parents:  # a folder emptied by the deletions goes too
            if parent != Path(".") and str(parent) not in plan["dirs"]:
                with contextlib.suppress(OSError):
                    (out / parent).rmdir()
    staged_manifest = staging / "manifest.json"
    if plan["manifest"] is not None and os.path.lexists(staged_manifest):
        os.replace(staged_manifest, out / plan["manifest"])
        _step("manifest")
    _fsync(out, directory=True)
    (staging / "COMMIT").unlink()
    _step("uncommit")
    shutil.rmtree(staging, ignore_errors=True)
    _step("rmtree")


def recover(path: str | os.PathLike, tool: str) -> list[str]:
    """Finish (COMMIT-ed) or delete (not COMMIT-ed) the staging folders of ``tool`` in DIR whose run is
    gone; set corrupt ones aside. Returns one line per folder handled. DIR missing: nothing to do."""
    out = Path(path)
    if not out.is_dir():
        return []
    done = []
    with _locked(out):
        for entry in sorted(out.iterdir()):
            if not entry.name.startswith(staging_prefix(tool)) or _inode(entry) is None:
                continue
            lock = entry / "LOCK"
            if not os.path.lexists(lock):
                done.append(_settle(out, entry, tool))
                continue
            try:
                with _locked(lock, blocking=False, regular=True) as free:
                    if free:  # else its run is alive
                        done.append(_settle(out, entry, tool))
            except _Corrupt as exc:
                done.append(_set_aside(out, entry, tool, str(exc)))
    return done


def _settle(out: Path, staging: Path, tool: str) -> str:
    if os.path.lexists(staging / "COMMIT"):
        try:
            _roll_forward(out, staging, _load_plan(out, staging, tool))
        except _Corrupt as exc:
            return _set_aside(out, staging, tool, str(exc))
        except OSError as exc:
            raise OutputError(f"{out}: cannot finish the interrupted commit in {staging.name} "
                              f"({_why(exc)}); fix that and rerun") from None
        return f"completed the interrupted commit {staging.name}"
    shutil.rmtree(staging, ignore_errors=True)
    return f"removed stale {staging.name}"


def _load_manifest(out: Path, tool: str) -> dict[str, str | None]:
    """The files of DIR's manifest of ``tool``, every name checked; _Corrupt otherwise (FileNotFoundError
    when there is none)."""
    manifest = _read_json(out / manifest_name(tool))
    files = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(files, dict) or not all(d is None or isinstance(d, str) for d in files.values()):
        raise _Corrupt(f"{manifest_name(tool)}: 'files' is not a mapping of names to digests")
    for rel in files:
        why = _bad_name(rel, tool) or ("it leads outside the folder" if _escapes(out, rel) else None)
        if why:
            raise _Corrupt(f"{manifest_name(tool)}: name {rel!r}: {why}")
    return files


def verify(path: str | os.PathLike, tool: str) -> list[str]:
    """Problems of DIR against ``tool``'s manifest (empty: DIR holds exactly the committed set)."""
    out = Path(path)
    try:
        files = _load_manifest(out, tool)
    except (OSError, _Corrupt) as exc:
        return [f"no readable manifest ({exc})"]
    problems = []
    for rel, digest in files.items():
        p = out / rel
        if not p.is_file():
            problems.append(f"{rel}: missing")
        elif digest is not None and _sha256(p) != digest:
            problems.append(f"{rel}: not the committed content")
    if any(e.name.startswith(staging_prefix(tool)) and os.path.lexists(e / "COMMIT") for e in out.iterdir()):
        problems.append("an interrupted commit is pending (run recover)")
    return problems


class OutputSet:
    """A new set of a tool's output files for folder DIR, replacing the old set all-or-nothing.

    ``targets`` are names checked up front (``"a.csv"`` a file, ``"figures/"`` a folder); ``legacy``
    glob patterns name the tool's files in a folder written before manifests; files of the old set
    matching ``keep`` patterns stay (e.g. ``["figures/*"]`` for a run without figures); ``flag`` names
    the CLI option in messages; ``units`` are folders installed whole (see the module doc);
    ``manifest=False``: no manifest, nothing deleted but the old ``units``."""

    def __init__(self, path: str | os.PathLike, tool: str, targets: Iterable[str] = (), legacy: Sequence[str] = (),
                 keep: Sequence[str] = (), flag: str = "--out", units: Sequence[str] = (), manifest: bool = True):
        self.targets = list(targets)
        self.out = check_out_dir(path, self.targets, flag)
        self.tool, self.legacy, self.keep, self.flag = tool, tuple(legacy), tuple(keep), flag
        self.units, self.manifest = tuple(u.rstrip("/") for u in units), manifest
        for u in self.units:
            self._check_rel(u)
        self.staging: Path | None = None
        self.committed = False
        self._created: list[Path] = []
        self._lock_fd: int | None = None

    # -- lifecycle
    def __enter__(self) -> OutputSet:
        import fcntl

        q = self.out
        while not q.exists():
            self._created.append(q)
            q = q.parent
        try:
            self.out.mkdir(parents=True, exist_ok=True)
            for line in recover(self.out, self.tool):
                if line.startswith("set aside"):
                    print(f"warning: {self.out}: {line}", file=sys.stderr)
            with _locked(self.out):
                self.staging = Path(tempfile.mkdtemp(prefix=staging_prefix(self.tool), dir=self.out))
                (self.staging / "files").mkdir()
                lock = self.staging / "LOCK"
                lock.write_bytes(b"")
                self._lock_fd = os.open(lock, os.O_RDONLY)
                fcntl.flock(self._lock_fd, fcntl.LOCK_EX)
        except OSError as exc:
            self._discard()
            raise OutputError(f"{self.flag} {self.out}: not writable ({_why(exc)})") from None
        return self

    def __exit__(self, *exc) -> None:
        if not self.committed:
            self._discard()

    def _discard(self) -> None:
        if self.staging is not None:
            with contextlib.suppress(FileNotFoundError):  # first, so a half-deleted staging never rolls forward
                (self.staging / "COMMIT").unlink()
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None
        for d in self._created:  # deepest first; only if still empty
            with contextlib.suppress(OSError):
                d.rmdir()

    # -- writing
    @property
    def dir(self) -> Path:
        """The staging mirror of DIR: a file written at ``self.dir / rel`` becomes ``DIR / rel``."""
        if self.staging is None:
            raise RuntimeError("OutputSet used outside its with-block")
        return self.staging / "files"

    def path(self, rel: str) -> Path:
        """Staging path for ``rel`` ("name" a file, "name/" a folder, created); parents created."""
        self._check_rel(rel.rstrip("/"))
        p = self.dir / rel.rstrip("/")
        if rel.endswith("/"):
            p.mkdir(parents=True, exist_ok=True)
        else:
            p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write_text(self, rel: str, text: str) -> Path:
        p = self.path(rel)
        p.write_text(text, encoding="utf-8")
        return p

    def write_bytes(self, rel: str, data: bytes) -> Path:
        p = self.path(rel)
        p.write_bytes(data)
        return p

    def _check_rel(self, rel: str) -> None:
        why = _bad_name(rel, self.tool)
        if why:
            raise OutputError(f"{self.flag} {self.out}: {rel!r} is not a valid output name ({why})")

    # -- committing
    def _old_set(self) -> dict[str, str | None]:
        if not self.manifest:
            return {}
        try:
            return dict(_load_manifest(self.out, self.tool))
        except FileNotFoundError:
            pass
        except _Corrupt as exc:
            line = _set_aside(self.out, self.out / manifest_name(self.tool), self.tool, str(exc))
            print(f"warning: {self.out}: {line}", file=sys.stderr)
        except OSError as exc:
            raise OutputError(f"{self.flag} {self.out}: unreadable {manifest_name(self.tool)} ({_why(exc)}); "
                              "delete it to start afresh") from None
        old: dict[str, str | None] = {}
        for pattern in self.legacy:
            for p in self.out.glob(pattern):
                if p.is_file():
                    old[p.relative_to(self.out).as_posix()] = None
        return old

    def _staged(self) -> list[str]:
        """The staged names; a one-line OutputError if one is not a regular file (e.g. a symlink)."""
        odd = _regular_tree(self.dir)
        if odd is not None:
            raise OutputError(f"{self.flag} {self.out}: the output {odd} is not a regular file")
        files = self.dir
        rels = []
        for root, _dirs, names in os.walk(files):
            for n in names:
                rels.append((Path(root) / n).relative_to(files).as_posix())
        for rel in rels:
            self._check_rel(rel)
        return sorted(rels)

    def commit(self) -> list[str]:
        """Replace the old set by the staged one (see the module doc); returns the new set's names.
        Raises a one-line :class:`OutputError`: before the point of no return with DIR untouched, after
        it with the staging kept for the next run's roll-forward."""
        if self.committed:
            raise RuntimeError("OutputSet committed twice")
        _step("begin")
        new = self._staged()
        staging = self.staging
        with _signals_deferred(), _locked(self.out):
            old = {r: d for r, d in self._old_set().items() if not _under(r, self.units)}
            kept = {r: d for r, d in old.items() if r not in new and any(fnmatch.fnmatch(r, k) for k in self.keep)}
            delete = sorted(set(old) - set(new) - set(kept))
            for rel in new:
                _check_target(self.out, rel, self.flag)
            for rel in delete:
                if (self.out / rel).exists():
                    why = _writable((self.out / rel).parent)
                    if why:
                        raise OutputError(f"{self.flag} {self.out}: cannot delete the old {rel}: "
                                          f"{(self.out / rel).parent} is {why}")
            try:
                units = {u: _inode(self.dir / u) for u in self.units if _inode(self.dir / u) is not None}
                if self.manifest:
                    digests = {}
                    for rel in new:
                        _fsync(self.dir / rel)
                        digests[rel] = _sha256(self.dir / rel)
                    for rel, d in kept.items():
                        digests[rel] = d if d is not None or not (self.out / rel).is_file() else _sha256(self.out / rel)
                    manifest = {"tool": self.tool, "files": dict(sorted(digests.items()))}
                    _write_atomic(staging / "manifest.json", json.dumps(manifest, indent=1) + "\n")
                else:
                    for rel in new:
                        _fsync(self.dir / rel)
                _step("staged")
                dirs = sorted({p.as_posix() for rel in new for p in Path(rel).parents if p != Path(".")})
                plan = {"new": new, "delete": delete, "dirs": dirs, "units": units,
                        "manifest": manifest_name(self.tool) if self.manifest else None}
                with open(staging / "COMMIT.tmp", "w", encoding="utf-8") as f:
                    f.write(json.dumps(plan, indent=1) + "\n")
                    f.flush()
                    os.fsync(f.fileno())
                _step("commit-tmp")
                os.replace(staging / "COMMIT.tmp", staging / "COMMIT")
                _fsync(staging, directory=True)
            except OSError as exc:
                raise OutputError(f"{self.flag} {self.out}: cannot stage the outputs ({_why(exc)})") from None
            _step("committed")  # the point of no return
            self.committed = True
            try:
                _roll_forward(self.out, staging, plan)
            except OSError as exc:
                raise OutputError(f"{self.flag} {self.out}: the commit stopped midway ({_why(exc)}); the next "
                                  f"run or `python -m smc_gym.output recover {self.out} --tool {self.tool}` "
                                  "completes it") from None
            finally:
                if self._lock_fd is not None:
                    os.close(self._lock_fd)
                    self._lock_fd = None
        self.staging = None
        return new


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m smc_gym.output recover DIR --tool T``: 0 done (one line per staging folder handled, or
    "nothing to recover"), 1 the manifest's files do not match, 2 bad input (DIR missing: one line)."""
    from .parallel import cli_main

    return cli_main(lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    from .cli import Parser

    parser = Parser(prog="python -m smc_gym.output", description="Finish or undo interrupted commits of output folders.")
    sub = parser.add_subparsers(dest="cmd", required=True, metavar="recover")
    rec = sub.add_parser("recover", help="finish a committed, interrupted run; delete stale staging")
    rec.add_argument("dir", metavar="DIR", help="the output folder")
    rec.add_argument("--tool", default="evaluate", help="the tool whose outputs DIR holds (default evaluate)")
    args = parser.parse_args(argv)
    if not Path(args.dir).is_dir():
        raise OutputError(f"{args.dir}: no such folder (give the --out folder of the interrupted run)")
    done = recover(args.dir, args.tool)
    for line in done:
        print(f"{args.dir}: {line}", file=sys.stderr)
    problems = verify(args.dir, args.tool) if Path(args.dir, manifest_name(args.tool)).exists() else []
    for p in problems:
        print(f"{args.dir}: {p}", file=sys.stderr)
    if not done and not problems:
        print(f"{args.dir}: nothing to recover for {args.tool} (no staging folder of a finished run)", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
