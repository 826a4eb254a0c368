"""The evaluator CLI end to end on short horizons: outputs, determinism, batching, bad input.

Runs call ``smc_gym.evaluate.main(argv)`` in-process (fast, and lets tests inject failures); one
subprocess test checks the real ``python -m smc_gym.evaluate`` exit status and stderr.
"""
import csv
import io
import subprocess
import sys
from pathlib import Path

import json
import os

import numpy as np
import pytest

from smc_gym import evaluate as ev
from smc_gym.envs import OBS_E, OBS_EDOT
from smc_gym.leaderboard import plan as lb_plan
from smc_gym.leaderboard import run as lb_run
from smc_gym.scenarios import load_scenario

H = "0.03"  # [s] horizon override: 30 steps
BASE = ["--horizon", H, "--seeds", "1", "--quiet"]
TEXT_OUTPUTS = ("results.csv", "provenance.json", "leaderboard.md", "paper_check.md")


class PDPolicy:
    """A stand-in policy with the predict contract (tests only): PD on the measured error, and a
    (n, 3, 2) state that integrates |e|, which it says is worth a trace (``state_trace``), so the
    state-recording path is exercised."""

    state_trace = True

    def __init__(self, env, kp=400.0, kd=40.0):
        self.tau_max = np.asarray(env.tau_max, dtype=np.float64)
        self.kp, self.kd = kp, kd

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        n = obs.shape[0]
        state = np.zeros((n, 3, 2)) if state is None else np.where(np.asarray(episode_start)[:, None, None], 0.0, state)
        tau = -(self.kp * obs[:, OBS_E] + self.kd * obs[:, OBS_EDOT])
        new = state + np.abs(obs[:, OBS_E])[:, None, :]
        return np.clip(tau / self.tau_max, -1, 1).astype(np.float32), new


class NaNPolicy(PDPolicy):
    """Returns a non-finite action: the env terminates at the first step."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        a, s = super().predict(observation, state, episode_start)
        return np.full_like(a, np.nan), s


class TrainedPD(PDPolicy):
    """A stand-in with the attribute a trained agent carries."""

    train_seed = 7


@pytest.fixture
def extra_policies(monkeypatch):
    """Add 'pd' (stand-in), 'pd7' (with a train_seed), 'nan' (terminates) and 'ghost' (files missing) to the
    evaluator's registry."""
    from smc_gym import policies

    def names():
        return sorted([*policies.policy_names(), "pd", "pd7", "nan", "ghost"])

    def make(name, env, **kw):
        if name == "pd":
            return PDPolicy(env)
        if name == "pd7":
            return TrainedPD(env)
        if name == "nan":
            return NaNPolicy(env)
        if name == "ghost":
            raise policies.PolicyUnavailable("agents/ghost/model.zip not found; train it first")
        return policies.make_policy(name, env, **kw)

    monkeypatch.setattr(lb_plan, "policy_api", lambda: (names, make, policies.PolicyUnavailable))


def read_csv(path):
    """A plain CSV: the first line is the header, no comment lines."""
    text = Path(path).read_text()
    assert not any(ln.startswith("#") for ln in text.splitlines())
    return list(csv.DictReader(io.StringIO(text)))


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()} \
        | {str(p.relative_to(folder)) + "/": b"" for p in sorted(folder.rglob("*")) if p.is_dir()}


