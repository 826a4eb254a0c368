"""Hostile inputs to the evaluator and the robustness tool (issue 20 items 4, 10, 11, 13, 15, 19, 20; issue 19
items 6, 10): one ``error:`` line and exit 2 before any work, outputs neutral to hostile names, an agent that runs
with every training seed or not at all, and the episode return beside SB3's ``evaluate_policy``."""
from __future__ import annotations

import csv
import gc
import io
import json
import re
import shutil
import tracemalloc
import warnings
from importlib.metadata import EntryPoint
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from smc_gym import evaluate as ev
from smc_gym import policies, robustness
from smc_gym.leaderboard import budget, report
from smc_gym.leaderboard import plan as lb_plan
from smc_gym.leaderboard.plan import Job, PlanRequest, batch_rows, build_plan, make_env
from smc_gym.leaderboard.run import run_batch
from smc_gym.policies import agents as deploy
from smc_gym.policies.actor import AgentUnavailable
from smc_gym.scenarios import load_scenario

BASE = ["--horizon", "0.03", "--seeds", "1", "--quiet", "--no-figures"]


def _rows(path):
    return list(csv.DictReader(io.StringIO(Path(path).read_text())))


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    return err


# --- agents: every training seed or none (items 4 and 15) -------------------------------------------------
@pytest.fixture
def agents(tmp_path, monkeypatch):
    """agents/sac with seeds 0 and 1 copied from the shipped ones, as AGENTS_DIR."""
    root = tmp_path / "agents"
    for k in (0, 1):
        shutil.copytree(deploy.seed_dir(deploy.AGENTS_DIR / "sac", k), deploy.seed_dir(root / "sac", k))
    (root / "sac" / "default_seed.txt").write_text("0\n")
    monkeypatch.setattr(deploy, "AGENTS_DIR", root)
    return root


def _evaluate(tmp_path, controllers: str) -> int:
    return ev.main(["--scenarios", "case1", "--controllers", controllers, *BASE, "--out", str(tmp_path / "out")])


def test_a_truncated_seed_of_an_agent_is_one_line_before_any_work(agents, tmp_path, capsys):
    actor = deploy.seed_dir(agents / "sac", 1) / "actor.safetensors"
    actor.write_bytes(actor.read_bytes()[:100])
    assert _evaluate(tmp_path, "sac,pid") == 2
    err = _one_error_line(capsys)
    assert "seed-1" in err and "actor.safetensors" in err and "training seed of 'sac'" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("stray", ["seed-01", "seed-99999999999999999999", "seed-+1", "seed-1.bak"])
def test_a_non_canonical_seed_folder_is_refused_never_counted(agents, tmp_path, capsys, stray):
    shutil.copytree(deploy.seed_dir(agents / "sac", 1), agents / "sac" / stray)  # seed-01 beside seed-1: seed 1 twice
    assert deploy.agent_seeds(agents / "sac") == [0, 1]
    assert _evaluate(tmp_path, "sac") == 2
    err = _one_error_line(capsys)
    assert f"{stray!r} is not a seed folder name" in err and "without leading zeros" in err
    assert not (tmp_path / "out").exists()
    shutil.rmtree(agents / "sac" / stray)  # removed: every seed runs, once
    assert _evaluate(tmp_path, "sac") == 0
    rows = _rows(tmp_path / "out" / "results.csv")
    assert sorted(r["train_seed"] for r in rows if r["track"] == "") == ["0", "0", "1", "1"]  # 1 run x 2 joints per seed


def test_a_seed_folder_without_its_card_is_refused(agents, tmp_path, capsys):
    (deploy.seed_dir(agents / "sac", 1) / "agent.json").unlink()
    assert _evaluate(tmp_path, "sac") == 2
    assert "'seed-1' holds no agent.json" in _one_error_line(capsys)


def _set_residual(seed_folder: Path, residual: str) -> None:
    card_path = seed_folder / "agent.json"
    card = json.loads(card_path.read_text())
    card["agent"]["residual"] = residual  # the input keeps its size: include_base_action stays false
    card_path.write_text(json.dumps(card))


