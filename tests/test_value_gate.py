"""One value gate (issue 18 item 6): every numeric field of every config dataclass declares its range where
it is defined (``field(metadata=config_io.bounded(...))``), and every search range lies inside it.

The config classes are found, not listed: the roots (the scenario, the agent config and its
hyperparameters of every algorithm, the deploy card, every controller family's config and every part
kind of the SMC family) and, recursively, every dataclass named in a field annotation of one found.
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path

import pytest

from smc_gym import config_io
from smc_gym.config_io import CONFIG_DIR, ConfigError, check_bounds, load_yaml, within


def _roots() -> list[type]:
    from smc_gym.control.adaptive import AdaptiveLaw
    from smc_gym.control.reaching import REACHING_LAWS
    from smc_gym.control.registry import FAMILIES, family_of
    from smc_gym.control.surfaces import SURFACES
    from smc_gym.envs.episode import ScalarOptions
    from smc_gym.policies.agents import DeploySpec
    from smc_gym.rl.config import HYPERPARAMS, AgentConfig
    from smc_gym.scenarios import Scenario

    return [Scenario, AgentConfig, *HYPERPARAMS.values(), DeploySpec, ScalarOptions, *(family_of(f)[0] for f in FAMILIES),
            *SURFACES.values(), *REACHING_LAWS.values(), AdaptiveLaw]


def _leaves(tp) -> list:
    """The plain types inside an annotation (unions, optionals and tuples unwrapped)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType, tuple):
        return [leaf for arg in typing.get_args(tp) if arg is not Ellipsis for leaf in _leaves(arg)]
    return [tp]


def config_classes() -> list[type]:
    found: dict[str, type] = {}
    todo = _roots()
    while todo:
        cls = todo.pop()
        key = f"{cls.__module__}.{cls.__qualname__}"
        if key in found:
            continue
        found[key] = cls
        for tp in typing.get_type_hints(cls).values():
            todo += [leaf for leaf in _leaves(tp) if dataclasses.is_dataclass(leaf)]
        todo += [sub for sub in cls.__subclasses__() if dataclasses.is_dataclass(sub)]
    return [found[k] for k in sorted(found)]


def _numeric(tp) -> bool:
    return any(leaf in (int, float) for leaf in _leaves(tp))


def unbounded_fields(cls: type) -> list[str]:
    hints = typing.get_type_hints(cls)
    return [f.name for f in dataclasses.fields(cls)
            if f.init and _numeric(hints[f.name]) and "range" not in f.metadata]


def _param(cls: type):
    return pytest.param(cls, id=cls.__qualname__)


def test_the_walk_finds_every_kind_of_config():
    names = {c.__qualname__ for c in config_classes()}
    assert {"Scenario", "DisturbanceConfig", "NoiseConfig", "ReferenceConfig", "FrictionConfig", "RewardConfig",
            "EvaluationConfig", "RandomizeConfig", "Distribution", "PlantDistribution", "AgentConfig", "PolicyKwargs",
            "PPOParams", "SACParams", "TD3Params", "DeploySpec", "ControllerConfig", "PIDConfig",
            "ComputedTorqueConfig", "SuperTwistingConfig", "FixedTimeSurface", "LinearSurface",
            "ArctanReachingLaw", "DoublePowerReachingLaw", "AdaptiveLaw", "ScalarOptions"} <= names


@pytest.mark.parametrize("cls", [_param(c) for c in config_classes()])
def test_every_numeric_field_declares_its_range(cls):
    assert unbounded_fields(cls) == [], f"{cls.__qualname__}: numeric fields without config_io.bounded(...)"


def test_the_walk_fails_on_a_numeric_field_without_a_range():
    @dataclasses.dataclass(frozen=True)
    class NewDisturbance:
        gain: float = 1.0  #: no range: refused by the walk
        tag: str = "x"
        ok: float = dataclasses.field(default=1.0, metadata=config_io.bounded(0, 2, "-"))

    assert unbounded_fields(NewDisturbance) == ["gain"]


@pytest.mark.parametrize("cls", [c for c in config_classes() if c.__qualname__ != "ReferenceConfig"],
                         ids=lambda c: c.__qualname__)
