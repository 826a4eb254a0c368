"""Provenance of a run, for the files every tool writes: the library versions and the command line.

Usage::

    from smc_gym.provenance import portable_command, versions

    versions(("smc-gym", "numpy"))          # {"python": "3.11.9", "smc-gym": "0.5.0", "numpy": "2.3.1"}
    portable_command("python -m smc_gym.evaluate", ["--seeds", "3", "--out", "/home/me/runs/a"])
    # 'python -m smc_gym.evaluate --seeds 3 --out DIR'

A recorded command names no folder of the machine: an absolute path under the current folder becomes
relative, one under the home folder ``~/...``, and the value of an output flag (``--out``) becomes
``DIR``, so that the same run into another folder writes the same bytes.
"""
from __future__ import annotations

import os
import platform
import re
import shlex
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path

__all__ = ["OUT_PLACEHOLDER", "portable_arg", "portable_command", "protocol_record", "retarget_command", "versions"]

#: the value a recorded command shows for an output folder
OUT_PLACEHOLDER = "DIR"


def versions(packages: Iterable[str], platform_name: bool = False) -> dict[str, str]:
    """``{"python": X.Y.Z, [platform: ...,] package: version}`` for the installed ``packages`` (missing
    ones left out), in the order given."""
    out = {"python": platform.python_version()}
    if platform_name:
        out["platform"] = platform.platform()
    for pkg in packages:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out


def portable_arg(a: str) -> str:
    """An argument with the machine's folders taken out: relative to the current folder, or ~/..."""
    if not os.path.isabs(a):
        return a
    p, cwd, home = Path(a), Path.cwd(), Path.home()
    for base, prefix in ((cwd, ""), (home, "~")):
        try:
            rel = p.relative_to(base)
        except ValueError:
            continue
        return str(Path(prefix) / rel) if prefix else (str(rel) or ".")
    return a


def _quote(part: str) -> str:
    """Shell quoting, leaving safe words (and a leading ~/) as they are so that the shell still expands ~."""
    return part if re.fullmatch(r"[\w@%+=:,./~-]+", part) else shlex.quote(part)


def portable_command(prog: str, argv: Sequence[str], outputs: Sequence[str] = ("--out",)) -> str:
    """The command as given, runnable from the current folder, with no absolute path under it or home,
    and the value of each flag in ``outputs`` replaced by :data:`OUT_PLACEHOLDER`."""
    parts, argv = [], list(argv)
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in outputs and i + 1 < len(argv):
            parts += [a, OUT_PLACEHOLDER]
            i += 2
            continue
        if a.startswith("--") and "=" in a:
            k, v = a.split("=", 1)
            parts.append(f"{k}={OUT_PLACEHOLDER}" if k in outputs else f"{k}={','.join(map(portable_arg, v.split(',')))}")
        else:
            parts.append(",".join(portable_arg(x) for x in a.split(",")))
        i += 1
    return " ".join([prog, *map(_quote, parts)]).strip()


def retarget_command(text: str, dest: Path) -> str:
    """A recorded command with its ``--out`` replaced by ``dest`` when ``dest`` is relative, dropped
    otherwise, so that no machine path is kept (an agent folder moved to a new place)."""
    try:
        argv = shlex.split(text.strip())
    except ValueError:
        return text.strip()
    out, skip = [], False
    for i, a in enumerate(argv):
        if skip:
            skip = False
            continue
        if a == "--out" and i + 1 < len(argv):
            skip = True
            if not dest.is_absolute():
                out += ["--out", str(dest)]
        elif a.startswith("--out="):
            if not dest.is_absolute():
                out.append(f"--out={dest}")
        else:
            out.append(a)
    return shlex.join(out)


def protocol_record(path: str | os.PathLike | None = None) -> dict:
    """The evaluation protocol for provenance.json: ``{"file", "sha256", "test_episodes", "content"}`` of
    configs/protocol.yaml (or ``path``); sha256 of its content as compact JSON in file order
    (smc_gym.protocol.Protocol.record)."""
    from .protocol import load_protocol

    return load_protocol(path).record()