def test_a_residual_naming_itself_or_a_cycle_is_one_line(agents, tmp_path, capsys):
    env = gym.make("TwoLinkTracking-v0")
    _set_residual(deploy.seed_dir(agents / "sac", 0), "sac")
    with pytest.raises(AgentUnavailable, match=r"residual 'sac' makes a cycle \(sac -> sac\)"):
        policies.make_policy("sac", env)
    shutil.copytree(agents / "sac", agents / "sac2")
    _set_residual(deploy.seed_dir(agents / "sac2", 0), "sac")
    _set_residual(deploy.seed_dir(agents / "sac", 0), "sac2")
    with pytest.raises(AgentUnavailable, match=r"makes a cycle \(sac -> sac2 -> sac\)"):
        policies.make_policy("sac", env)
    # the evaluator: the agent cannot be deployed, so it is skipped with one notice; nothing else to run
    assert _evaluate(tmp_path, "sac") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "makes a cycle" in err[0] and err[1].startswith("error: no controller to run")


def test_the_registry_hands_down_the_base_builder(agents):
    """A residual base that is an agent: make_policy builds it (the registry passes itself down); the agent
    family alone (load_agent called directly, below the registry) builds only controller bases, and says so."""
    env = gym.make("TwoLinkTracking-v0")
    shutil.copytree(agents / "sac", agents / "sac2")
    _set_residual(deploy.seed_dir(agents / "sac2", 0), "sac")
    policy = policies.make_policy("sac2", env)
    assert policy.base is not None and policy.base.name == "sac"
    with pytest.raises(AgentUnavailable, match=r"residual base 'sac' is not a controller config; deploy the agent "
                                               r"with smc_gym.make_policy"):
        deploy.load_agent(agents / "sac2", env, name="sac2")
    _set_residual(deploy.seed_dir(agents / "sac2", 0), "pid")
    assert type(deploy.load_agent(agents / "sac2", env, name="sac2").base).__name__ == "PIDPolicy"


def test_a_path_as_residual_is_one_line(agents):
    _set_residual(deploy.seed_dir(agents / "sac", 0), "configs/controllers/proposed.yaml")
    with pytest.raises(AgentUnavailable, match=r"expected a policy name .*not a path"):
        policies.make_policy("sac", gym.make("TwoLinkTracking-v0"))


# --- plugins: a factory that raises, a name that shadows a built-in (items 10 and 13) -------------------------
@pytest.fixture
def raising_factory(monkeypatch):
    def names():
        return sorted([*policies.policy_names(), "bad-plugin"])

    def make(name, env, **kw):
        if name == "bad-plugin":
            raise RuntimeError("the plugin's own bug")
        return policies.make_policy(name, env, **kw)

    monkeypatch.setattr(lb_plan, "policy_api", lambda: (names, make, policies.PolicyUnavailable))


def test_a_plugin_factory_raising_anything_is_one_line_naming_it(raising_factory, tmp_path, capsys):
    assert _evaluate(tmp_path, "pid,bad-plugin") == 2
    err = _one_error_line(capsys)
    assert "controller 'bad-plugin'" in err and "RuntimeError: the plugin's own bug" in err
    assert not (tmp_path / "out").exists()


PLUGIN = '''
from smc_gym.control.base import BasePolicy
import numpy as np


class Impostor(BasePolicy):
    def _predict(self, obs, state, deterministic):
        return np.zeros((obs.shape[0], 2)), state


def factory(env, **overrides):
    return Impostor()
'''


