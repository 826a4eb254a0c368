"""RL hyperparameter search (smc_gym.tune_agent, smc_gym.rl.search): tiny studies write every output and
resume, best.yaml trains, the pruner stops a bad trial, bad search-space files and flags exit 2 with one
line before anything is trained."""
import csv
import math

import optuna
import pytest
import yaml

from smc_gym.config_io import CONFIG_DIR
from smc_gym.rl import search as search_mod
from smc_gym.rl import train as train_mod
from smc_gym.rl.algorithms import ALGOS
from smc_gym.rl.config import AgentConfig, load_agent_config
from smc_gym.rl.search import TrialTask, load_search_space
from smc_gym.tune_agent import main
from smc_gym.tuning.study import storage_url

BASE = {"algo": "ppo", "scenario": "case1", "train_horizon": 0.1, "n_timesteps": 256, "n_envs": 2,
        "eval_freq": 128, "eval_horizon": 0.03, "policy_kwargs": {"net_arch": [8, 8], "log_std_init": -1.0},
        "hyperparams": {"n_steps": 64, "batch_size": 32, "n_epochs": 2}}
SPACE = {"algo": "ppo", "params": {
    "policy_kwargs.log_std_init": {"type": "uniform", "low": -3.0, "high": 0.0},
    "hyperparams.learning_rate": {"type": "loguniform", "low": 1.0e-4, "high": 1.0e-3},
    "policy_kwargs.net_arch": {"type": "categorical", "choices": [[8, 8], [16]]},
    "hyperparams.n_epochs": {"type": "int", "low": 1, "high": 3},
}}


def _write(path, data):
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


@pytest.fixture
def files(tmp_path):
    return _write(tmp_path / "base.yaml", BASE), _write(tmp_path / "space.yaml", SPACE)


def _run(files, out, trials, extra=()):
    base, space = files
    return main(["--algo", "ppo", "--config", str(base), "--space", str(space), "--trials", str(trials),
                 "--timesteps", "384", "--evaluations", "2", "--out", str(out), "--no-progress", *extra])


