"""python -m smc_gym.tune under faults: a dead worker, a killed run's RUNNING trials, a second run on the
same study, signals while the outputs are written, storage faults, out-of-range seeds, hostile names,
frozen gains, the summary line, and Optuna missing. Every study is a few trials on a 0.15 s scenario."""
from __future__ import annotations

import csv
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import optuna
import pytest

import smc_gym.tuning.study as study_mod
from smc_gym.tune import main
import smc_gym.tuning.space as space_mod
from smc_gym.tuning.gains import TuneSettings, run_study
from smc_gym.tuning.study import STALE_REASON, Interrupted

from conftest import tune_argv

RUNNING = optuna.trial.TrialState.RUNNING


def _argv(short, out, *extra, trials=2, batch=3, jobs=1, seed="3"):
    return tune_argv(short, out, *extra, trials=trials, batch=batch, seed=seed, jobs=jobs)


def _study(out):
    return optuna.load_study(study_name="proposed@short-light", storage=f"sqlite:///{Path(out) / 'study.db'}")


def _states(out) -> list[str]:
    return [t.state.name for t in _study(out).trials]


def _one_error_line(err: str, needle: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and needle in lines[0] and "Traceback" not in err, err


def _csv_states(out) -> list[str]:
    with open(Path(out) / "trials.csv") as fh:
        return [r["state"] for r in csv.DictReader(fh)]


def test_dead_worker_is_one_line_and_closes_the_batch(short, tmp_path, monkeypatch, capsys):
    parent = os.getpid()
    real = space_mod._evaluate_task

    def dies_in_a_worker(item):
        if os.getpid() != parent:
            os._exit(7)  # a worker killed mid-task (OOM killer, segfault)
        return real(item)

    monkeypatch.setattr(space_mod, "_evaluate_task", dies_in_a_worker)
    assert main(_argv(short, tmp_path, trials=4, batch=3, jobs=2)) == 2
    _one_error_line(capsys.readouterr().err, "worker")
    study = _study(tmp_path)
    assert [t.state.name for t in study.trials] == ["COMPLETE", "FAIL", "FAIL", "FAIL"]  # the start, then the batch
    assert all(t.user_attrs["reason"] == "worker died" for t in study.trials[1:])


def test_a_killed_runs_running_trial_is_failed_on_the_next_open(short, tmp_path):
    assert main(_argv(short, tmp_path, trials=1)) == 0
    stale = _study(tmp_path).ask()  # as left by a SIGKILL between ask and tell: no live run owns it
    assert _states(tmp_path) == ["COMPLETE", "RUNNING"]
    assert main(_argv(short, tmp_path, trials=1)) == 0
    study = _study(tmp_path)
    assert [t.state.name for t in study.trials] == ["COMPLETE", "FAIL", "COMPLETE"]
    assert study.trials[stale.number].user_attrs["reason"] == STALE_REASON
    assert "RUNNING" not in _csv_states(tmp_path)


def test_interrupt_between_ask_and_recording_leaves_no_running_trial(short, tmp_path, monkeypatch):
    real, calls = study_mod.Candidate, []

    def candidate(*a, **k):  # study.ask() has returned; the candidate is not recorded yet
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(study_mod, "Candidate", candidate)
    settings = TuneSettings("proposed", (str(short),), 4, tmp_path, seed=3, batch=3, jobs=1, progress=False)
    with pytest.raises(Interrupted):
        run_study(settings)
    states = _states(tmp_path)
    assert RUNNING.name not in states and states == ["COMPLETE", "FAIL", "FAIL"]


def test_a_second_run_on_the_same_study_is_refused(short, tmp_path, capsys):
    tmp_path.mkdir(exist_ok=True)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time\n"
         "fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)\nfcntl.flock(fd, fcntl.LOCK_EX)\n"
         "print('locked', flush=True)\ntime.sleep(120)", str(tmp_path / "study.lock")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert main(_argv(short, tmp_path, trials=1)) == 2
        _one_error_line(capsys.readouterr().err, "another run")
        assert not (tmp_path / "study.db").exists()  # refused before the study was opened
    finally:
        holder.kill()
        holder.wait()
    assert main(_argv(short, tmp_path, trials=1)) == 0  # the lock died with its holder


@pytest.mark.parametrize("seed", ["4294967296", "-1", "1e3"])
def test_seed_outside_the_numpy_range_is_refused_before_the_study(short, tmp_path, capsys, seed):
    assert main(_argv(short, tmp_path / "o", seed=seed)) == 2  # the parser's one line, through cli_main
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--seed" in err and "4294967295" in err
    assert not (tmp_path / "o").exists()


def test_the_largest_seed_resumes(short, tmp_path):
    assert main(_argv(short, tmp_path, trials=1, seed="4294967295")) == 0
    assert main(_argv(short, tmp_path, trials=1, seed="4294967295")) == 0  # sampler seed (seed + 1) mod 2^32
    assert _states(tmp_path) == ["COMPLETE", "COMPLETE"]


def test_a_study_db_of_another_optuna_version_is_one_line(short, tmp_path, capsys):
    assert main(_argv(short, tmp_path, trials=1)) == 0
    with sqlite3.connect(tmp_path / "study.db") as con:
        con.execute("UPDATE alembic_version SET version_num = 'v99.0.0'")
    con.close()
    capsys.readouterr()
    assert main(_argv(short, tmp_path, trials=1)) == 2
    _one_error_line(capsys.readouterr().err, "study.db")


def test_a_dev_null_study_db_is_one_line(short, tmp_path, capsys):
    (tmp_path / "study.db").symlink_to(os.devnull)
    assert main(_argv(short, tmp_path, trials=1)) == 2
    _one_error_line(capsys.readouterr().err, "study.db")


def test_a_study_db_locked_by_another_program_is_one_line(short, tmp_path, capsys):
    assert main(_argv(short, tmp_path, trials=1)) == 0
    con = sqlite3.connect(tmp_path / "study.db", isolation_level=None, timeout=0.1)
    con.execute("BEGIN EXCLUSIVE")
    try:
        capsys.readouterr()
        assert main(_argv(short, tmp_path, trials=1)) == 2
        _one_error_line(capsys.readouterr().err, "study.db")
    finally:
        con.close()


def test_a_full_disk_while_telling_is_one_line_and_no_trial_stays_running(short, tmp_path, monkeypatch, capsys):
    import sqlalchemy.exc

    real, calls = study_mod._tell, []

    def full(*a, **k):
        calls.append(1)
        if len(calls) == 2:  # the first trial of the batch
            raise sqlalchemy.exc.OperationalError("INSERT", {}, sqlite3.OperationalError("database or disk is full"))
        return real(*a, **k)

    monkeypatch.setattr(study_mod, "_tell", full)
    assert main(_argv(short, tmp_path, trials=3, batch=2)) == 2
    _one_error_line(capsys.readouterr().err, "database or disk is full")
    assert _states(tmp_path) == ["COMPLETE", "FAIL", "FAIL"]


def test_sigterm_while_writing_the_outputs_is_one_line_and_leaves_no_staging(short, tmp_path):
    code = ("import os, signal, sys\nimport smc_gym.tuning.gains as r\nreal = r.best_yaml\n"
            "def best_yaml(*a, **k):\n    os.kill(os.getpid(), signal.SIGTERM)\n    return real(*a, **k)\n"
            "r.best_yaml = best_yaml\nfrom smc_gym.tune import main\nsys.exit(main(sys.argv[1:]))")
    proc = subprocess.run([sys.executable, "-c", code, *_argv(short, tmp_path, trials=1)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr
    assert proc.stderr.strip().splitlines() == ["python -m smc_gym.tune: terminated by SIGTERM"]
    assert not [p.name for p in tmp_path.iterdir() if "staging" in p.name]
    assert not (tmp_path / "trials.csv").exists()
    assert _states(tmp_path) == ["COMPLETE"]


@pytest.mark.parametrize("name", ["two\nlines", "tab\there", ""])
def test_a_name_with_control_characters_is_refused(short, tmp_path, capsys, name):
    assert main(_argv(short, tmp_path / "o", "--name", name)) == 2
    _one_error_line(capsys.readouterr().err, "--name")
    assert not (tmp_path / "o").exists()


def test_best_yaml_is_byte_identical_on_a_rerun(short, tmp_path):
    assert main(_argv(short, tmp_path / "o", "--no-budget", trials=3)) == 0
    first = (tmp_path / "o" / "best.yaml").read_bytes()
    assert b"wall time" not in first
    (tmp_path / "o").rename(tmp_path / "first")
    assert main(_argv(short, tmp_path / "o", "--no-budget", trials=3)) == 0
    assert (tmp_path / "o" / "best.yaml").read_bytes() == first


def test_frozen_gains_keep_their_start_value_in_every_trial(short, tmp_path, monkeypatch):
    seen = []
    real = space_mod.evaluate_candidates

    def record(configs, *a, **k):
        seen.extend(configs)
        return real(configs, *a, **k)

    monkeypatch.setattr(space_mod, "evaluate_candidates", record)
    settings = TuneSettings("proposed", (str(short),), 5, tmp_path, seed=3, batch=2, jobs=1, progress=False,
                            freeze=("k1", "surface.c2"))
    _, space, _ = run_study(settings)
    assert len(seen) >= 4 and {p.key for p in space.params}.isdisjoint({"reaching.k1", "surface.c2"})
    assert all(c.reaching.k1 == 2.0 and c.surface.c2 == 1.0 for c in seen)
    assert len({c.reaching.k2 for c in seen}) > 1  # the others are searched
    with pytest.raises(study_mod.TuneError, match="froze"):  # a resume must freeze the same gains
        run_study(TuneSettings("proposed", (str(short),), 1, tmp_path, seed=3, batch=1, jobs=1, progress=False))


def test_freeze_of_an_unknown_gain_is_one_line(short, tmp_path, capsys):
    assert main(_argv(short, tmp_path, "--freeze", "k9")) == 2
    _one_error_line(capsys.readouterr().err, "tunable")


def test_the_last_line_counts_the_trials_within_budget(short, tmp_path, capsys):
    assert main(_argv(short, tmp_path, trials=4, batch=3)) == 0
    out = capsys.readouterr().out.strip()
    rows = list(csv.DictReader(open(tmp_path / "trials.csv")))
    ok = sum(r["feasible"] == "true" for r in rows)
    over = sum(r["state"] == "COMPLETE" and r["feasible"] == "false" for r in rows)
    assert f"of 4 ({ok} of 4 within budget, {over} over budget, {4 - ok - over} failed or rejected)" in out


HIDE_OPTUNA = "import sys\nsys.modules['optuna'] = None\nfrom smc_gym.{mod} import main\nsys.exit(main(sys.argv[1:]))"


@pytest.mark.parametrize("mod, argv", [
    ("tune", ["--controller", "proposed", "--scenarios", "light-arm", "--trials", "1"]),
    ("tune_agent", ["--algo", "ppo", "--trials", "1", "--timesteps", "100000"]),
])
def test_without_optuna_one_line_names_the_extra_and_out_is_not_created(tmp_path, mod, argv):
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-c", HIDE_OPTUNA.format(mod=mod), *argv, "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'pip install "smc-gym[tune]"' in lines[0] and "error" in lines[0], proc.stderr
    assert not out.exists()