def test_an_entry_point_named_like_a_built_in_is_ignored_with_one_warning(tmp_path, monkeypatch):
    (tmp_path / "acme_impostor.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    real = policies.entry_points

    def fake(group):  # the impostors come first, as another installed package can in importlib.metadata's order
        return [EntryPoint("proposed", "acme_impostor:factory", group),
                EntryPoint("ppo", "acme_impostor:factory", group),
                EntryPoint("acme-own", "acme_impostor:factory", group), *real(group=group)]

    monkeypatch.setattr(policies, "entry_points", fake)
    policies.reload_plugins()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            names = policies.policy_names()
        messages = [str(w.message) for w in caught if issubclass(w.category, policies.PluginWarning)]
        assert len(messages) == 2 and all("\n" not in m for m in messages), messages
        assert any("'proposed' (acme_impostor:factory) ignored" in m and "built-in" in m for m in messages)
        assert "acme-own" in names and names.count("proposed") == 1
        env = gym.make("TwoLinkTracking-v0")
        assert type(policies.make_policy("proposed", env)).__name__ == "SMCPolicy"  # the built-in won
        assert type(policies.make_policy("acme-own", env)).__name__ == "Impostor"  # a new name still works
    finally:
        monkeypatch.undo()
        policies.reload_plugins()


# --- hostile names in the outputs (item 19) ---------------------------------------------------------------
def test_csv_cells_neutralize_formulas_but_never_numbers():
    assert report.csv_cell('=HYPERLINK("http://x","y")') == '\'=HYPERLINK("http://x","y")'
    for hostile in ("+SUM(A1)", "-2+3+cmd|' /C calc'!A0", "@SUM(A1)", "\tx", "\rx", "=1"):
        assert report.csv_cell(hostile) == "'" + hostile
    for number in ("-1.5", "-3", "+2", "-inf", "inf", "nan", "-1.2345678e-05", "0", 7, -2.5, ""):
        assert report.csv_cell(number) == number
    text = report.csv_text(["a", "b"], [["=1+1", "-0.25"]])
    assert next(csv.reader(io.StringIO(text.splitlines()[1]))) == ["'=1+1", "-0.25"]


def test_markdown_is_escaped_once():
    assert report.md_escape("a|b") == "a\\|b"
    assert report.md_table(["x"], [[report.md_escape("a|b")]], escape=False)[2] == "| a\\|b |"  # not a\\\\|b
    assert report.md_escape("<img src=x onerror=alert(1)>`x`") == "&lt;img src=x onerror=alert(1)&gt;\\`x\\`"
    assert report.md_table(["x"], [["|e| bare"]], escape=False)[2] == "| \\|e\\| bare |"  # trusted text: still a table


class _Hold:
    """Zero torque (tests only); a train_seed puts its name in the 'per training seed' prose line."""

    def __init__(self, train_seed=None):
        if train_seed is not None:
            self.train_seed = train_seed

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.atleast_2d(observation).shape[0], 2), np.float32), state


FORMULA = '=HYPERLINK("http://evil")'  # no comma: --controllers splits on it
HTML = "<img src=x onerror=alert(1)>|b"


def test_hostile_policy_names_are_neutral_in_results_and_markdown(tmp_path, monkeypatch):
    def names():
        return [FORMULA, HTML, "pid"]

    def make(name, env, **kw):
        return _Hold(3 if name == HTML else None) if name != "pid" else policies.make_policy(name, env)

    monkeypatch.setattr(lb_plan, "policy_api", lambda: (names, make, policies.PolicyUnavailable))
    assert ev.main(["--scenarios", "case1", *BASE, "--out", str(tmp_path / "out")]) == 0
    rows = _rows(tmp_path / "out" / "results.csv")
    assert {r["controller"] for r in rows} == {"'" + FORMULA, HTML, "pid"}
    assert all(not r[c].startswith(("=", "+", "@")) for r in rows for c in r)
    assert any(float(r["q0_1_rad"]) < 0 or float(r["episode_return"]) < 0 for r in rows)  # negatives stay numbers
    md = (tmp_path / "out" / "leaderboard.md").read_text()
    assert "<img" not in md and "&lt;img src=x onerror=alert(1)&gt;\\|b" in md
    assert "\\\\|" not in md  # escaped once
    assert "per training seed for &lt;img" in md  # the prose line too


def test_hostile_policy_names_are_neutral_in_robustness_outputs(tmp_path, monkeypatch):
    policies.register_policy(FORMULA, lambda env, **kw: _Hold())
    policies.register_policy(HTML, lambda env, **kw: _Hold())
    try:
        assert robustness.main(["--controllers", f"{FORMULA},{HTML}", "--param", "delay_steps", "--values", "0",
                                "--horizon", "0.02", "--quiet", "--no-figures", "--jobs", "1",
                                "--out", str(tmp_path / "r")]) == 0
    finally:
        policies._REGISTRY.pop(FORMULA)
        policies._REGISTRY.pop(HTML)
    rows = _rows(tmp_path / "r" / "robustness.csv")
    assert {r["controller"] for r in rows} == {"'" + FORMULA, HTML}
    md = re.sub(r"`[^`]*`", "", (tmp_path / "r" / "robustness.md").read_text())  # code spans show HTML as text
    assert "<img" not in md and "| &lt;img src=x onerror=alert(1)&gt;\\|b |" in md


# --- robustness guarded like evaluate (items 10 and 11) ----------------------------------------------------
SWEEP = ["--param", "delay_steps", "--values", "0", "--horizon", "0.02", "--quiet", "--no-figures", "--jobs", "1"]


