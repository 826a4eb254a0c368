"""Controller configs: the four paper YAMLs, validation against the paper's constraints (ConfigError naming
the parameter, its value and the allowed range), unknown keys, per-joint gains, overrides, round trips."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml

from smc_gym.config_io import ConfigError
from smc_gym.control import (
    AdaptiveLaw,
    ArctanReachingLaw,
    ControllerConfig,
    DoublePowerReachingLaw,
    FixedTimeSurface,
    LinearSurface,
    NonsingularTerminalSurface,
    PowerRateReachingLaw,
    VariableRateReachingLaw,
    controller_names,
    load_controller_config,
)

PAPER_NAMES = ("proposed", "controller2", "controller3", "controller4")


def test_the_four_paper_controllers_ship():
    assert set(PAPER_NAMES) <= set(controller_names())
    kinds = {n: (load_controller_config(n).surface.kind, load_controller_config(n).reaching.kind) for n in PAPER_NAMES}
    assert kinds == {
        "proposed": ("nonsingular_fixed_time", "arctan"),
        "controller2": ("nonsingular_terminal", "power_rate"),
        "controller3": ("linear", "variable_rate"),
        "controller4": ("linear", "double_power"),
    }


def test_paper_gains_in_the_yaml():
    c = load_controller_config("proposed")
    assert c.name == "proposed"
    assert c.surface == FixedTimeSurface(c1=1.0, c2=1.0, c3=1.0, a1=1.8, a2=5 / 9, a3=1.8, w1=0.4, mu=0.01)
    assert c.reaching == ArctanReachingLaw(k1=2.0, k2=2.0, k3=2.0, b1=1.5, b2=0.5, h1=math.pi / 2, h2=0.1, h3=0.6, h4=0.7)
    assert c.adaptive == AdaptiveLaw(0.008, 0.008, 0.008, 0.01, 0.01, 0.01)
    assert c.boundary_layer == 0.0
    assert load_controller_config("controller2").surface == NonsingularTerminalSurface(c1=1.0, c3=1.0, a2=5 / 9, mu=0.01)
    assert load_controller_config("controller2").reaching == PowerRateReachingLaw(k2=2.0, b2=0.5, k3=2.0)
    assert load_controller_config("controller3").surface == LinearSurface(c1=1.0)
    assert load_controller_config("controller3").reaching == VariableRateReachingLaw(k2=2.0, b2=0.5, k3=2.0, f1=0.5,
                                                                                      f2=1.0, f3=1.0)
    assert load_controller_config("controller4").reaching == DoublePowerReachingLaw(k1=2.0, b1=1.5, k2=2.0, b2=0.5)
    for name in PAPER_NAMES:
        assert load_controller_config(name).adaptive == AdaptiveLaw()


# --- range checks: (part, parameter, bad value, text that must appear in the message) -------------
BAD = [
    (FixedTimeSurface, "c1", 0.0, "c1 > 0"),
    (FixedTimeSurface, "c2", -1.0, "c2 > 0"),
    (FixedTimeSurface, "c3", 0.0, "c3 > 0"),
    (FixedTimeSurface, "a1", 1.0, "a1 > 1"),
    (FixedTimeSurface, "a2", 0.5, "0.5 < a2 < 1"),
    (FixedTimeSurface, "a2", 1.0, "0.5 < a2 < 1"),
    (FixedTimeSurface, "a3", 2.0, "1 < a3 < 2"),
    (FixedTimeSurface, "a3", 1.0, "1 < a3 < 2"),
    (FixedTimeSurface, "w1", -0.1, "w1 < 2 (a3 - 1) / pi"),
    (FixedTimeSurface, "w1", 0.51, "0 <= w1 < 2 (a3 - 1) / pi = 0.509296"),  # a3 = 1.8
    (FixedTimeSurface, "mu", 0.0, "mu > 0"),
    (NonsingularTerminalSurface, "a2", 0.4, "0.5 < a2 < 1"),
    (NonsingularTerminalSurface, "mu", -1.0, "mu > 0"),
    (NonsingularTerminalSurface, "c3", 0.0, "c3 > 0"),
    (LinearSurface, "c1", -2.0, "c1 > 0"),
    (ArctanReachingLaw, "b1", 1.0, "b1 > 1"),
    (ArctanReachingLaw, "b2", 1.0, "0 < b2 < 1"),
    (ArctanReachingLaw, "b2", 0.0, "0 < b2 < 1"),
    (ArctanReachingLaw, "k1", 0.0, "k1 > 0"),
    (ArctanReachingLaw, "k2", -1.0, "k2 > 0"),
    (ArctanReachingLaw, "k3", 0.0, "k3 > 0"),
    (ArctanReachingLaw, "h1", 1.5, "h1 = pi/2"),
    (ArctanReachingLaw, "h2", 0.0, "h2 > 0"),
    (ArctanReachingLaw, "h3", 0.0, "0 < h3 <= 1"),
    (ArctanReachingLaw, "h3", 1.2, "0 < h3 <= 1"),
    (ArctanReachingLaw, "h4", 0.6, "h4 > 2/pi"),
    (PowerRateReachingLaw, "k3", -1.0, "k3 > 0"),
    (VariableRateReachingLaw, "f1", 0.0, "0 < f1 <= 1"),
    (VariableRateReachingLaw, "f1", 1.5, "0 < f1 <= 1"),
    (VariableRateReachingLaw, "f2", 0.0, "f2 > 0"),
    (VariableRateReachingLaw, "f3", 0.6, "f3 > 2/pi"),
    (DoublePowerReachingLaw, "b1", 0.9, "b1 > 1"),
    (AdaptiveLaw, "p1", 0.0, "p1 > 0"),
    (AdaptiveLaw, "p3", -0.1, "p3 > 0"),
    (AdaptiveLaw, "m2", 0.0, "m2 > 0"),
    (AdaptiveLaw, "m3", -1.0, "m3 > 0"),
]


@pytest.mark.parametrize("cls, name, value, allowed", BAD, ids=[f"{c.__name__}-{n}={v}" for c, n, v, _ in BAD])
def test_range_violation_names_parameter_value_and_range(cls, name, value, allowed):
    with pytest.raises(ConfigError) as info:
        cls(**{name: value})
    msg = str(info.value)
    assert f"{name}={value!r}" in msg or f"{name}: {value!r} is out of range" in msg  # a coupled or a declared range
    assert allowed in msg
    assert "\n" not in msg


def test_valid_boundaries_accepted():
    FixedTimeSurface(w1=0.0)
    ArctanReachingLaw(h3=1.0)
    VariableRateReachingLaw(f1=1.0)
    FixedTimeSurface(a3=1.5, w1=0.3)  # 2 (1.5 - 1)/pi = 0.318


def test_w1_bound_follows_a3():
    with pytest.raises(ConfigError, match=r"w1=0.4: allowed 0 <= w1 < 2 \(a3 - 1\) / pi = 0.31831"):
        FixedTimeSurface(a3=1.5, w1=0.4)


def test_per_joint_gains_and_which_joint_is_wrong():
    s = FixedTimeSurface(c1=(1.0, 2.0), mu=(0.01, 0.02))
    np.testing.assert_allclose(s._c1, [1.0, 2.0])
    with pytest.raises(ConfigError, match=r"surface.a2: 1.2 in \[0.6, 1.2\] is out of range; allowed: 0.5 < a2 < 1"):
        FixedTimeSurface(a2=(0.6, 1.2))
    with pytest.raises(ConfigError, match="expected a number or a list of 2 numbers"):
        FixedTimeSurface(c1=(1.0, 2.0, 3.0))


def test_boundary_layer_validation():
    assert ControllerConfig(boundary_layer=(0.0, 0.1)).boundary_layer == (0.0, 0.1)
    with pytest.raises(ConfigError, match=r"boundary_layer: -0.1 is out of range; allowed: boundary_layer >= 0"):
        ControllerConfig(boundary_layer=-0.1)


# --- mapping / YAML -------------------------------------------------------------------------------


def _base():
    return load_controller_config("proposed").to_dict()


def test_round_trip_dict_and_yaml(tmp_path):
    for name in PAPER_NAMES:
        cfg = load_controller_config(name)
        assert ControllerConfig.from_dict(cfg.to_dict()) == cfg
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(cfg.to_dict()))
        assert load_controller_config(path) == cfg


def test_unknown_top_level_key():
    data = {**_base(), "gain": 1}
    with pytest.raises(ConfigError, match="gain: unknown key; allowed: name, description, surface"):
        ControllerConfig.from_dict(data, "x.yaml")


def test_key_of_another_kind_is_unknown():
    data = _base()
    data["surface"] = {"kind": "linear", "c1": 1.0, "w1": 0.4}
    with pytest.raises(ConfigError, match=r"^x.yaml: surface.w1: unknown key; allowed: c1$"):
        ControllerConfig.from_dict(data, "x.yaml")


def test_unknown_and_missing_kind():
    data = _base()
    data["reaching"] = {"kind": "exponential", "k1": 1.0}
    with pytest.raises(ConfigError,
                       match=r"reaching.kind='exponential': allowed: arctan, power_rate, variable_rate, double_power"):
        ControllerConfig.from_dict(data)
    data["reaching"] = {"k1": 1.0}
    with pytest.raises(ConfigError, match=r"reaching.kind: missing"):
        ControllerConfig.from_dict(data)


def test_wrong_type():
    data = _base()
    data["surface"]["c1"] = "one"
    with pytest.raises(ConfigError, match=r"surface.c1: expected"):
        ControllerConfig.from_dict(data)


def test_range_error_from_a_file_names_the_file(tmp_path):
    data = _base()
    data["reaching"]["h4"] = 0.5
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as info:
        load_controller_config(path)
    assert str(info.value).startswith(str(path))
    assert "reaching.h4: 0.5 is out of range; allowed: h4 > 0.63662 (h4 > 2/pi, Eq. 16)" in str(info.value)


def test_malformed_yaml_and_unknown_name(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("surface: {kind: linear\n  c1: [1, \n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_controller_config(path)
    with pytest.raises(ConfigError, match=r"unknown controller 'nope'; known: .*proposed"):
        load_controller_config("nope")


def test_an_ablation_is_just_a_yaml(tmp_path):
    data = _base()
    data["name"] = "proposed-doublepower"
    data["reaching"] = {"kind": "double_power", "k1": 2.0, "k2": 2.0, "b1": 1.5, "b2": 0.5}
    path = tmp_path / "ablation.yaml"
    path.write_text(yaml.safe_dump(data))
    cfg = load_controller_config(path)
    assert cfg.surface == load_controller_config("proposed").surface
    assert isinstance(cfg.reaching, DoublePowerReachingLaw)


# --- overrides -----------------------------------------------------------------------------------


def test_flat_dotted_and_nested_overrides():
    cfg = load_controller_config("proposed", k1=3.0, mu=[0.01, 0.02], p1=0.1)
    assert cfg.reaching.k1 == 3.0 and cfg.surface.mu == (0.01, 0.02) and cfg.adaptive.p1 == 0.1
    cfg = load_controller_config("proposed", **{"reaching.k3": 5.0}, surface={"c2": 2.0}, boundary_layer=0.1)
    assert cfg.reaching.k3 == 5.0 and cfg.surface.c2 == 2.0 and cfg.boundary_layer == 0.1
    assert load_controller_config("proposed", k1=np.float32(3.0)).reaching.k1 == 3.0
    assert load_controller_config("proposed", c1=np.array([1.0, 2.0])).surface.c1 == (1.0, 2.0)


def test_kind_override_keeps_shared_gains():
    cfg = load_controller_config("proposed", k1=4.0, reaching="double_power")
    assert cfg.reaching == DoublePowerReachingLaw(k1=4.0, k2=2.0, b1=1.5, b2=0.5)
    cfg = load_controller_config("controller3", surface={"kind": "nonsingular_fixed_time", "mu": 0.02})
    assert cfg.surface == FixedTimeSurface(mu=0.02)


def test_override_errors():
    with pytest.raises(ConfigError, match=r"override zeta: unknown parameter of controller 'proposed'; allowed: .*k1"):
        load_controller_config("proposed", zeta=1.0)
    with pytest.raises(ConfigError, match="override k1: unknown parameter of controller 'controller2'"):
        load_controller_config("controller2", k1=1.0)  # Eq. (52) has no k1
    with pytest.raises(ConfigError, match=r"reaching.k1: -1.0 is out of range; allowed: k1 > 0"):
        load_controller_config("proposed", k1=-1.0)
    with pytest.raises(ConfigError, match=r"surface.kind='bogus'"):
        load_controller_config("proposed", surface="bogus")


def test_frozen_and_hashable():
    cfg = load_controller_config("proposed")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.name = "x"  # type: ignore[misc]
    assert hash(cfg) == hash(load_controller_config("proposed"))
