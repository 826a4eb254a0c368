"""The agents registry: names found from configs/agents/ and agents/ (no list in code), every shipped
seed loads through make_policy, acts inside the action space and runs a short episode; the algorithm
table drives train and deploy."""
import shutil

import gymnasium as gym
import numpy as np
import pytest

import smc_gym  # noqa: F401
from smc_gym.config_io import ConfigError, config_names
from smc_gym.policies import PolicyUnavailable, make_policy, policy_names
from smc_gym.policies import agents
from smc_gym.rl.algorithms import ALGORITHMS, ALGOS, actor_from_model, algo_spec
from smc_gym.rl.config import HYPERPARAMS, load_agent_config
from smc_gym.policies.agents import AGENTS_DIR, agent_seeds

SCENARIO = {"ppo": "case1", "sac": "case1", "residual-sac": "light-arm"}
SHIPPED = [(name, seed) for name in SCENARIO for seed in agent_seeds(AGENTS_DIR / name)]


def test_agents_are_found_from_configs_and_folders(tmp_path, monkeypatch):
    names = agents.agent_names()
    assert set(config_names("agents")) <= set(names) <= set(policy_names())
    assert {"ppo", "sac", "residual-sac", "td3"} <= set(names)
    # a trained folder without a config is an agent too; a folder without seeds is not
    shutil.copytree(AGENTS_DIR / "sac" / "seed-0", tmp_path / "my-sac" / "seed-4")
    (tmp_path / "empty").mkdir()
    (tmp_path / ".hidden").mkdir()
    monkeypatch.setattr(agents, "AGENTS_DIR", tmp_path)
    try:
        names = agents.agent_names()
        assert "my-sac" in names and "empty" not in names and ".hidden" not in names
        with pytest.raises(PolicyUnavailable, match="has train_seed 0, its folder says seed-4"):
            make_policy("my-sac", gym.make("TwoLinkTracking-v0"))
        card = tmp_path / "my-sac" / "seed-4" / "agent.json"
        card.write_text(card.read_text().replace('"train_seed": 0', '"train_seed": 4'))
        policy = make_policy("my-sac", gym.make("TwoLinkTracking-v0"))
        assert policy.train_seed == 4 and policy.name == "my-sac"
        with pytest.raises(PolicyUnavailable, match="no trained agent"):
            make_policy("td3", gym.make("TwoLinkTracking-v0"))  # a config, not trained here
    finally:
        monkeypatch.undo()


def test_agents_dir_is_not_a_package():
    assert not (AGENTS_DIR / "__init__.py").exists()


def test_algorithm_table_drives_configs_and_hyperparameters():
    assert ALGOS == tuple(ALGORITHMS) and set(ALGOS) >= {"ppo", "sac", "td3"}
    for name, spec in ALGORITHMS.items():
        assert HYPERPARAMS[name] is spec.hyperparams
        assert spec.model_class().__name__ == name.upper()
    with pytest.raises(ConfigError, match=f"unknown algorithm; allowed: {', '.join(ALGOS)}$"):
        algo_spec("a2c")
    for name in ALGOS:  # each algorithm's hyperparameters as configs/agents/<name>.yaml
        assert load_agent_config(name).algo == name


@pytest.mark.parametrize("algo", ALGOS)
def test_actor_of_every_algorithm_equals_sb3_predict(algo):
    """The table's actor layout cuts the right layers out of each SB3 policy (untrained, random weights)."""
    env = gym.make("TwoLinkTracking-v0")
    cls = algo_spec(algo).model_class()
    model = cls("MlpPolicy", env, policy_kwargs={"net_arch": [16, 8]}, device="cpu", seed=0,
                **({"n_steps": 64, "batch_size": 32} if algo == "ppo" else {}))
    actor = actor_from_model(model, algo, "relu" if algo != "ppo" else "tanh")
    assert actor.hidden == [16, 8] and actor.obs_dim == 14 and actor.act_dim == 2
    x = np.random.default_rng(0).normal(size=(64, 14)).astype(np.float32)
    expected, _ = model.predict(x, deterministic=True)
    np.testing.assert_allclose(actor(x), expected, rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="not a"):
        other = next(a for a in ALGOS if a != algo)
        actor_from_model(model, other, "relu")


@pytest.mark.parametrize("name,seed", SHIPPED)
def test_shipped_agent_runs_a_short_episode(name, seed):
    env = gym.make("TwoLinkTracking-v0", scenario=SCENARIO[name], horizon=0.2)
    policy = make_policy(name, env, seed=seed)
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
    # loading again gives the same deterministic actions
    again = make_policy(name, env, seed=seed)
    np.testing.assert_allclose(again.predict(batch, None, None, True)[0], a_batch, atol=1e-6)
