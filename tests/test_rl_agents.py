"""The shipped agents (agents/<name>/): they load through make_policy, act inside the action space and
run a short episode on the standard env. Skipped (per agent) only when its files are absent."""
import gymnasium as gym
import numpy as np
import pytest

import smc_gym  # noqa: F401
from smc_gym.policies import make_policy, policy_names
from smc_gym.rl import agents
from smc_gym.rl.deploy import AGENTS_DIR

SCENARIO = {"ppo": "case1", "sac": "case1", "residual-sac": "light-arm"}


def test_agents_are_registered():
    agents.register_agents()
    assert set(agents.AGENT_NAMES) <= set(policy_names())


def test_agents_dir_is_not_a_package():
    assert not (AGENTS_DIR / "__init__.py").exists()


@pytest.mark.parametrize("name", agents.AGENT_NAMES)
def test_shipped_agent_runs_a_short_episode(name):
    if not (AGENTS_DIR / name / "model.zip").is_file():
        pytest.skip(f"agents/{name}/model.zip not present (train it with python -m smc_gym.train)")
    agents.register_agents()
    env = gym.make("TwoLinkTracking-v0", scenario=SCENARIO[name], horizon=0.2)
    policy = make_policy(name, env)
    obs, _ = env.reset(seed=0)
    state, n = None, 0
    while True:
        action, state = policy.predict(obs, state, None, True)
        assert action.shape == (2,) and action.dtype == np.float32
        assert env.action_space.contains(action)
        obs, reward, terminated, truncated, info = env.step(action)
        assert np.isfinite(reward) and info["failure"] is None
        n += 1
        if terminated or truncated:
            break
    assert n == 200
    # batched predict: rows of a batch act like single rows
    batch = np.stack([obs, obs])
    a_batch, _ = policy.predict(batch, None, None, True)
    a_one, _ = policy.predict(obs, None, None, True)
    np.testing.assert_allclose(a_batch[0], a_one, atol=1e-6)
    # save/load: loading again gives the same deterministic actions
    again = make_policy(name, env)
    np.testing.assert_allclose(again.predict(batch, None, None, True)[0], a_batch, atol=1e-6)