# --- end to end -------------------------------------------------------------------------------------
@pytest.mark.slow
def test_end_to_end_all_outputs(tmp_path, capsys):
    out = tmp_path / "lb"
    scen = "case1,case2,initial-conditions"
    assert ev.main(["--scenarios", scen, "--controllers", "controller2,controller3,controller4,proposed", "--out", str(out),
                    "--horizon", "0.05", "--seeds", "1", "--tracks", "all"]) == 0
    captured = capsys.readouterr()
    assert "case1: 1." in captured.out  # ranked summary
    for name in (*TEXT_OUTPUTS, "settling_sweep.csv"):
        assert (out / name).is_file(), name
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figs == sorted(["fig1_tracking.png", "fig2_error.png", "fig3_torque.png", "fig4_v1.png", "fig5_v2.png",
                           "fig6_v3.png", "fig7_initial_conditions.png", "fig8_noise_error.png",
                           "fig9_noise_torque.png", "fig10_settling_vs_initial_error.png",
                           "fig11_errors_all_scenarios.png"])
    assert not list(out.glob(".evaluate-*"))  # no staging left

    rows = read_csv(out / "results.csv")
    from smc_gym.tracks import track_names  # every track's re-run follows the main run's rows (track '')
    assert sorted({r["track"] for r in rows}) == sorted(["", *track_names()])
    rows = [r for r in rows if r["track"] == ""]
    assert list(rows[0])[:6] == ["scenario", "controller", "seed", "joint", "rmse_deg", "aae_deg"]
    for col in ("settling_time_s", "max_err_2nd_half_deg", "control_effort_N2m2s", "chattering_Nm", "saturation_frac"):
        assert col in rows[0]
    controllers = sorted({r["controller"] for r in rows})
    assert controllers == ["controller2", "controller3", "controller4", "proposed"]
    # one row per (scenario, controller, seed, joint); initial-conditions has 4 q0's x 1 seed
    keys = [(r["scenario"], r["controller"], r["seed"], r["joint"]) for r in rows]
    assert len(keys) == len(set(keys)) == 4 * 2 * (1 + 1 + 4)
    assert keys == sorted(keys, key=lambda k: (k[0], k[1], int(k[2]), int(k[3])))
    assert {r["seed"] for r in rows if r["scenario"] == "initial-conditions"} == {"0", "1", "2", "3"}

    md = (out / "leaderboard.md").read_text()
    for scn in scen.split(","):
        assert f"## {scn}" in md
    assert "config sha256:" in md and "versions:" in md and "seeds per initial condition:" in md
    pc = (out / "paper_check.md").read_text()
    assert "0.2958/0.3214" in pc  # Table 1 quoted
    claims = pc[pc.index("## Claims"):]
    assert claims.count("**holds**") + claims.count("**does not hold**") == 6
    assert "### Read as radians, against table1-radians" in pc and "needs table1-radians" in pc  # not run here


def test_deterministic_bytes_and_independent_of_jobs(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    args = ["--scenarios", "case2,initial-conditions", "--controllers", "proposed,controller4", "--seeds", "2",
            "--horizon", H, "--quiet", "--no-figures"]
    assert ev.main([*args, "--out", str(a), "--jobs", "1"]) == 0
    assert ev.main([*args, "--out", str(b), "--jobs", "2"]) == 0
    def without_command(p):  # the command as given names --out and --jobs; nothing else may differ
        return [ln for ln in p.read_bytes().splitlines() if b"command" not in ln]

    for name in (*TEXT_OUTPUTS, "settling_sweep.csv"):
        assert without_command(a / name) == without_command(b / name), name
    assert ev.main([*args, "--out", str(a), "--jobs", "2"]) == 0
    c = {name: (a / name).read_bytes() for name in TEXT_OUTPUTS}
    assert ev.main([*args, "--out", str(a), "--jobs", "2"]) == 0  # the same command: byte-identical
    assert c == {name: (a / name).read_bytes() for name in TEXT_OUTPUTS}


def test_one_batch_per_scenario_and_policy(tmp_path, monkeypatch):
    """Every seed and initial condition of a scenario is a row of one native vector env batch."""
    from smc_gym.envs import TwoLinkTrackingVectorEnv

    seen, envs = [], []
    real, real_env = lb_run.run_batch, lb_plan.make_env

    def spy(job, *a, **kw):
        seen.append((job.scenario_name, job.controller, None, job.seeds.tolist(), job.q0.copy(), job.ic.tolist()))
        return real(job, *a, **kw)

    def spy_env(sc, n):
        env = real_env(sc, n)
        envs.append((sc.name, n, type(env)))
        return env

    monkeypatch.setattr(lb_run, "run_batch", spy)
    monkeypatch.setattr(lb_plan, "make_env", spy_env)
    assert ev.main(["--scenarios", "case1,initial-conditions", "--controllers", "proposed", "--seeds", "3",
                    "--seed", "10", "--horizon", H, "--quiet", "--no-figures", "--jobs", "1", "--tracks", "none",
                    "--out", str(tmp_path / "o")]) == 0
    assert sorted(s[:2] for s in seen) == [("case1", "proposed"), ("initial-conditions", "proposed")]
    by = {s[0]: s for s in seen}
    assert ("case1", 3, TwoLinkTrackingVectorEnv) in envs  # the batch is one native vector env
    assert by["case1"][3] == [10, 11, 12]  # row i gets seed base + i
    n_ic, n_sweep = 4, len(ev.SWEEP_ERRORS)
    assert len(by["initial-conditions"][3]) == 3 * n_ic + n_sweep
    assert by["initial-conditions"][3] == list(range(10, 10 + 3 * n_ic + n_sweep))
    assert by["initial-conditions"][5][: 3 * n_ic] == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3]
    np.testing.assert_allclose(by["initial-conditions"][4][3], [0.5, 0.5])


