"""A CLI built from cli_main + OutputSet + run_tasks under signals and dead workers: the exit status, one
line on stderr, the old output set intact, no staging left, no worker left computing."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from smc_gym import bench
from smc_gym.output import OutputSet, recover, verify
from smc_gym.parallel import cli_main

CLI = textwrap.dedent('''
    import os, sys, time
    from pathlib import Path
    from smc_gym.config_io import ConfigError
    from smc_gym.output import OutputSet
    from smc_gym.parallel import cli_main, run_tasks

    def work(job):
        x, pid_dir = job
        Path(pid_dir, str(os.getpid())).touch()
        if x == "die":
            time.sleep(0.3)
            os.kill(os.getpid(), 9)
        time.sleep(60)
        return x

    def main():
        out_dir, mode, pid_dir = sys.argv[1:4]
        if mode == "bad":
            raise ConfigError("--scenarios nope: unknown; allowed: case1, case2")
        out = OutputSet(out_dir, tool="demo")
        with out:
            out.write_text("results.csv", "new\\n")
            run_tasks(work, [("die" if mode == "die" and i == 1 else i, pid_dir) for i in range(4)], jobs=2)
            out.commit()
        return 0

    if __name__ == "__main__":
        sys.exit(cli_main(main))
''')


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")


def _wait_for(cond, seconds: float, what: str) -> None:
    end = time.monotonic() + seconds
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {seconds} s")
        time.sleep(0.05)


@pytest.fixture
def cli(tmp_path):
    """Start the CLI on an output folder holding an old set; yields (start, out, pids)."""
    script = tmp_path / "cli.py"
    script.write_text(CLI)
    out, pid_dir = tmp_path / "out", tmp_path / "pids"
    pid_dir.mkdir()
    with OutputSet(out, tool="demo") as o:
        o.write_text("results.csv", "old\n")
        o.commit()
    procs = []

    def start(mode: str) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, str(script), str(out), mode, str(pid_dir)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
        procs.append(p)
        return p

    def pids() -> list[int]:
        return [int(p.name) for p in pid_dir.iterdir()]

    yield start, out, pids
    for p in procs:  # never leave anything behind, whatever failed
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    for pid in pids():
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)


def _assert_old_set_intact(out: Path) -> None:
    assert (out / "results.csv").read_text() == "old\n"
    assert verify(out, "demo") == []
    assert not [p.name for p in out.iterdir() if p.name.startswith(".demo-staging-")]


@pytest.mark.parametrize("sig, status, line, group", [
    (signal.SIGTERM, 143, "terminated by SIGTERM", False),
    (signal.SIGHUP, 129, "terminated by SIGHUP", False),
    (signal.SIGINT, 130, "interrupted", True),  # Ctrl-C: the whole process group gets SIGINT
])
def test_signal_mid_run(cli, sig, status, line, group):
    start, out, pids = cli
    p = start("run")
    _wait_for(lambda: len(pids()) == 2, 30, "both workers started")
    (os.killpg if group else os.kill)(p.pid, sig)
    _, err = p.communicate(timeout=30)
    assert p.returncode == status
    assert err.strip().splitlines() == [line]  # one line: no traceback, none from the workers
    _assert_old_set_intact(out)
    assert not any(_alive(pid) for pid in pids())


def test_sigkilled_worker_is_exit_2_and_one_line(cli):
    start, out, pids = cli
    p = start("die")
    _, err = p.communicate(timeout=30)  # the other items sleep 60 s: this is the dead worker noticed
    assert p.returncode == 2
    [msg] = err.strip().splitlines()
    assert msg.startswith("error: worker running ('die', ") and "died (signal 9, SIGKILL" in msg
    _assert_old_set_intact(out)
    assert not any(_alive(pid) for pid in pids())


def test_config_error_is_exit_2_and_one_line(cli):
    start, out, _ = cli
    p = start("bad")
    _, err = p.communicate(timeout=30)
    assert p.returncode == 2
    assert err.strip().splitlines() == ["error: --scenarios nope: unknown; allowed: case1, case2"]
    _assert_old_set_intact(out)


def test_sigkilled_cli_leaves_no_orphan_and_a_later_run_cleans_up(cli):
    start, out, pids = cli
    p = start("run")
    _wait_for(lambda: len(pids()) == 2, 30, "both workers started")
    p.kill()  # SIGKILL: no handler, no finally
    p.wait(timeout=10)
    _wait_for(lambda: not any(_alive(pid) for pid in pids()), 10, "workers gone after their parent's SIGKILL")
    assert [p.name for p in out.iterdir() if p.name.startswith(".demo-staging-")]  # what the dead run left
    assert recover(out, "demo") and (out / "results.csv").read_text() == "old\n"
    _assert_old_set_intact(out)


@pytest.mark.parametrize("bad, match", [
    ("", "give a file name"),
    ("/proc/smc-gym/bench.md", "/proc is a kernel file system"),
    ("DIR", "is a directory, where the file bench.md must go"),
])
def test_bench_checks_out_before_measuring(tmp_path, capsys, monkeypatch, bad, match):
    monkeypatch.setattr(bench, "run", lambda repeats: pytest.fail("measured despite a bad --out"))
    if bad == "DIR":
        (tmp_path / "bench.md").mkdir()
        bad = str(tmp_path / "bench.md")
    assert cli_main(lambda: bench.main(["--out", bad])) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("error: ") and match in line


def test_bench_writes_through_an_output_set(tmp_path, monkeypatch):
    rows = [dict(what="w", ours=2.0, reference="r", ref=1.0, ratio=2.0, target=1.0)]
    monkeypatch.setattr(bench, "run", lambda repeats: rows)
    assert bench.main(["--repeats", "1", "--out", str(tmp_path / "bench.md")]) == 0
    assert (tmp_path / "bench.md").read_text() == bench.to_markdown(rows, 1)
    assert verify(tmp_path, "bench") == []


SWALLOWED = textwrap.dedent("""
    import os, signal, sys, threading, time
    from smc_gym.parallel import cli_main, run_tasks

    def work(x):
        t = time.time()
        while time.time() - t < 60:
            pass

    class Finalized:  # the SIGTERM lands while this finalizer runs: Python prints and drops the exception
        def __del__(self):
            time.sleep(0.5)

    def main():
        threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGTERM)).start()
        obj = Finalized()
        del obj  # the handler's Terminated is raised inside __del__ and dropped
        print("dropped", flush=True)
        run_tasks(work, [0, 1], jobs=2)
        return 0

    sys.exit(cli_main(main))
