"""python -m smc_gym.tune: resume, deployable best.yaml, the budget as a constraint, rejected proposals,
reproducibility, bad input, Ctrl-C, the Ray backend. Scenarios are light-arm cut to a short horizon."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import optuna
import pytest

import smc_gym
from smc_gym.metrics import chattering, rmse_deg
from smc_gym.scenarios import load_scenario
from smc_gym.tune import main
from smc_gym.leaderboard.plan import make_env
from smc_gym.tuning.rollout import evaluate_configs
from smc_gym.tuning.gains import TuneSettings, open_study, run_study
from smc_gym.tuning.space import evaluate_candidates
from smc_gym.tuning.study import Interrupted, best_trial

from conftest import tune_argv

def _run(short, out, *extra, trials=4, batch=3):
    return main(tune_argv(short, out, *extra, trials=trials, batch=batch))


def _rows(out) -> list[dict]:
    with open(Path(out) / "trials.csv") as fh:
        return list(csv.DictReader(fh))


def _study(out):
    return optuna.load_study(study_name="proposed@short-light", storage=f"sqlite:///{Path(out) / 'study.db'}")


def test_resume_adds_trials_to_the_same_study(short, tmp_path):
    assert _run(short, tmp_path, trials=3) == 0
    assert len(_study(tmp_path).trials) == 3
    assert _run(short, tmp_path, trials=2) == 0
    study = _study(tmp_path)
    assert [t.number for t in study.trials] == [0, 1, 2, 3, 4]
    assert sum(bool(t.user_attrs.get("start")) for t in study.trials) == 1  # the start config only once
    assert len(_rows(tmp_path)) == 5
    assert len(study.user_attrs["runs"]) == 2


def test_best_yaml_deploys_and_reproduces_the_recorded_objective(short, tmp_path):
    assert _run(short, tmp_path, "--no-budget", trials=6) == 0
    best = min((r for r in _rows(tmp_path) if r["feasible"] == "true"), key=lambda r: float(r["rmse_deg"]))
    sc = load_scenario(short)
    env = make_env(sc, 1)
    policy = smc_gym.make_policy(str(tmp_path / "best.yaml"), env)
    assert policy.name == "proposed-tuned"
    obs, _ = env.reset(seed=0)
    E, TAU, state = [], [], None
    for _ in range(env.max_steps):
        action, state = policy.predict(obs, state)
        obs, _, _, _, info = env.step(action)
        E.append(info["tracking_error"])
        TAU.append(info["torque"])
    E, TAU = np.array(E), np.array(TAU)
    assert float(rmse_deg(E).mean()) == pytest.approx(float(best["rmse_deg"]), rel=1e-9)
    assert float(np.abs(TAU).max()) == pytest.approx(float(best["peak_torque_Nm"]), rel=1e-9)
    assert float(chattering(TAU).mean()) == pytest.approx(float(best["chattering_Nm"]), rel=1e-9)
    assert int(best["number"]) != 0  # the tuned gains, not the starting config


def test_over_budget_trial_is_never_best(short, tmp_path):
    assert _run(short, tmp_path, trials=8, batch=4) == 0
    rows = [r for r in _rows(tmp_path) if r["state"] == "COMPLETE"]
    start = next(r for r in rows if r["number"] == "0")
    over = [r for r in rows if r["feasible"] == "false"]
    best = best_trial(_study(tmp_path))
    assert over and min(float(r["rmse_deg"]) for r in over) < best.value  # a tempting infeasible trial exists
    assert best.user_attrs["feasible"]
    assert best.user_attrs["peak_torque"] <= float(start["peak_torque_Nm"]) * (1 + 1e-9)
    assert best.user_attrs["chattering"] <= float(start["chattering_Nm"]) * (1 + 1e-9)


def test_best_trial_skips_infeasible_synthetic():
    study = optuna.create_study()
    dist = {"x": optuna.distributions.FloatDistribution(0, 1)}
    for value, feasible in ((1.0, True), (0.1, False), (0.5, True)):
        study.add_trial(optuna.trial.create_trial(params={"x": value}, distributions=dist, value=value,
                                                  user_attrs={"feasible": feasible}))
    assert best_trial(study).value == 0.5


def test_coupled_constraint_violation_is_a_rejected_trial(short, tmp_path):
    assert _run(short, tmp_path, trials=1) == 0
    settings = TuneSettings("proposed", (str(short),), 1, tmp_path, seed=3, batch=1, jobs=1, progress=False)
    open_study(settings).enqueue_trial({"surface.w1_frac": 1.5})  # w1 = 1.5 * 2 (a3 - 1) / pi: breaks Eq. (5)
    study, _, _ = run_study(settings)
    t = study.trials[1]
    assert t.state == optuna.trial.TrialState.FAIL
    assert "w1" in t.user_attrs["reason"] and "rejected" in t.user_attrs["reason"]
    assert _run(short, tmp_path, trials=1) == 0  # the study goes on
    assert _rows(tmp_path)[1]["state"] == "FAIL"


def test_seeded_runs_are_reproducible(short, tmp_path):
    assert _run(short, tmp_path / "a", trials=5) == 0
    assert _run(short, tmp_path / "b", trials=5) == 0
    a, b = (tmp_path / d / "trials.csv" for d in "ab")
    assert a.read_bytes() == b.read_bytes()
    assert len(_rows(tmp_path / "a")) == 5


@pytest.mark.parametrize("change, needle", [
    ({"--controller": "nope"}, "nope"),
    ({"--controller": "ppo"}, "ppo"),
    ({"--scenarios": "nowhere"}, "nowhere"),
    ({"--trials": "0"}, "--trials 0"),
    ({"--batch": "0"}, "--batch 0"),
    ({"--max-peak-torque": "-1"}, "--max-peak-torque"),
    ({"--out": "FILE/sub"}, "--out"),
])
def test_bad_input_exits_2_with_one_line(short, tmp_path, capsys, change, needle):
    (tmp_path / "FILE").write_text("a file, not a folder")
    args = {"--controller": "proposed", "--scenarios": str(short), "--trials": "2", "--out": str(tmp_path / "o")}
    args.update({k: (str(tmp_path / v) if k == "--out" else v) for k, v in change.items()})
    argv = [x for kv in args.items() for x in kv] + ["--no-progress"]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err


def test_a_study_db_that_is_not_sqlite_is_one_line(short, tmp_path, capsys):
    (tmp_path / "study.db").write_text("not a database")
    assert _run(short, tmp_path, trials=1) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "study.db" in err and "Traceback" not in err
    assert (tmp_path / "study.db").read_text() == "not a database"


def test_changed_budget_on_resume_is_bad_input(short, tmp_path, capsys):
    assert _run(short, tmp_path, trials=1) == 0
    assert _run(short, tmp_path, "--max-peak-torque", "50", trials=1) == 2
    assert "use a new --out" in capsys.readouterr().err


def test_ctrl_c_keeps_completed_trials(short, tmp_path):
    settings = TuneSettings("proposed", (str(short),), 6, tmp_path, seed=3, batch=3, jobs=1, progress=False)
    seen = []

    def on_trial(trial):
        seen.append(trial.number)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted):
        run_study(settings, on_trial)
    study = _study(tmp_path)
    states = [t.state for t in study.trials]
    assert optuna.trial.TrialState.RUNNING not in states
    assert states[:2] == [optuna.trial.TrialState.COMPLETE] * 2
    assert all(s == optuna.trial.TrialState.FAIL for s in states[2:]) and len(states) == 4


def test_streamed_effort_equals_the_metrics_module(short):
    sc = load_scenario(short)
    base = smc_gym.control.load_controller_config("proposed")
    cfgs = [base, base.with_overrides(k3=10.0)]
    eff = evaluate_configs(cfgs, sc, [0, 1])
    one = evaluate_configs([cfgs[1]], sc, [1])[0]
    assert eff[1].rmse_deg != eff[0].rmse_deg
    assert math.isclose(evaluate_configs([cfgs[1]], sc, [0])[0].rmse_deg + one.rmse_deg, 2 * eff[1].rmse_deg,
                        rel_tol=1e-12)


@pytest.mark.slow
def test_ray_backend_equals_local(short):
    ray = pytest.importorskip("ray")
    sc = load_scenario(short)
    base = smc_gym.control.load_controller_config("proposed")
    cfgs = [base, base.with_overrides(k3=10.0), base.with_overrides(c1=3.0)]
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = evaluate_candidates(cfgs, [sc], [[0]], jobs=2, backend="ray")
    finally:
        ray.shutdown()
    local = evaluate_candidates(cfgs, [sc], [[0]], jobs=1)
    assert remote == local


def test_derived_gains_made_explicit_are_the_same_controller(short):
    from smc_gym.tuning.space import search_space
    from smc_gym.tuning.gains import resolve_derived

    sc = load_scenario(short)
    pid = smc_gym.control.load_controller_config("pid")
    explicit = resolve_derived(pid, sc)
    assert pid.kp is None and explicit.kp is not None
    assert evaluate_configs([pid], sc, [0]) == evaluate_configs([explicit], sc, [0])
    keys = {p.gain for p in search_space(explicit).params}
    assert {"kp", "ki", "kd"} <= keys and not {"kp", "ki", "kd"} & {p.gain for p in search_space(pid).params}
