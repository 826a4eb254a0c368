"""Scenario YAML -> frozen, validated dataclasses; clear errors for bad input."""
import dataclasses

import pytest

from smc_gym.config_io import ConfigError
from smc_gym.scenarios import Scenario, load_scenario, scenario_names

from conftest import ROOT


def test_shipped_scenarios_load_and_match_design():
    assert set(scenario_names()) >= {"case1", "case2", "light-arm", "mismatch", "initial-conditions"}
    c1 = load_scenario("case1")
    assert c1.arm == "heavy" and c1.q0 == (0.2, 0.8) and c1.dq0 == (0.0, 0.0)
    assert c1.dt == 1e-3 and c1.max_steps == 10_000 and c1.disturbance.kind == "paper"
    assert not c1.noise.enabled and not c1.has_mismatch
    c2 = load_scenario("case2")
    assert c2.noise.sigma_q == (1e-3, 1e-3) and c2.noise.sigma_dq == (1e-2, 1e-2)
    assert dataclasses.replace(c2, noise=c1.noise, name="case1", description=c1.description,
                               evaluation=c1.evaluation) == c1
    assert load_scenario("light-arm").plant().params.as_array().tolist() == [2.9, 0.76, 0.87, 3.04, 0.87]
    assert load_scenario("mismatch").has_mismatch
    ic = load_scenario("initial-conditions").evaluation
    assert len(ic.initial_conditions) >= 3 and ic.settling_sweep


def test_scenarios_are_frozen_and_round_trip():
    s = load_scenario("case2")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.dt = 0.1
    assert Scenario.from_dict(s.to_dict()) == s


def test_overrides_merge_nested_sections():
    s = load_scenario("case1", horizon=2.0, noise={"sigma_q": [0.01, 0.0]}, disturbance="step")
    assert s.max_steps == 2000 and s.noise.sigma_q == (0.01, 0.0) and s.noise.sigma_dq == (0.0, 0.0)
    assert s.disturbance.kind == "step" and s.disturbance.t_on == 1.0


@pytest.mark.parametrize(
    "overrides,expected",
    [
        ({"dt": -1.0}, r"dt: -1.0 is out of range; allowed: 1e-06 <= dt <= 0.1 \[s\]"),
        ({"wobble": 1}, r"wobble: unknown key; allowed: name, description"),
        ({"noise": {"sigma_q": [1e-3, -1.0]}}, r"noise.sigma_q: -1.0 in \[0.001, -1.0\] is out of range; allowed: 0 <="),
        ({"arm": "huge"}, r"arm='huge': allowed presets: heavy, light"),
        ({"disturbance": {"kind": "gust"}}, r"disturbance.kind='gust': allowed: none, paper, step, random"),
        ({"q0": [1.0, "a"]}, r"q0\[1\]: expected a number, got 'a'"),
        ({"tau_max": [100.0, 0.0]}, r"tau_max: 0.0 in \[100.0, 0.0\] is out of range; allowed: 1e-06 <= tau_max <= 1e\+06"),
        ({"disturbance": {"bias": [1e300, 0.0]}}, r"disturbance.bias: 1e\+300 in \[1e\+300, 0.0\] is out of range"),
        ({"substeps": 1.5}, r"substeps: expected an integer"),
        ({"arm": [1.0, 1.0, 2.0, 1.0, 1.0]}, r"need p1\*p2 > p3\^2"),
        ({"reference": {"kind": "point-to-point", "duration": 0.0}},
         r"reference.duration: 0.0 is out of range; allowed: 0.001 <= duration <= 100000 \[s\]"),
        ({"reference": {"kind": "multisine", "band": [0.5, 0.1]}}, r"reference.band=\[0.5, 0.1\]: multisine needs"),
    ],
)
def test_bad_values_name_the_field_value_and_allowed_range(overrides, expected):
    with pytest.raises(ConfigError, match=expected):
        load_scenario("case1", **overrides)