""")


def test_a_sigterm_whose_first_raise_is_dropped_still_ends_the_run(tmp_path):
    """A signal handled inside a finalizer loses its exception; the fan-out re-raises the recorded signal
    within a wake-up period instead of waiting for the (60 s) workers."""
    script = tmp_path / "swallowed.py"
    script.write_text(SWALLOWED)
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=50, check=False)
    assert "dropped" in proc.stdout  # the first raise was really dropped (else this test proves nothing)
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == "terminated by SIGTERM"
    assert time.monotonic() - t0 < 40


@pytest.mark.slow
def test_a_run_with_figures_in_worker_processes_prints_nothing(tmp_path):
    # the figure workers are stopped at the end of the run: that must not print a traceback (it did when they
    # were a multiprocessing.Pool, whose terminate() sent them SIGTERM into the evaluator's inherited handler)
    for k in range(3):
        proc = subprocess.run([sys.executable, "-m", "smc_gym.evaluate", "--scenarios", "case1", "--controllers",
                               "proposed,pid", "--horizon", "0.05", "--jobs", "2", "--quiet", "--out",
                               str(tmp_path / f"out{k}")], capture_output=True, text=True, timeout=300, check=False)
        assert proc.returncode == 0, proc.stderr
        assert proc.stderr == "", proc.stderr
        assert any((tmp_path / f"out{k}" / "figures").iterdir())