def test_policy_state_recorded_and_stand_in_runs(tmp_path, extra_policies):
    """A job is a picklable spec; the worker rebuilds env and policy from it."""
    import pickle

    sc = load_scenario("case1", horizon=0.02)
    job = ev.Job(sc.to_dict(), "pd", *lb_plan.batch_rows(sc, 2, 0), 0.5)
    job = pickle.loads(pickle.dumps(job))
    res = ev.run_batch(job)
    assert res.trace["v"].shape == (1, 20, 3, 2)
    assert res.metrics["rmse_deg"].shape == (2, 2)
    assert res.n_steps.tolist() == [20, 20]


def test_unavailable_agent_skipped_and_terminating_policy_ranked_last(tmp_path, capsys, extra_policies):
    out = tmp_path / "o"
    assert ev.main(["--scenarios", "case1", "--controllers", "proposed,nan,ghost,pd", "--out", str(out),
                    *BASE, "--no-figures"]) == 0
    err = capsys.readouterr().err
    notices = [ln for ln in err.splitlines() if "ghost" in ln]
    assert len(notices) == 1 and notices[0].startswith("notice: skipping ghost")
    md = (out / "leaderboard.md").read_text()
    table = [ln for ln in md.splitlines() if ln.startswith("| ") and ln[2:3].isdigit()]
    assert table[-1].startswith("| 3 | nan |") and "terminated early" in table[-1]
    assert "skipped (files missing, see the notice on stderr): ghost" in md
    rows = read_csv(out / "results.csv")
    nan_rows = [r for r in rows if r["controller"] == "nan"]
    assert nan_rows and all(r["terminated"] == "1" and r["note"] == "non-finite action" for r in nan_rows)
    assert {r["controller"] for r in rows} == {"proposed", "nan", "pd"}


def test_scenario_seeds_and_no_fake_spread(tmp_path):
    """case1 declares 1 seed (deterministic), case2 leaves it to --seeds (default 5); --seeds overrides both."""
    out = tmp_path / "o"
    common = ["--scenarios", "case1,case2", "--controllers", "proposed,controller2", "--horizon", H, "--quiet",
              "--no-figures"]
    assert ev.main([*common, "--out", str(out)]) == 0
    rows = read_csv(out / "results.csv")
    seeds = {s: sorted({int(r["seed"]) for r in rows if r["scenario"] == s}) for s in ("case1", "case2")}
    assert seeds == {"case1": [0], "case2": [0, 1, 2, 3, 4]}
    assert json.loads((out / "provenance.json").read_text())["seeds"]["per_initial_condition"] == {"case1": 1, "case2": 5}
    md = (out / "leaderboard.md").read_text()
    case1, case2 = md[md.index("## case1"):md.index("## case2")], md[md.index("## case2"):md.index("## Paper check")]
    assert "±" not in case1 and "1 run per controller (1 seed x 1 initial condition" in case1
    assert "±" in case2 and "5 runs per controller (5 seeds" in case2
    assert ev.main([*common, "--seeds", "2", "--out", str(tmp_path / "p")]) == 0
    assert {r["seed"] for r in read_csv(tmp_path / "p" / "results.csv")} == {"0", "1"}