def _rows(out):
    with open(out / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_search_writes_outputs_and_resume_adds_trials(files, tmp_path):
    out = tmp_path / "study"
    assert _run(files, out, 2) == 0
    assert {"trials.csv", "best.yaml", "optimization_history.png", "study.db"} <= {p.name for p in out.iterdir()}
    first = _rows(out)
    assert [r["number"] for r in first] == ["0", "1"]
    start = first[0]  # trial 0 is the starting config itself
    assert float(start["policy_kwargs.log_std_init"]) == -1.0 and start["policy_kwargs.net_arch"] == "[8, 8]"
    assert float(start["hyperparams.learning_rate"]) == 3e-4 and start["hyperparams.n_epochs"] == "2"
    assert all(r["state"] == "COMPLETE" and int(r["control_periods"]) >= 384 for r in first)
    assert _run(files, out, 2) == 0
    rows = _rows(out)
    assert [r["number"] for r in rows] == ["0", "1", "2", "3"]
    assert rows[:2] == first  # the first run's trials are kept as they were
    study = optuna.load_study(study_name=optuna.get_all_study_names(storage_url(out))[0], storage=storage_url(out))
    assert len(study.trials) == 4
    assert rows[2]["hyperparams.learning_rate"] != rows[1]["hyperparams.learning_rate"]  # not a replay of run 1


def test_best_yaml_is_the_best_trial_and_trains(files, tmp_path, capsys):
    out = tmp_path / "study"
    assert _run(files, out, 3) == 0
    rows = [r for r in _rows(out) if r["state"] == "COMPLETE"]
    best = min(rows, key=lambda r: (float(r["rmse_deg"]), int(r["number"])))
    cfg = load_agent_config(out / "best.yaml")
    assert cfg.policy_kwargs.log_std_init == float(best["policy_kwargs.log_std_init"])
    assert cfg.hyperparams.learning_rate == float(best["hyperparams.learning_rate"])
    assert list(cfg.policy_kwargs.net_arch) == yaml.safe_load(best["policy_kwargs.net_arch"])
    assert cfg.n_timesteps == BASE["n_timesteps"] and cfg.eval_freq == BASE["eval_freq"]  # the full budget, not the trial's
    assert f"trial {best['number']}, {float(best['rmse_deg']):.4f} deg" in (out / "best.yaml").read_text()
    capsys.readouterr()
    agent = tmp_path / "agent"
    assert train_mod.main(["--algo", "ppo", "--config", str(out / "best.yaml"), "--out", str(agent), "--no-progress"]) == 0
    assert (agent / "seed-0" / "actor.safetensors").is_file()


def test_seeded_studies_sample_the_same_trials(files, tmp_path):
    assert _run(files, tmp_path / "a", 2) == 0
    assert _run(files, tmp_path / "b", 2) == 0
    keys = [k for k in _rows(tmp_path / "a")[0] if k != "wall_s"]
    assert [[r[k] for k in keys] for r in _rows(tmp_path / "a")] == [[r[k] for k in keys] for r in _rows(tmp_path / "b")]


def _study_with_a_good_trial(out, evaluations):
    """A study whose one finished trial reported 0 deg at every evaluation; a fresh trial asked on it."""
    study = optuna.create_study(storage=storage_url(out), study_name="s", direction="minimize")
    study.add_trial(optuna.trial.create_trial(value=0.0, params={}, distributions={},
                                              intermediate_values=dict.fromkeys(range(1, evaluations + 2), 0.0)))
    return study, study.ask()


@pytest.mark.parametrize("prune", [True, False])
def test_median_pruner_stops_a_trial_worse_than_the_others(tmp_path, prune):
    cfg = AgentConfig.from_dict({**BASE, "n_timesteps": 512, "eval_freq": 128})
    _study, trial = _study_with_a_good_trial(tmp_path, 4)
    task = TrialTask(storage_url(tmp_path), "s", trial._trial_id, trial.number, cfg.to_dict(), prune=prune,
                     n_startup_trials=1, n_warmup_steps=0)
    result = search_mod.run_trial(task)
    assert result["pruned"] is prune
    assert result["evaluations"] == (1 if prune else 4)
    assert result["score"] > 0 and math.isfinite(result["score"])
    reported = optuna.load_study(study_name="s", storage=storage_url(tmp_path)).trials[1].intermediate_values
    assert sorted(reported) == list(range(1, result["evaluations"] + 1))


def test_the_last_evaluation_never_prunes(tmp_path):
    cfg = AgentConfig.from_dict({**BASE, "n_timesteps": 128, "eval_freq": 128})  # one evaluation, at the end
    _study, trial = _study_with_a_good_trial(tmp_path, 1)
    task = TrialTask(storage_url(tmp_path), "s", trial._trial_id, trial.number, cfg.to_dict(), n_startup_trials=1,
                     n_warmup_steps=0)
    result = search_mod.run_trial(task)
    assert result["evaluations"] == 1 and result["pruned"] is False and result["score"] > 0


@pytest.mark.parametrize("params,match", [
    ({"hyperparams.gamma": {"type": "normal", "low": 0.9, "high": 0.99}}, "type='normal': allowed"),
    ({"hyperparams.gamma": {"type": "uniform", "low": 0.99, "high": 0.9}}, "expected low < high"),
    ({"hyperparams.learning_rate": {"type": "loguniform", "low": 0.0, "high": 1e-3}}, "log scale needs low > 0"),
    ({"hyperparams.gamma": {"type": "uniform", "low": 0.9, "high": 1.5}}, "value 1.5 is not allowed"),
    ({"hyperparams.gamma": {"type": "uniform", "low": 0.9, "high": "x"}}, "high='x'"),
    ({"hyperparams.buffer_size": {"type": "int", "low": 1, "high": 9}}, "params.hyperparams.buffer_size: not an agent"),
    ({"seed": {"type": "int", "low": 0, "high": 9}}, "params.seed: fixed by the study"),
    ({"n_envs": {"type": "int", "low": 1.5, "high": 4}}, "low=1.5: expected a finite integer"),
    ({"action_repeat": {"type": "categorical", "choices": []}}, "expected a non-empty list"),
    ({"action_repeat": {"type": "categorical", "choices": [5, 5]}}, "duplicates"),
    ({"action_repeat": {"type": "categorical", "choices": [5, 10]}}, "starting config's value 1 is outside"),
    ({"hyperparams.gamma": {"type": "uniform", "low": 0.9, "high": 0.999, "step": 2}}, "unknown keys step"),
    ({"hyperparams.gamma": [0.9, 0.99]}, "expected a mapping with 'type'"),
])
def test_bad_search_space_exits_2_before_training(tmp_path, capsys, params, match):
    base = _write(tmp_path / "base.yaml", BASE)
    space = _write(tmp_path / "space.yaml", {"algo": "ppo", "params": params})
    out = tmp_path / "never"
    code = main(["--algo", "ppo", "--config", str(base), "--space", str(space), "--trials", "1", "--timesteps", "256",
                 "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("error: space.yaml: ") and match in err, err
    assert not out.exists()


@pytest.mark.parametrize("change,match", [
    ({"algo": "sac"}, "algo='sac', but the starting config is for 'ppo'"),
    ({"extra": 1}, "unknown keys extra"),
    ({"params": {}}, "params: expected a non-empty mapping"),
])
def test_bad_search_space_file_level_exits_2(files, tmp_path, capsys, change, match):
    _write(files[1], {**SPACE, **change})
    assert _run(files, tmp_path / "never", 1) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("extra,match", [
    (["--trials", "0"], "--trials 0"),
    (["--evaluations", "0"], "--evaluations 0"),
    (["--jobs", "0"], "--jobs 0"),
    (["--address", "auto"], "--address: only with --backend ray"),
    (["--backend", "slurm"], "--backend"),
    (["--timeout", "0"], "--timeout 0.0: expected a finite number of seconds > 0"),
])
def test_bad_flags_exit_2(files, tmp_path, capsys, extra, match):
    assert _run(files, tmp_path / "never", 1, extra) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and match in err, err
    assert not (tmp_path / "never").exists()


def test_resume_with_another_budget_is_bad_input(files, tmp_path, capsys):
    out = tmp_path / "study"
    assert _run(files, out, 1) == 0
    capsys.readouterr()
    base, space = files
    code = main(["--algo", "ppo", "--config", str(base), "--space", str(space), "--trials", "1", "--timesteps", "999",
                 "--evaluations", "2", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "timesteps" in err and "use a new --out" in err and len(err.splitlines()) == 1
    assert len(_rows(out)) == 1


SPACES = sorted(p.stem for p in (CONFIG_DIR / "agents" / "search").glob("*.yaml"))


def test_search_spaces_are_shipped():
    assert SPACES and set(SPACES) <= set(ALGOS)  # named by their algorithm, one of the algorithm table


@pytest.mark.parametrize("name", SPACES)
def test_shipped_search_spaces_fit_the_shipped_configs(name):
    space = load_search_space(name, load_agent_config(name))
    assert space.algo == name and len(space.dims) >= 5


def _without_wall_time(out):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in _rows(out)]


@pytest.mark.slow
def test_two_jobs_on_ray_give_the_two_local_processes_trials(files, tmp_path):
    ray = pytest.importorskip("ray")
    assert _run(files, tmp_path / "local", 3, ["--jobs", "2"]) == 0
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert _run(files, tmp_path / "ray", 3, ["--jobs", "2", "--backend", "ray"]) == 0
    finally:
        ray.shutdown()
    local = _without_wall_time(tmp_path / "local")
    assert [r["number"] for r in local] == ["0", "1", "2"] and all(r["state"] == "COMPLETE" for r in local)
    assert len({r["hyperparams.learning_rate"] for r in local}) == 3
    assert _without_wall_time(tmp_path / "ray") == local


@pytest.mark.slow
def test_a_residual_starting_config_is_searched(tmp_path):
    base = _write(tmp_path / "residual.yaml", {
        "algo": "sac", "residual": "proposed", "beta": 0.05, "scenario": "case1", "train_horizon": 0.1,
        "n_timesteps": 200, "eval_freq": 100, "eval_horizon": 0.03, "observation": "errors",
        "policy_kwargs": {"net_arch": [8, 8], "activation_fn": "relu"},
        "hyperparams": {"learning_starts": 20, "batch_size": 16, "buffer_size": 500}})
    space = _write(tmp_path / "space.yaml", {"algo": "sac", "params": {
        "beta": {"type": "uniform", "low": 0.01, "high": 0.1},
        "hyperparams.tau": {"type": "loguniform", "low": 1e-3, "high": 5e-2}}})
    out = tmp_path / "study"
    assert main(["--algo", "sac", "--config", str(base), "--space", str(space), "--trials", "2", "--timesteps", "200",
                 "--evaluations", "2", "--out", str(out), "--no-progress"]) == 0
    rows = _rows(out)
    assert [r["state"] for r in rows] == ["COMPLETE", "COMPLETE"] and float(rows[0]["beta"]) == 0.05
    cfg = load_agent_config(out / "best.yaml")
    assert cfg.residual == "proposed" and cfg.beta == float(min(rows, key=lambda r: float(r["rmse_deg"]))["beta"])


def test_an_evaluation_period_below_one_vectorized_step_is_refused(files, tmp_path, capsys):
    never = tmp_path / "never"
    assert main(["--algo", "ppo", "--trials", "1", "--timesteps", "64", "--evaluations", "1", "--out", str(never),
                 "--no-progress"]) == 2  # the shipped ppo: one rollout is 128 x 8 envs x action_repeat 20
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--timesteps 64" in err and "minimum 20480" in err, err
    assert _run(files, never, 1, ["--evaluations", "300"]) == 2  # 384 // 300 = 1 < n_envs 2 x action_repeat 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--evaluations 300" in err and "at most 192" in err, err
    assert not never.exists()


def test_the_evaluation_period_is_whole_vectorized_steps():
    cfg = AgentConfig.from_dict({**BASE, "action_repeat": 3})  # a step: 2 envs x 3 = 6 control periods
    assert search_mod.eval_period(cfg, 600, 4) == 150  # 150 = 25 steps
    assert search_mod.eval_period(cfg, 600, 7) == 84  # 85 rounded down to 14 steps
    assert search_mod.eval_period(cfg, 600, 100) == 6
    with pytest.raises(search_mod.ConfigError, match="at most 100"):
        search_mod.eval_period(cfg, 600, 101)


def test_a_killed_runs_running_trial_is_failed_on_the_next_open(files, tmp_path):
    out = tmp_path / "study"
    assert _run(files, out, 1) == 0
    name = optuna.get_all_study_names(storage_url(out))[0]
    optuna.load_study(study_name=name, storage=storage_url(out)).ask()  # left RUNNING, as by a SIGKILL
    assert _run(files, out, 1) == 0
    assert [r["state"] for r in _rows(out)] == ["COMPLETE", "FAIL", "COMPLETE"]
    assert _rows(out)[1]["reason"].startswith("stale")
    assert "wall time" not in (out / "best.yaml").read_text()  # reruns byte-identical: no wall time in best.yaml


def test_a_second_run_on_the_same_study_is_refused(files, tmp_path, capsys):
    import subprocess
    import sys

    out = tmp_path / "study"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time\nfd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)\n"
         "fcntl.flock(fd, fcntl.LOCK_EX)\nprint('locked', flush=True)\ntime.sleep(120)", str(out / "study.lock")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert _run(files, out, 1) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "another run is using this study" in err, err
        assert not (out / "study.db").exists()
    finally:
        holder.kill()
        holder.wait()