def test_malformed_yaml_and_unknown_keys_in_files(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\ndt: [0.001\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: line \d+, column \d+: malformed YAML"):
        load_scenario(bad)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("name: x\nhorizn: 2.0\n")
    with pytest.raises(ConfigError, match="horizn: unknown key"):
        load_scenario(unknown)
    with pytest.raises(ConfigError, match="unknown scenario 'nope'; known: case1, case2"):
        load_scenario("nope")


def test_extends_deep_merges_and_does_not_inherit_name_or_description(tmp_path):
    (tmp_path / "base.yaml").write_text("extends: case1\nname: base\ndescription: the base\n"
                                        "reference: {amplitude: [0.5, 0.5]}\n")
    (tmp_path / "child.yaml").write_text("extends: base.yaml\nnoise: {sigma_q: [0.002, 0.0]}\n")
    child, case1 = load_scenario(tmp_path / "child.yaml"), load_scenario("case1")
    assert child.name == "child" and child.description == ""
    assert child.reference.amplitude == (0.5, 0.5) and child.reference.omega == case1.reference.omega
    assert child.noise.sigma_q == (0.002, 0.0) and child.noise.sigma_dq == case1.noise.sigma_dq
    assert child.disturbance == case1.disturbance and child.evaluation == case1.evaluation


def test_extends_new_kind_starts_from_its_defaults(tmp_path):
    (tmp_path / "s.yaml").write_text("extends: case1\ndisturbance: none\n")
    assert load_scenario(tmp_path / "s.yaml").disturbance.kind == "none"


@pytest.mark.parametrize("text, match", [
    ("extends: s.yaml\n", "cycle"),
    ("extends: 3\n", "expected a scenario name"),
    ("extends: no-such-scenario\n", "unknown scenario"),
])
def test_extends_errors(tmp_path, text, match):
    (tmp_path / "s.yaml").write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_scenario(tmp_path / "s.yaml")


def test_derived_scenarios_equal_their_flat_forms():
    case1 = load_scenario("case1")
    assert load_scenario("case2") == case1.with_overrides(
        name="case2", description=load_scenario("case2").description,
        noise={"sigma_q": [1e-3, 1e-3], "sigma_dq": [1e-2, 1e-2]}, evaluation={"seeds": None})
    assert load_scenario("light-arm").arm == "light" and load_scenario("light-arm").evaluation.seeds == 1
    t1 = load_scenario("table1-radians")
    assert (t1.arm, t1.q0, t1.horizon, t1.noise) == ("unit", (1.5, -0.5), 4.0, load_scenario("case2").noise)
    assert t1.plant().params.as_array().tolist() == [2.0, 1.0, 1.0, 2.0, 1.0]


SCENARIO_FILES = sorted((ROOT / "configs" / "scenarios").glob("*.yaml"))


def test_scenario_names_are_the_files():
    assert SCENARIO_FILES and sorted(scenario_names()) == sorted(p.stem for p in SCENARIO_FILES)


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_every_scenario_loads_and_runs_in_both_envs(path):
    import gymnasium as gym
    import numpy as np

    sc = load_scenario(path.stem)
    assert sc.name == path.stem and load_scenario(path) == sc
    env = gym.make("TwoLinkTracking-v0", scenario=path.stem, horizon=0.005)
    venv = gym.make_vec("TwoLinkTracking-v0", num_envs=2, vectorization_mode="vector_entry_point", scenario=path.stem,
                        horizon=0.005)
    try:
        obs, _ = env.reset(seed=0)
        vobs, _ = venv.reset(seed=[0, 1])
        for _ in range(5):
            obs, *_ = env.step(np.zeros(2, np.float32))
            vobs, *_ = venv.step(np.zeros((2, 2), np.float32))
        assert np.isfinite(obs).all() and np.isfinite(vobs).all()
    finally:
        env.close()
        venv.close()