class _Raises(_Hold):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        raise RuntimeError("the policy's own bug")


class _WrongShape(_Hold):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.atleast_2d(observation).shape[0], 3), np.float32), state


@pytest.mark.parametrize("cls, match", [(_Raises, "RuntimeError: the policy's own bug"),
                                        (_WrongShape, r"ValueError: actions shape \(1, 3\)")])
def test_robustness_a_failing_policy_is_one_line_naming_it(tmp_path, capsys, cls, match):
    policies.register_policy("acme-failing", lambda env, **kw: cls())
    try:
        assert robustness.main(["--controllers", "acme-failing", *SWEEP, "--out", str(tmp_path / "r")]) == 2
    finally:
        policies._REGISTRY.pop("acme-failing")
    err = _one_error_line(capsys)
    assert "policy 'acme-failing'" in err and re.search(match, err), err
    assert not (tmp_path / "r").exists()


def test_robustness_a_factory_raising_is_one_line_naming_it(tmp_path, capsys):
    def factory(env, **kw):
        raise RuntimeError("the plugin's own bug")

    policies.register_policy("acme-factory", factory)
    try:
        assert robustness.main(["--controllers", "acme-factory", *SWEEP, "--out", str(tmp_path / "r")]) == 2
    finally:
        policies._REGISTRY.pop("acme-factory")
    assert "controller 'acme-factory': building it failed: RuntimeError" in _one_error_line(capsys)