def test_settling_sweep_only_where_the_scenario_asks(tmp_path, monkeypatch):
    y = tmp_path / "ics.yaml"
    y.write_text("extends: case1\nname: ics\nevaluation: {initial_conditions: [[0.2, 0.8], [0.5, 0.5]]}\n")
    out = tmp_path / "o"
    assert ev.main(["--scenarios", str(y), "--controllers", "proposed", *BASE, "--no-figures", "--out", str(out)]) == 0
    assert not (out / "settling_sweep.csv").exists()
    assert len(read_csv(out / "results.csv")) == 2 * 2  # 2 initial conditions x 1 seed x 2 joints, no sweep rows


def test_plain_outputs_provenance_and_no_machine_paths(tmp_path, monkeypatch, extra_policies):
    import pandas as pd

    monkeypatch.chdir(tmp_path)
    desc = 'pipe | and <b>html</b> & "quotes", a comma'  # (a newline is refused at the door: test_hostile_values)
    (tmp_path / "odd.yaml").write_text(f"extends: case1\nname: odd\ndescription: {json.dumps(desc)}\n")
    argv = ["--scenarios", f"{tmp_path / 'odd.yaml'},initial-conditions", "--controllers", "proposed,pd7", *BASE,
            "--no-figures", "--out", "lb"]
    assert ev.main(argv) == 0
    out = tmp_path / "lb"
    for name in ("results.csv", "settling_sweep.csv"):
        df = pd.read_csv(out / name)  # default settings
        assert list(df.columns)[:4] == ["scenario", "controller", "seed", "joint"] and len(df) > 0
    df = pd.read_csv(out / "results.csv", dtype=str, keep_default_na=False)
    assert set(df[df.controller == "pd7"].train_seed) == {"7"} and set(df[df.controller == "proposed"].train_seed) == {""}
    prov = json.loads((out / "provenance.json").read_text())
    assert {"command", "seeds", "config_sha256", "versions", "platform"} <= set(prov)
    assert prov["command"] == ("python -m smc_gym.evaluate --scenarios odd.yaml,initial-conditions --controllers "
                               "proposed,pd7 --horizon 0.03 --seeds 1 --quiet --no-figures --out DIR")
    md = (out / "leaderboard.md").read_text()
    assert "pipe \\| and &lt;b&gt;html&lt;/b&gt; &amp; \"quotes\", a comma" in md
    assert "<b>" not in md
    for p in out.rglob("*"):
        if p.is_file():
            text = p.read_text()
            for machine in (str(tmp_path), str(Path.home()), os.getcwd(), "/work/"):
                assert machine not in text, (p.name, machine)


def test_tiny_scenario_file(tmp_path):
    y = tmp_path / "tiny.yaml"
    y.write_text("name: tiny\nhorizon: 0.02\n")
    out = tmp_path / "o"
    assert ev.main(["--scenarios", str(y), "--controllers", "proposed", "--seeds", "1", "--quiet",
                    "--out", str(out)]) == 0
    rows = read_csv(out / "results.csv")
    assert {r["scenario"] for r in rows} == {"tiny"} and len(rows) == 2
    assert (out / "figures" / "fig1_tracking.png").is_file()


@pytest.mark.slow
def test_stale_outputs_of_an_earlier_run_removed(tmp_path):
    out = tmp_path / "o"
    common = ["--controllers", "proposed", "--seeds", "1", "--horizon", H, "--quiet", "--out", str(out)]
    assert ev.main(["--scenarios", "initial-conditions", *common]) == 0
    assert (out / "settling_sweep.csv").is_file() and (out / "figures" / "fig7_initial_conditions.png").is_file()
    (out / "notes.txt").write_text("mine")
    assert ev.main(["--scenarios", "case1", *common]) == 0
    assert not (out / "settling_sweep.csv").exists() and not (out / "figures" / "fig7_initial_conditions.png").exists()
    assert (out / "figures" / "fig1_tracking.png").is_file() and (out / "notes.txt").read_text() == "mine"