def test_defaults_lie_inside_the_declared_ranges(cls):
    """Every default value is a value the gate accepts (a default outside its own range would be refused
    the moment a YAML restates it)."""
    for f in dataclasses.fields(cls):
        if "range" in f.metadata and f.default is not dataclasses.MISSING and f.default is not None:
            assert within(cls, f.name, f.default), f"{cls.__qualname__}.{f.name} = {f.default!r}"


def test_a_huge_value_in_any_bounded_field_is_refused():
    """The gate sees every declared range: 1e300 in each bounded field of the disturbance and the scenario
    is a one-line ConfigError naming that field (the field that let 1e300 through before)."""
    from smc_gym.scenarios import load_scenario

    from smc_gym.disturbances import DisturbanceConfig

    for f in dataclasses.fields(DisturbanceConfig):
        if "range" in f.metadata:
            huge = 10**6 if isinstance(f.default, int) else 1e300  # an integer of 1e300 is refused as too large
            value = [huge, 1.0] if isinstance(f.default, tuple) else huge
            with pytest.raises(ConfigError, match=rf"disturbance\.{f.name}: .*is out of range") as info:
                load_scenario("case1", disturbance={f.name: value})
            assert "\n" not in str(info.value)


def test_check_bounds_holds_for_a_config_built_in_code():
    from smc_gym.disturbances import DisturbanceConfig, NoiseConfig

    with pytest.raises(ConfigError, match=r"^disturbance\.frequency: 1e\+300 in \[1e\+300, 1\.0\] is out of range"):
        DisturbanceConfig(frequency=(1e300, 1.0))
    with pytest.raises(ConfigError, match=r"^noise\.sigma_dq: expected a finite number, got \[nan, 0\.0\]$"):
        NoiseConfig(sigma_dq=(math.nan, 0.0))
    check_bounds(DisturbanceConfig())  # the defaults pass


# --- search ranges inside the declared ranges -------------------------------------------------------
def _agent_field(algo: str, key: str) -> tuple[type, str]:
    from smc_gym.rl.config import HYPERPARAMS, AgentConfig, PolicyKwargs

    section, _, name = key.rpartition(".")
    return {"": AgentConfig, "hyperparams": HYPERPARAMS[algo], "policy_kwargs": PolicyKwargs}[section], name


SEARCH_FILES = sorted((Path(CONFIG_DIR) / "agents" / "search").glob("*.yaml"))


@pytest.mark.parametrize("path", SEARCH_FILES, ids=lambda p: p.stem)
def test_rl_search_spaces_lie_inside_the_declared_ranges(path):
    data = load_yaml(path)
    checked = 0
    for key, spec in data["params"].items():
        cls, name = _agent_field(data["algo"], key)
        values = spec["choices"] if spec["type"] == "categorical" else [spec["low"], spec["high"]]
        numbers = [v for v in values if not isinstance(v, (str, bool))]
        if not numbers:
            continue
        assert "range" in {f.name: f for f in dataclasses.fields(cls)}[name].metadata, f"{key}: no declared range"
        outside = [v for v in numbers if not within(cls, name, v)]
        assert not outside, f"{path.name}: {key}: {outside} outside the declared range of {cls.__name__}.{name}"
        checked += 1
    assert checked >= 3


def _controller_parts():
    from smc_gym.control.registry import controller_names, load_controller_config

    seen = {}
    for name in controller_names():
        for section, part in load_controller_config(name).tunable_parts().items():
            seen.setdefault(type(part), section)
    return sorted(seen.items(), key=lambda kv: kv[0].__qualname__)


@pytest.mark.parametrize("cls,section", _controller_parts(), ids=lambda x: getattr(x, "__qualname__", x))
def test_controller_tuning_ranges_lie_inside_the_declared_ranges(cls, section):
    assert cls.SEARCH, f"{cls.__qualname__}: no tunable gain"
    for gain, (lower, upper, *_) in cls.SEARCH.items():
        assert within(cls, gain, [lower, upper]), \
            f"{cls.__qualname__}.{gain}: search range [{lower}, {upper}] outside its declared range"
