"""Tuning a plugin policy: the factory's ``search`` attribute is its search space, its keyword defaults the
start; frozen gains keep their default; a plugin without a search space is one line."""
from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml

from smc_gym import policies
from smc_gym.envs.two_link_tracking import OBS_E, OBS_EDOT
from smc_gym.tune import main

from conftest import tune_argv

SEEN: list[tuple[float, float]] = []  #: (kp, kd) of every policy the factory built


class PD:
    """tau = -(kp e + kd e_dot), normalized by tau_max (batched observations welcome)."""

    def __init__(self, env, kp, kd):
        self.kp, self.kd = kp, kd
        self.tau_max = np.asarray(policies.env_attribute(env, "tau_max"), dtype=np.float64)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float64)
        tau = -(self.kp * obs[..., OBS_E] + self.kd * obs[..., OBS_EDOT])
        return np.clip(tau / self.tau_max, -1, 1).astype(np.float32), state


def make_pd(env, kp=400.0, kd=40.0):
    if kd > 900.0:
        raise ValueError("kd above 900 is refused by this plugin")
    SEEN.append((kp, kd))
    return PD(env, kp, kd)


make_pd.search = {"kp": [10.0, 10000.0, "log"], "kd": [1.0, 1000.0, "log"]}


def make_untunable(env):
    return PD(env, 1.0, 1.0)


@pytest.fixture
def plugins(monkeypatch):
    monkeypatch.setitem(policies._REGISTRY, "test-pd", make_pd)
    monkeypatch.setitem(policies._REGISTRY, "test-untunable", make_untunable)
    SEEN.clear()


def _run(short, out, name, *extra, trials=5):
    return main(tune_argv(short, out, "--no-budget", *extra, controller=name, trials=trials, batch=2, seed=1))


def test_a_plugin_with_a_search_space_is_tuned(plugins, short, tmp_path, capsys):
    assert _run(short, tmp_path, "test-pd") == 0
    assert "best trial" in capsys.readouterr().out
    rows = list(csv.DictReader(open(tmp_path / "trials.csv")))
    assert len(rows) == 5 and {"kp", "kd"} <= set(rows[0])
    assert (float(rows[0]["kp"]), float(rows[0]["kd"])) == (400.0, 40.0)  # trial 0: the factory's defaults
    assert len({kp for kp, _ in SEEN}) >= 4 and all(10.0 <= kp <= 1e4 for kp, _ in SEEN)
    best = yaml.safe_load((tmp_path / "best.yaml").read_text())
    assert best["plugin"] == "test-pd" and set(best["overrides"]) == {"kp", "kd"}
    row = min((r for r in rows if r["feasible"] == "true"), key=lambda r: float(r["rmse_deg"]))
    assert best["overrides"] == {"kp": float(row["kp"]), "kd": float(row["kd"])}


def test_a_frozen_plugin_gain_keeps_its_default(plugins, short, tmp_path):
    assert _run(short, tmp_path, "test-pd", "--freeze", "kd") == 0
    assert len(SEEN) == 5 and {kd for _, kd in SEEN} == {40.0} and len({kp for kp, _ in SEEN}) > 1


def test_a_candidate_the_plugin_refuses_is_a_failed_trial(plugins, short, tmp_path):
    from smc_gym.tuning.gains import TuneSettings, open_study, run_study

    assert _run(short, tmp_path, "test-pd", trials=1) == 0
    settings = TuneSettings("test-pd", (str(short),), 1, tmp_path, seed=1, batch=1, jobs=1, progress=False,
                            no_budget=True)
    open_study(settings).enqueue_trial({"kp": 100.0, "kd": 950.0})
    study, _, _ = run_study(settings)
    t = study.trials[1]
    assert t.state.name == "FAIL" and t.user_attrs["reason"].startswith("rejected: plugin 'test-pd' refused")


@pytest.mark.parametrize("name, extra, needle", [
    ("test-untunable", (), "without a search space"),
    ("test-pd", ("--freeze", "kx"), "not a searched gain"),
    ("test-pd", ("--freeze", "kp,kd"), "nothing left to tune"),
])
def test_bad_plugin_tuning_is_one_line(plugins, short, tmp_path, capsys, name, extra, needle):
    assert _run(short, tmp_path / "o", name, *extra) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err, err
    assert not (tmp_path / "o").exists()
