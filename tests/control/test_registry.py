"""The controller registry (smc_gym.control.registry) walked: every YAML of configs/controllers/, whatever its
family, loads by name and by path, becomes a policy of the env and acts inside the action space."""
import numpy as np
import pytest

from smc_gym.control import load_controller_config
from smc_gym.control.registry import controller_names
from smc_gym.policies import make_policy

from conftest import ROOT

ENV_ARGS = {"scenario": "case1", "horizon": 0.01}  #: the conftest ``env`` fixture
CONFIGS = sorted((ROOT / "configs" / "controllers").glob("*.yaml"))


def test_the_registry_lists_every_config_file():
    assert CONFIGS and sorted(controller_names()) == sorted(p.stem for p in CONFIGS)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_every_controller_config_loads_and_acts(env, path):
    config = load_controller_config(path.stem)
    assert config.name == path.stem and load_controller_config(path) == config
    policy = make_policy(path.stem, env)
    obs, _ = env.reset(seed=0)
    state = None
    for _ in range(3):
        action, state = policy.predict(obs, state, deterministic=True)
        assert action.shape == (2,) and np.isfinite(action).all() and env.action_space.contains(action)
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