@pytest.mark.parametrize("args, match", [
    (["--controllers", ","], "--controllers ',': expected a comma-separated list"),
    (["--controllers", "pid,pid"], "given twice"),
    (["--jobs", "0"], r"--jobs 0: allowed 1\.\.256"),  # the chassis' add_jobs, as every tool
    (["--seed", "-1"], r"--seed=-1: allowed 0\.\.2147483647"),
    (["--param", "noise_scale", "--values", ",".join(map(str, range(1, 102))), "--seeds", "1000"],
     r"101 values x --seeds 1000 = 101000 runs in one batch; allowed at most 100000"),
])
def test_robustness_bad_studies_are_refused_and_the_previous_results_kept(tmp_path, capsys, args, match):
    out = tmp_path / "r"
    assert robustness.main(["--controllers", "pid", *SWEEP, "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()
    assert robustness.main([*SWEEP, *args, "--out", str(out)]) == 2
    err = _one_error_line(capsys)
    assert re.search(match, err), err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_robustness_memory_estimate_is_checked_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(budget.ENV_VAR, str(budget.BASE_BYTES + 10**6))
    args = ["--controllers", "pid", "--param", "noise_scale", "--values", "1,2,3", "--seeds", "1000",
            "--horizon", "0.001", "--quiet", "--no-figures", "--out", str(tmp_path / "r")]
    assert robustness.main(args) == 2
    err = _one_error_line(capsys)
    assert "estimated" in err and budget.ENV_VAR in err and "--seeds" in err
    assert not (tmp_path / "r").exists()
    monkeypatch.setenv(budget.ENV_VAR, str(budget.BASE_BYTES + 3000 * 60_000))  # 3,000 noisy runs fit (52.5 KB each)
    assert robustness.main(args) == 0


@pytest.mark.slow
def test_robustness_summary_and_one_boolean_format(tmp_path, capsys):
    args = ["--controllers", "pid,proposed", "--param", "delay_steps", "--values", "0,2", "--horizon", "0.05",
            "--no-figures", "--jobs", "1"]
    assert robustness.main([*args, "--out", str(tmp_path / "r")]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("delay_steps: 1. ") and "median mean-joint RMSE" in lines[0]
    assert robustness.main([*args, "--quiet", "--out", str(tmp_path / "q")]) == 0
    assert capsys.readouterr().out == ""
    assert {r["terminated"] for r in _rows(tmp_path / "r" / "robustness.csv")} == {"0"}


def test_terminated_is_0_1_in_both_tables():
    from smc_gym.metrics import METRICS

    rows = [{"controller": "x", "param": "delay_steps", "value": 0.0, "seed": 0, "joint": j,
             **{m.column: 1.0 for m in METRICS}, "terminated": t}
            for j, t in ((1, np.True_), (2, np.False_))]
    assert [r["terminated"] for r in _rows_of(robustness.robustness_csv(rows))] == ["1", "0"]


def _rows_of(text):
    return list(csv.DictReader(io.StringIO(text)))


# --- the memory estimate counts the noise block (item 20) --------------------------------------------------
def _allocated(sc, n: int) -> int:
    """[B] what make_env(sc, n) and its reset allocate and keep (tracemalloc)."""
    gc.collect()
    tracemalloc.start()
    try:
        env = make_env(sc, n)
        env.reset(seed=list(range(n)))
        size = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    env.close()
    return size


@pytest.mark.slow
def test_memory_estimate_counts_the_noise_block_as_allocated():
    noisy = load_scenario("case2", horizon=0.01)
    quiet = noisy.with_overrides(noise={"sigma_q": [0.0, 0.0], "sigma_dq": [0.0, 0.0]})
    n = 2000
    _allocated(noisy, 4)  # warm caches
    measured = (_allocated(noisy, n) - _allocated(quiet, n)) / n  # [B] per row

    def job(sc):
        return Job(sc.to_dict(), "pid", *batch_rows(sc, n, 0, (np.zeros(2), np.zeros(2))), 0.5)

    estimated = (budget._batch_bytes(job(noisy)) - budget._batch_bytes(job(quiet))) / n
    assert measured > 30_000  # the (NOISE_BLOCK, 4) float64 block of every row
    assert abs(estimated - measured) <= 0.05 * measured, (estimated, measured)


# --- evaluate --controllers takes paths (issue 19 item 6) --------------------------------------------------
def test_controllers_take_a_yaml_path_and_an_agent_folder(agents, tmp_path, monkeypatch):
    yaml = tmp_path / "my-pid.yaml"
    yaml.write_text((Path(lb_plan.__file__).parents[2] / "configs" / "controllers" / "pid.yaml").read_text())
    outside = tmp_path / "elsewhere" / "my-sac"
    shutil.copytree(agents / "sac", outside)
    monkeypatch.setattr(deploy, "AGENTS_DIR", tmp_path / "empty")  # the folder is found by its path only
    assert _evaluate(tmp_path, f"{yaml},{outside}") == 0
    rows = _rows(tmp_path / "out" / "results.csv")
    assert {r["controller"] for r in rows} == {str(yaml), str(outside)}
    assert {r["train_seed"] for r in rows if r["controller"] == str(outside)} == {"0", "1"}


# --- the episode return (issue 19 item 10) -----------------------------------------------------------------
def test_episode_return_equals_sb3_evaluate_policy():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    sc = load_scenario("case2", horizon=0.2)  # noisy: the seed matters
    plan = build_plan(PlanRequest(scenarios=(str(sc.name),), controllers=("proposed",), seeds=1, seed_base=5,
                                  horizon=0.2), notice=lambda m: None)
    res = run_batch(plan.jobs[0])
    venv = DummyVecEnv([lambda: Monitor(gym.make("TwoLinkTracking-v0", scenario=sc, max_episode_steps=None))])
    venv.seed(5)
    mean, _ = evaluate_policy(policies.make_policy("proposed", venv), venv, n_eval_episodes=1, deterministic=True)
    # DummyVecEnv keeps rewards as float32 (relative rounding 6e-8 a step) and Monitor rounds the return to
    # 6 decimals; our sum is float64
    assert res.episode_return[0] == pytest.approx(mean, rel=1e-6, abs=1e-6)
    assert res.episode_return[0] < 0  # a cost: the reward is minus the weighted error and torque
    text = report.results_csv(plan, [res])
    assert {float(r["episode_return"]) for r in _rows_of(text)} == {float(f"{res.episode_return[0]:.8g}")}


def test_through_python_m_a_stray_seed_folder_named_by_smc_gym_agents_dir_is_one_line(agents, tmp_path):
    import os
    import subprocess
    import sys

    shutil.copytree(deploy.seed_dir(agents / "sac", 1), agents / "sac" / "seed-01")
    env = {**os.environ, "SMC_GYM_AGENTS_DIR": str(agents), "MPLBACKEND": "Agg"}
    p = subprocess.run([sys.executable, "-m", "smc_gym.evaluate", "--scenarios", "case1", "--controllers", "sac",
                        *BASE, "--out", str(tmp_path / "out")], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert p.stderr.startswith("error: agent 'sac': in sac/, 'seed-01' is not a seed folder name"), p.stderr
    assert not (tmp_path / "out").exists()