def test_config_hash_tracks_settings(tmp_path):
    def digest(*extra):
        out = tmp_path / f"o{len(list(tmp_path.iterdir()))}"
        assert ev.main(["--scenarios", "case1", "--controllers", "proposed", *BASE, "--no-figures", "--out", str(out),
                        *extra]) == 0
        return json.loads((out / "provenance.json").read_text())["config_sha256"]

    base = digest()
    assert digest() == base
    assert digest("--settle-threshold", "0.25") != base
    assert digest("--horizon", "0.04") != base


def test_help_and_real_exit_status(tmp_path):
    r = subprocess.run([sys.executable, "-m", "smc_gym.evaluate", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "--scenarios" in r.stdout and "--out" in r.stdout
    r = subprocess.run([sys.executable, "-m", "smc_gym.evaluate", "--scenarios", "nope", "--out", str(tmp_path / "x")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr and "unknown scenario 'nope'" in r.stderr
    assert not (tmp_path / "x").exists()


# --- bad input: exit 2, one line, DIR untouched ------------------------------------------------------
@pytest.fixture
def populated(tmp_path):
    """DIR with the outputs of an earlier (stand-in) run."""
    out = tmp_path / "lb"
    (out / "figures").mkdir(parents=True)
    for name in TEXT_OUTPUTS:
        (out / name).write_text(f"old {name}\n")
    (out / "figures" / "fig1_tracking.png").write_bytes(b"old png")
    return out


def _yaml(tmp_path, text, name="bad.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


BAD = {
    "unknown scenario": (lambda t: ["--scenarios", "nope"], "unknown scenario 'nope'; known: case1, case2"),
    "unknown controller": (lambda t: ["--controllers", "proposed,nope"],
                           "unknown controller 'nope'; known: computed-torque, "),
    "malformed yaml": (lambda t: ["--scenarios", _yaml(t, "name: x\nhorizon: [1, 2\ndt: 0.001\n")], "line 3, column"),
    "unknown key": (lambda t: ["--scenarios", _yaml(t, "name: x\nhorizonn: 1.0\n")], "horizonn: unknown key"),
    "out of range in yaml": (lambda t: ["--scenarios", _yaml(t, "name: x\ndt: -0.001\n")], "dt: -0.001 is out of range"),
    "malformed controller yaml": (lambda t: ["--controllers", _yaml(t, "name: c\nsurface: {kind: linear\n", "c.yaml")],
                                  "malformed YAML"),
    "out of range controller gain": (lambda t: ["--controllers", _yaml(t, "name: c\nsurface: {kind: linear, c1: -1.0}\n",
                                                                       "c.yaml")], "c1"),
    "out of range seeds": (lambda t: ["--seeds", "0"], "--seeds 0: allowed 1..1000"),
    "out of range horizon": (lambda t: ["--horizon", "-1"], "horizon: -1.0 is out of range"),
    "out of range threshold": (lambda t: ["--settle-threshold", "0"], "--settle-threshold=0.0"),
    "not a number": (lambda t: ["--seeds", "many"], "invalid int value: 'many'"),
    "unknown option": (lambda t: ["--bogus"], "unrecognized arguments: --bogus"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input(case, tmp_path, populated, capsys):
    make_args, message = BAD[case]
    before = snapshot(populated)
    argv = ["--scenarios", "case1", "--controllers", "proposed", "--seeds", "1", "--horizon", H, "--quiet",
            "--out", str(populated)]
    argv += make_args(tmp_path)
    assert ev.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: "), err
    assert message in err and "Traceback" not in err
    if case == "unknown controller":
        assert all(n in err for n in ("controller3", "controller4", "proposed"))
    assert snapshot(populated) == before


def test_unwritable_out(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    for out, message in ((f, "exists and is not a directory"), (f / "sub", f"{f} exists and is not a directory")):
        assert ev.main(["--scenarios", "case1", "--controllers", "proposed", *BASE, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert f.read_text() == "x"


def test_figures_path_blocked(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "figures").write_text("not a folder")
    before = snapshot(out)
    assert ev.main(["--scenarios", "case1", "--controllers", "proposed", *BASE, "--out", str(out)]) == 2
    assert "figures exists and is not a directory" in capsys.readouterr().err
    assert snapshot(out) == before


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_injected_midway_failure_leaves_dir_untouched(jobs, populated, capsys, monkeypatch):
    real = lb_run.run_batch

    def flaky(job, *a, **kw):
        if job.controller == "controller3":
            raise RuntimeError("injected failure")
        return real(job, *a, **kw)

    monkeypatch.setattr(lb_run, "run_batch", flaky)
    before = snapshot(populated)
    assert ev.main(["--scenarios", "case1,case2", "--controllers", "proposed,controller3,controller4",
                    "--out", str(populated), *BASE, "--jobs", jobs]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a run failed: RuntimeError: injected failure" in err, err
    assert snapshot(populated) == before


def test_failure_while_writing_leaves_dir_untouched(populated, capsys, monkeypatch):
    from smc_gym.paper import figures

    def broken(*a, **kw):
        raise OSError("disk full (injected)")

    monkeypatch.setattr(figures, "make_figures", broken)
    before = snapshot(populated)
    assert ev.main(["--scenarios", "case1", "--controllers", "proposed", "--out", str(populated), *BASE]) == 2
    assert "disk full (injected)" in capsys.readouterr().err
    assert snapshot(populated) == before


def test_failed_run_does_not_create_out(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(lb_run, "run_batch", lambda *a, **k: (_ for _ in ()).throw(RuntimeError("boom")))
    out = tmp_path / "new" / "lb"
    assert ev.main(["--scenarios", "case1", "--controllers", "proposed", *BASE, "--jobs", "1", "--out", str(out)]) == 2
    assert not (tmp_path / "new").exists()


@pytest.mark.slow
def test_jobs_are_plain_specs_a_fresh_process_rebuilds(tmp_path):
    """What Ray needs: the worker function is importable and a job pickles; a spawned process (no forked
    state, no planning cache) rebuilds env and policy from the spec and gets the same numbers."""
    from smc_gym.parallel import run_tasks

    req = lb_plan.PlanRequest(("case2",), ("proposed", "controller4"), 2, 0, 0.02)
    plan = lb_plan.build_plan(req)
    here = [lb_run.run_job(j) for j in plan.jobs]
    lb_plan._BUILT.clear()  # a fresh worker has no cache
    there = run_tasks(lb_run.run_job, plan.jobs, jobs=2, start_method="spawn")
    for a, b in zip(here, there, strict=True):
        assert (a.scenario, a.controller) == (b.scenario, b.controller)
        for col in a.metrics:
            np.testing.assert_array_equal(a.metrics[col], b.metrics[col])


def test_a_worker_killed_mid_run_is_one_line_exit_2_and_dir_untouched(populated, capsys, monkeypatch):
    parent = os.getpid()
    real = lb_run.run_batch

    def killed(job):
        if job.controller == "controller3" and os.getpid() != parent:  # only ever a forked worker
            os.kill(os.getpid(), 9)
        return real(job)

    monkeypatch.setattr(lb_run, "run_batch", killed)
    before = snapshot(populated)
    assert ev.main(["--scenarios", "case1,case2", "--controllers", "proposed,controller3", "--out", str(populated),
                    *BASE, "--jobs", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "WorkerDied" in err and "case" in err and "controller3" in err, err
    assert snapshot(populated) == before


def test_sigterm_mid_run_exit_143_one_line_dir_untouched(populated):
    """python -m smc_gym.evaluate runs under cli_main: SIGTERM stops the workers and removes the staging."""
    import signal
    import time

    before = snapshot(populated)
    p = subprocess.Popen([sys.executable, "-m", "smc_gym.evaluate", "--scenarios", "case1,case2", "--controllers",
                          "proposed,controller2", "--horizon", "60", "--seeds", "2", "--quiet", "--out", str(populated)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        end = time.monotonic() + 120
        children = Path(f"/proc/{p.pid}/task/{p.pid}/children")
        while len(children.read_text().split()) < 2:  # both workers are computing
            assert p.poll() is None and time.monotonic() < end, p.stderr.read() if p.poll() is not None else "slow"
            time.sleep(0.1)
        time.sleep(0.5)
        assert list(populated.glob(".evaluate-staging-*"))  # mid-run: the new set is being staged
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 128 + signal.SIGTERM and err == "terminated by SIGTERM\n", err
    assert snapshot(populated) == before


def test_table1_radians_reading_as_printed(tmp_path):
    """The closed loop on table1-radians gives the numbers the paper check prints (to its precision)."""
    out = tmp_path / "o"
    assert ev.main(["--scenarios", "table1-radians", "--controllers", "proposed,controller2,controller3,controller4",
                    "--quiet", "--no-figures", "--out", str(out)]) == 0
    pc = (out / "paper_check.md").read_text()
    section = pc[pc.index("### Read as radians"):pc.index("### What each reading implies")]
    assert ("| Proposed (controller 1) | 16.95/18.41 | 19.07/21.45 | 12.5%/16.5% | 8.47/9.02 | 7.74/10.52 | "
            "8.6%/16.6% |") in section
    assert ("Reproduced: **holds**. worst deviation over the 16 numbers 16.9% (controller2 AAE j2); over the 12 ratios "
            "controller k / proposed 6.8% (controller3 AAE j1).") in section


# --- training seeds and the tuned table -------------------------------------------------------------
def test_every_training_seed_runs_and_the_agent_is_one_entry(tmp_path):
    from smc_gym.policies.agents import AGENTS_DIR, agent_seeds

    seeds = agent_seeds(AGENTS_DIR / "residual-sac")
    if len(seeds) < 2:
        pytest.skip("residual-sac has fewer than 2 trained seeds here")
    args = ["--scenarios", "case1", "--controllers", "proposed,proposed-tuned,residual-sac", "--tracks", "none", *BASE]
    assert ev.main([*args, "--out", str(tmp_path / "a"), "--jobs", "2"]) == 0  # with figures (merged traces)
    assert ev.main([*args, "--out", str(tmp_path / "b"), "--jobs", "1", "--no-figures"]) == 0
    rows = read_csv(tmp_path / "a" / "results.csv")
    assert sorted({r["train_seed"] for r in rows if r["controller"] == "residual-sac"}) == sorted(map(str, seeds))
    assert {r["train_seed"] for r in rows if r["controller"] != "residual-sac"} == {""}
    md = (tmp_path / "a" / "leaderboard.md").read_text()
    label = f"(range of {len(seeds)} seeds)" if len(seeds) < 5 else f"(95% bootstrap interval, n = {len(seeds)} seeds, IQM"
    assert label in md and "no confidence level is claimed" in md
    case1 = md.split("\n## case1\n")[1].split("\n## ")[0]
    assert case1.count("| residual-sac |") == 2  # one entry in the ranked and in the further table
    assert "| residual-sac | sac residual on proposed |" in md.split("## RL agents: training budgets")[1]
    tuned = md.split("## Tuned at equal effort")[1]
    assert "| proposed |" in tuned and "| 1 | proposed-tuned |" in tuned
    for name in ("results.csv", "leaderboard.md"):  # --jobs 1 and 2 agree (the figure list aside)
        a, b = ((tmp_path / d / name).read_bytes().split(b"## Figures")[0].rstrip().splitlines() for d in "ab")
        assert [x for x in a if b"command" not in x] == [x for x in b if b"command" not in x], name
