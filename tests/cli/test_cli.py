"""The CLI chassis (smc_gym.cli, smc_gym.parallel.cli_main): both entry points of a tool (``smc-gym X`` and
``python -m smc_gym.X``) behave alike under signals, bad input and a full disk; every parser has help
text, --version and its own usage line; the README's tool table matches the parsers; outputs do not
depend on --out."""
from __future__ import annotations

import errno
import importlib
import os
import pathlib
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from smc_gym import cli
from smc_gym.errors import UserError

from conftest import ROOT

#: the console script's own code (the wrapper pip writes for ``smc-gym = "smc_gym.cli:main"``)
CONSOLE = [sys.executable, "-c", "import sys; from smc_gym.cli import main; sys.exit(main())"]


def _entry(kind: str, tool: str) -> list[str]:
    return [*CONSOLE, tool] if kind == "smc-gym" else [sys.executable, "-m", f"smc_gym.{tool}"]


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(x) for x in path.read_text().split()] if path.exists() else []


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


# --- signals, through both entry points ------------------------------------------------------------
SIGNAL_RUNS = {
    "evaluate": ["--scenarios", "case1,case2", "--controllers", "proposed,controller2", "--horizon", "60",
                 "--seeds", "2", "--quiet", "--no-figures", "--jobs", "2"],
    "robustness": ["--scenario", "case1", "--controllers", "proposed,controller2", "--param", "arm_scale",
                   "--values", "1,2", "--horizon", "60", "--quiet", "--no-figures", "--jobs", "2"],
}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("kind", ["smc-gym", "python -m"])
@pytest.mark.parametrize("tool", list(SIGNAL_RUNS))
def test_signal_mid_run_same_through_both_entry_points(tmp_path, tool, kind, sig):
    """128 + N (130 for SIGINT), one line, no staging folder, no worker left: `smc-gym X` as `python -m`."""
    out = tmp_path / "out"
    p = subprocess.Popen([*_entry(kind, tool), *SIGNAL_RUNS[tool], "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    workers: list[int] = []
    try:
        end = time.monotonic() + 180
        while len(workers) < 2:  # both workers are computing
            assert p.poll() is None and time.monotonic() < end, p.stderr.read() if p.poll() is not None else "slow"
            time.sleep(0.1)
            workers = _children(p.pid)
        time.sleep(0.5)
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    expected = (130, "interrupted\n") if sig == signal.SIGINT else (128 + sig, f"terminated by {sig.name}\n")
    assert (p.returncode, err) == expected
    assert not out.exists() or not [x.name for x in out.iterdir() if "staging" in x.name]
    time.sleep(0.2)
    assert not [w for w in workers if _running(w)], "orphan workers"


# --- bad input, --help, --version, names ------------------------------------------------------------
class _Captured(BaseException):
    """Raised by a patched parse_args: carries the tool's parser out of its main (past cli_main)."""


def _parsers(monkeypatch) -> dict[str, cli.Parser]:
    """Every subcommand's parser, as its main builds it."""
    found = {}

    def capture(self, args=None, namespace=None):
        raise _Captured(self)

    monkeypatch.setattr(cli.Parser, "parse_args", capture)
    for name, (module, _) in cli.COMMANDS.items():
        mod = importlib.import_module(module)
        with pytest.raises(_Captured) as exc:
            mod.main(["--help"])
        found[name] = exc.value.args[0]
    return found


def _actions(parser):
    for a in parser._actions:
        if a.choices and hasattr(a, "_name_parser_map"):  # subcommands
            for sub in a.choices.values():
                yield from _actions(sub)
        else:
            yield a


def test_every_option_of_every_tool_has_help_and_the_standard_flags(monkeypatch):
    parsers = _parsers(monkeypatch)
    for name, p in parsers.items():
        assert isinstance(p, cli.Parser), name
        missing = [a.dest for a in _actions(p) if a.help is None or not a.help.strip()]
        assert not missing, f"{name}: options without help: {missing}"
        flags = {s for a in p._actions for s in a.option_strings}
        assert "--version" in flags, name
        if "--no-progress" in flags:  # the older spelling stays, hidden, the same flag as --quiet
            assert "--quiet" in flags and "--no-progress" not in p.format_help(), name


@pytest.mark.parametrize("name", ["tune_agent", "tune-agent", "paper_fit", "paper-fit", "evaluate", "bench"])
def test_smc_gym_help_names_itself_and_takes_both_spellings(capsys, name):
    assert cli.main([name, "--help"]) == 0
    usage = capsys.readouterr().out.splitlines()[0]
    assert usage.startswith(f"usage: smc-gym {name} "), usage


@pytest.mark.parametrize("tool", ["evaluate", "tune_agent", "bench", "output"])
def test_python_m_help_names_itself(tool):
    r = subprocess.run([sys.executable, "-m", f"smc_gym.{tool}", "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.startswith(f"usage: python -m smc_gym.{tool} "), r.stdout[:200] + r.stderr


def test_version_on_smc_gym_and_every_tool(capsys):
    assert cli.main(["--version"]) == 0
    v = capsys.readouterr().out.strip()
    assert re.fullmatch(r"smc-gym \d+\.\d+\S*", v), v
    for name in cli.COMMANDS:
        assert cli.main([name, "--version"]) == 0, name
        assert capsys.readouterr().out.strip() == v, name


def test_defaults_shown_in_help(capsys):
    assert cli.main(["evaluate", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--out DIR output folder (default: leaderboard)" in text
    assert "--backend {local,ray} where the runs go: local processes or Ray" in text and "(default: local)" in text


@pytest.mark.parametrize(("argv", "match"), [
    (["evaluate", "--jobs", "0"], "--jobs 0: allowed 1..256"),
    (["robustness", "--jobs", "0"], "--jobs 0: allowed 1..256"),
    (["paper_fit", "--jobs", "999"], "--jobs 999: allowed 1..256"),
    (["tune", "--controller", "pid", "--scenarios", "light-arm", "--trials", "1", "--out", ""],
     "--out '': empty or blank; expected a folder name"),
    (["paper_fit", "--out", " "], "--out ' ': empty or blank; expected a folder name"),
    (["bench", "--repeats", "x"], "argument --repeats: invalid int value"),
    (["bench", "--out", "  "], "empty or blank; give a file name"),  # the one-line form folds the two spaces
    (["readme", "--nope"], "unrecognized arguments: --nope"),
    (["output"], "the following arguments are required"),
    (["output", "recover", "/nonexistent/smc-gym-dir"], "no such folder"),
    (["evaluate", "--seeds", "1001"], "--seeds 1001: allowed 1..1000"),
    (["evaluate", "--scenarios", "light-arm", "--controllers", "pid", "--horizon", "0.05", "--quiet", "--backend", "ray",
      "--address", "127.0.0.1:9", "--out", "{tmp}"], "--address 127.0.0.1:9: no Ray cluster there"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, argv, match):
    if "--address" in argv:
        pytest.importorskip("ray")
    out = tmp_path / "out"
    assert cli.main([str(out) if a == "{tmp}" else a for a in argv]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and match in lines[0], captured.err
    assert not out.exists() or not [x for x in out.iterdir() if "staging" in x.name]


def test_output_recover_says_what_it_did(tmp_path, capsys):
    assert cli.main(["output", "recover", str(tmp_path)]) == 0
    assert "nothing to recover" in capsys.readouterr().err


def test_every_exit_2_error_derives_from_user_error():
    from smc_gym.config_io import ConfigError
    from smc_gym.leaderboard.plan import EvalError
    from smc_gym.output import OutputError
    from smc_gym.parallel import WorkerDied
    from smc_gym.policies import PolicyUnavailable
    from smc_gym.rl.train import RunFailed
    from smc_gym.tuning.study import TuneError

    for cls in (ConfigError, EvalError, OutputError, WorkerDied, PolicyUnavailable, RunFailed, TuneError):
        assert issubclass(cls, UserError), cls
    assert issubclass(ConfigError, ValueError) and issubclass(PolicyUnavailable, FileNotFoundError)


# --- a full disk -----------------------------------------------------------------------------------
OUTPUT_NAMES = ("robustness.csv", "results.csv", "bench.md", "trials.csv")  #: the first output each tool writes


def _disk_full(monkeypatch, under: Path) -> None:
    """Writing an output (Path.write_text / write_bytes of :data:`OUTPUT_NAMES` under ``under``) fails as on
    a full disk; the tool's own check that ``under`` is writable passes (the disk fills up during the run)."""
    real_text, real_bytes = pathlib.Path.write_text, pathlib.Path.write_bytes

    def full(real):
        def write(self, *args, **kwargs):
            if str(Path(self).absolute()).startswith(str(under)) and Path(self).name in OUTPUT_NAMES:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))
            return real(self, *args, **kwargs)
        return write

    monkeypatch.setattr(pathlib.Path, "write_text", full(real_text))
    monkeypatch.setattr(pathlib.Path, "write_bytes", full(real_bytes))


def _fake_bench(monkeypatch):
    from smc_gym import bench

    monkeypatch.setattr(bench, "run", lambda repeats: [dict(what="x", ours=1.0, reference="y", ref=1.0, ratio=1.0,
                                                            target=None)])


@pytest.mark.parametrize(("tool", "argv"), [
    ("robustness", ["--scenario", "light-arm", "--controllers", "pid", "--param", "arm_scale", "--values", "1",
                    "--horizon", "0.05", "--quiet", "--no-figures", "--jobs", "1"]),
    ("evaluate", ["--scenarios", "light-arm", "--controllers", "pid", "--horizon", "0.05", "--quiet", "--no-figures",
                  "--jobs", "1"]),
    ("bench", ["--quiet"]),
    ("tune", ["--controller", "pid", "--scenarios", "light-arm", "--trials", "1", "--batch", "1", "--jobs", "1",
              "--no-figures", "--quiet"]),
])
def test_a_full_disk_is_one_line_and_exit_2(monkeypatch, tmp_path, capsys, tool, argv):
    out = tmp_path / "out"
    if tool == "bench":
        _fake_bench(monkeypatch)
        argv = [*argv, "--out", str(out / "bench.md")]
    else:
        argv = [*argv, "--out", str(out)]
    _disk_full(monkeypatch, out)
    mod = importlib.import_module(cli.COMMANDS[tool][0])
    assert mod.main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "No space left on device" in lines[0], lines
    assert not [p.name for p in out.rglob("*") if "staging" in p.name]


def test_cli_main_turns_only_disk_errors_into_one_line(capsys):
    from smc_gym.parallel import cli_main

    for code in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO):
        def full(code=code):
            raise OSError(code, os.strerror(code), "/x/results.csv")
        assert cli_main(full) == 2
        assert capsys.readouterr().err == f"error: cannot write: /x/results.csv ({os.strerror(code)})\n"

    def bug():
        raise OSError(errno.EBADF, "bad file descriptor")
    with pytest.raises(OSError):
        cli_main(bug)


# --- outputs do not depend on --out ----------------------------------------------------------------
def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_evaluate_outputs_byte_identical_whatever_out(tmp_path, monkeypatch):
    from smc_gym import evaluate

    monkeypatch.chdir(tmp_path)
    argv = ["--scenarios", "light-arm", "--controllers", "pid", "--horizon", "0.2", "--no-figures", "--quiet",
            "--jobs", "1"]
    assert evaluate.main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert evaluate.main([*argv, "--out", "some/where/else"]) == 0
    a, b = _files(tmp_path / "a"), _files(tmp_path / "some/where/else")
    assert a.keys() == b.keys() and "provenance.json" in a
    assert a == b
    assert str(tmp_path).encode() not in b"".join(a.values())


def test_paper_fit_md_records_no_wall_time_or_load(tmp_path, capsys):
    from smc_gym import paper_fit

    assert paper_fit.main(["--quick", "--jobs", "1", "--quiet", "--out", str(tmp_path / "a")]) == 0
    assert paper_fit.main(["--quick", "--jobs", "1", "--quiet", "--out", str(tmp_path / "b")]) == 0
    a, b = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert a == b
    md = a["paper_fit.md"].decode()
    assert "wall time" not in md and "load average" not in md
    assert "load average" in capsys.readouterr().err  # on stderr instead


# --- the README's table against the parsers --------------------------------------------------------
def _readme_rows() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## Command-line tools"):]
    section = section[:section.index("\n## ", 3)]
    return re.findall(r"^\| `(python -m smc_gym\.[^`]+)` \|", section, flags=re.M)


def _flags_with_depth(command: str):
    """(flag, inside brackets?) for every --flag of a README command."""
    depth = 0
    for token in re.findall(r"\[|\]|--[\w-]+|[^\s\[\]]+", command.replace("\\|", "|")):
        if token == "[":
            depth += 1
        elif token == "]":
            depth -= 1
        elif token.startswith("--"):
            yield token, depth > 0


def test_readme_tool_table_matches_the_parsers(monkeypatch):
    parsers = _parsers(monkeypatch)
    rows = _readme_rows()
    assert len(rows) >= 7, rows
    listed = {command.split()[2] for command in rows}
    assert {m for m, _ in cli.COMMANDS.values()} <= listed, "a command of smc-gym has no row in the README's table"
    for command in rows:
        module = command.split()[2]  # python -m smc_gym.X
        name = next(n for n, (m, _) in cli.COMMANDS.items() if m == module)
        p = parsers[name]
        actions = {s: a for a in _actions(p) for s in a.option_strings}
        for flag, optional in _flags_with_depth(command):
            assert flag in actions, f"{command}: {flag} is not an option of {module}"
            assert optional == (not actions[flag].required), \
                f"{command}: {flag} shown as {'optional' if optional else 'required'}"
        shown = {f for f, _ in _flags_with_depth(command)}
        required = {a.option_strings[0] for a in _actions(p) if a.required and a.option_strings}
        assert required <= shown, f"{command}: required {required - shown} not shown"


def test_readme_table_check_fires_on_the_old_tune_row():
    """The brackets check sees `--seed S` shown as required although it defaults to 0."""
    assert ("--seed", False) in list(_flags_with_depth("python -m smc_gym.tune --controller NAME --seed S"))


def test_user_error_reaches_cli_main_as_one_line(capsys):
    from smc_gym.parallel import cli_main

    def main():
        raise UserError("bad thing\nwith detail")
    assert cli_main(main) == 2
    assert capsys.readouterr().err == "error: bad thing with detail\n"


def _ppid(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def _ray_task_running(driver: int) -> bool:
    """A Ray worker under ``driver`` runs one of our tasks (Ray titles it ``ray::_ray_call``): ray.init returned."""
    for cmd in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if not cmd.read_bytes().startswith(b"ray::_ray_call"):
                continue
            pid = int(cmd.parent.name)
            while pid > 1 and pid != driver:
                pid = _ppid(pid)
        except (OSError, ValueError):
            continue
        if pid == driver:
            return True
    return False


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("kind", ["smc-gym", "python -m"])
def test_sigterm_with_ray_backend_is_143_and_one_line(tmp_path, kind):
    """Ray installs its own SIGTERM handler in ray.init; ours is put back: 143, one line, no staging."""
    pytest.importorskip("ray")
    out = tmp_path / "out"
    p = subprocess.Popen([*_entry(kind, "evaluate"), *SIGNAL_RUNS["evaluate"], "--backend", "ray", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        end = time.monotonic() + 240
        while not _ray_task_running(p.pid):
            assert p.poll() is None and time.monotonic() < end, p.stderr.read() if p.poll() is not None else "slow"
            time.sleep(0.2)
        time.sleep(0.5)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert (p.returncode, err) == (143, "terminated by SIGTERM\n")
    assert not out.exists() or not [x.name for x in out.iterdir() if "staging" in x.name]
