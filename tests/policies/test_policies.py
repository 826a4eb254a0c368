"""Policies: the make_policy registry and the SB3 predict contract (docs/design.md section 3)."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import smc_gym
from smc_gym.config_io import ConfigError
from smc_gym.envs import OBS_DIM, OBS_E
from smc_gym.policies import (
    PolicyUnavailable,
    SMCPolicy,
    make_policy,
    policy_names,
    register_policy,
)
from smc_gym.policies import _REGISTRY

from conftest import random_observations

NAMES = ("proposed", "controller2", "controller3", "controller4")


@pytest.fixture
def clean_registry():
    before = dict(_REGISTRY)
    yield
    _REGISTRY.clear()
    _REGISTRY.update(before)


def _observations(n, seed=0, scale=1.0):
    obs = random_observations(n, seed, scale)
    obs[::3, OBS_E] *= 1e-3  # some rows inside |e| < mu
    return obs


# --- registry ------------------------------------------------------------------------------------


def test_names_and_unknown_name(env):
    assert set(NAMES) <= set(policy_names())
    with pytest.raises(ValueError) as info:
        make_policy("no-such-policy", env)
    for name in NAMES:
        assert name in str(info.value)


def test_package_level_make_policy(env):
    assert isinstance(smc_gym.make_policy("proposed", env), SMCPolicy)


def test_register_policy(env, clean_registry):
    class Dummy:
        def __init__(self, env, **kw):
            self.kw = kw

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(2, np.float32), state

    register_policy("dummy", Dummy)
    assert "dummy" in policy_names()
    assert make_policy("dummy", env, a=1).kw == {"a": 1}
    with pytest.raises(ValueError, match="already defined"):
        register_policy("dummy", Dummy)
    with pytest.raises(ValueError, match="already defined"):
        register_policy("proposed", Dummy)
    register_policy("dummy", Dummy, overwrite=True)

    def missing(env, **kw):
        raise PolicyUnavailable("agents/ppo/model.zip not found")

    register_policy("ppo-missing", missing)
    with pytest.raises(FileNotFoundError):
        make_policy("ppo-missing", env)
    assert issubclass(PolicyUnavailable, FileNotFoundError)


def test_overrides_and_bad_overrides(env):
    policy = make_policy("proposed", env, k1=3.0, boundary_layer=0.05)
    assert policy.config.reaching.k1 == 3.0 and policy.config.boundary_layer == 0.05
    with pytest.raises(ConfigError, match=r"h4: 0.1 is out of range; allowed: h4 > 0.63662 \(h4 > 2/pi, Eq. 16\)"):
        make_policy("proposed", env, h4=0.1)


def test_yaml_path_is_a_policy(env, tmp_path):
    import yaml

    from smc_gym.control import load_controller_config

    data = load_controller_config("controller4").to_dict()
    data["name"] = "my-variant"
    path = tmp_path / "my-variant.yaml"
    path.write_text(yaml.safe_dump(data))
    policy = make_policy(str(path), env)
    assert policy.name == "my-variant"


# --- env kinds ------------------------------------------------------------------------------------


def test_attributes_from_single_vector_and_sb3_envs():
    single = gym.make("TwoLinkTracking-v0", scenario="mismatch")
    vec = gym.make_vec("TwoLinkTracking-v0", num_envs=3, vectorization_mode="vector_entry_point", scenario="mismatch")
    sb3 = make_vec_env("TwoLinkTracking-v0", n_envs=2, env_kwargs={"scenario": "mismatch"})
    for e in (single, vec, sb3):
        policy = make_policy("proposed", e)
        nominal = policy.controller.nominal_arm
        assert nominal == single.unwrapped.nominal_arm
        assert nominal != single.unwrapped.arm  # the nominal model, not the plant
        np.testing.assert_array_equal(policy.tau_max, single.unwrapped.tau_max)
        assert policy.controller.dt == single.unwrapped.dt
    sb3.close()


# --- predict contract ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_single_observation(env, name):
    policy = make_policy(name, env)
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs)
    assert action.shape == (2,) and action.dtype == np.float32
    assert env.action_space.contains(action)
    assert state.shape == (1, 3, 2) and state.dtype == np.float64
    # a (3, 2) state is accepted with a 1-D observation; deterministic flag accepted
    a2, s2 = policy.predict(obs, state[0], deterministic=False)
    a3, s3 = policy.predict(obs, state)
    np.testing.assert_array_equal(a2, a3)
    np.testing.assert_array_equal(s2, s3)


@pytest.mark.parametrize("name", NAMES)
def test_batch_equals_row_by_row(env, name):
    policy = make_policy(name, env)
    obs = _observations(257)
    state = np.random.default_rng(1).uniform(0, 0.1, (257, 3, 2))
    actions, new_state = policy.predict(obs, state)
    assert actions.shape == (257, 2) and new_state.shape == (257, 3, 2)
    for i in range(257):
        a, s = policy.predict(obs[i], state[i : i + 1])
        np.testing.assert_allclose(a, actions[i], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(s[0], new_state[i], rtol=1e-12, atol=1e-18)
        a1, _s1 = policy.predict(obs[i : i + 1], state[i : i + 1])  # a batch of one keeps its axis
        assert a1.shape == (1, 2)
        np.testing.assert_array_equal(a1[0], a)


def test_deterministic_and_stateless(env):
    policy = make_policy("proposed", env)
    obs = _observations(16)
    state = np.full((16, 3, 2), 0.05)
    copy = state.copy()
    a1, s1 = policy.predict(obs, state)
    a2, s2 = policy.predict(obs, state)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(state, copy)  # input state not modified
    assert s1 is not state


def test_none_state_and_episode_start(env):
    policy = make_policy("proposed", env)
    obs = _observations(4)
    zeros = np.zeros((4, 3, 2))
    a0, s0 = policy.predict(obs, None)
    a_z, s_z = policy.predict(obs, zeros)
    np.testing.assert_array_equal(a0, a_z)
    np.testing.assert_array_equal(s0, s_z)
    state = np.full((4, 3, 2), 0.3)
    start = np.array([True, False, True, False])
    a, s = policy.predict(obs, state, episode_start=start)
    a_ref, s_ref = policy.predict(obs, np.where(start[:, None, None], 0.0, state))
    np.testing.assert_array_equal(a, a_ref)
    np.testing.assert_array_equal(s, s_ref)
    np.testing.assert_array_equal(s[[0, 2]], s0[[0, 2]])  # reset rows start from v_hat = 0
    assert not np.array_equal(s[[1, 3]], s0[[1, 3]])  # kept rows used their own v_hat


def test_actions_always_inside_the_space(env):
    policy = make_policy("proposed", env)
    for scale in (1e-6, 1.0, 100.0, 1e6):
        obs = _observations(200, seed=int(scale) % 7, scale=scale)
        actions, state = policy.predict(obs)
        assert actions.dtype == np.float32
        assert np.all(np.abs(actions) <= 1.0)
        assert all(env.action_space.contains(a) for a in actions)
        assert np.all(np.isfinite(state))


def test_bad_shapes(env):
    policy = make_policy("proposed", env)
    with pytest.raises(ValueError, match="observation of shape"):
        policy.predict(np.zeros(13))
    with pytest.raises(ValueError, match="state of shape"):
        policy.predict(np.zeros((2, OBS_DIM)), np.zeros((3, 3, 2)))
    with pytest.raises(ValueError, match="episode_start"):
        policy.predict(np.zeros((2, OBS_DIM)), None, episode_start=np.array([True, False, True]))


@pytest.mark.parametrize("name", NAMES)
def test_evaluate_policy_runs(env, name):
    mean, std = evaluate_policy(make_policy(name, env), env, n_eval_episodes=1, warn=False)
    assert np.isfinite(mean) and std == 0.0


def test_evaluate_policy_on_an_sb3_vecenv_with_states():
    venv = make_vec_env("TwoLinkTracking-v0", n_envs=2, env_kwargs={"scenario": "case1", "horizon": 0.3})
    _rewards, lengths = evaluate_policy(make_policy("proposed", venv), venv, n_eval_episodes=4,
                                       return_episode_rewards=True, warn=False)
    assert lengths == [300] * 4
    venv.close()


def test_rollout_vector_env_equals_single_env():
    """Same policy on the native vector env (batched predict) and on single envs: same trajectories."""
    n, steps = 3, 200
    q0 = np.array([[0.2, 0.8], [-0.5, 1.5], [0.01, 1.0]])
    vec = gym.make_vec("TwoLinkTracking-v0", num_envs=n, vectorization_mode="vector_entry_point", scenario="case1")
    policy = make_policy("proposed", vec)
    obs, _ = vec.reset(seed=0, options={"q0": q0})
    state = None
    for _ in range(steps):
        actions, state = policy.predict(obs, state)
        obs, *_ = vec.step(actions)
    for i in range(n):
        single = gym.make("TwoLinkTracking-v0", scenario="case1")
        o, _ = single.reset(seed=i, options={"q0": q0[i]})
        s = None
        for _ in range(steps):
            a, s = policy.predict(o, s)
            o, *_ = single.step(a)
        np.testing.assert_allclose(o, obs[i], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(s[0], state[i], rtol=1e-9, atol=1e-15)


def test_pickle_round_trip(env):
    import copy
    import pickle

    policy = make_policy("controller2", env)
    obs = _observations(8)
    a, s = policy.predict(obs)
    for clone in (pickle.loads(pickle.dumps(policy)), copy.deepcopy(policy)):
        a2, s2 = clone.predict(obs)
        np.testing.assert_array_equal(a, a2)
        np.testing.assert_array_equal(s, s2)


def test_native_vector_env_loop_with_autoreset():
    """The documented loop: rows that ended restart from v_hat = 0 on the step after (NEXT_STEP)."""
    venv = gym.make_vec("TwoLinkTracking-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        scenario="case1", horizon=0.05)
    policy = make_policy("proposed", venv)
    obs, _ = venv.reset(seed=0)
    state, ended = None, np.zeros(2, bool)
    resets = 0
    for _ in range(120):
        action, state = policy.predict(obs, state, episode_start=ended)
        if ended.any():
            resets += 1
            # the state computed from a fresh episode's first observation equals a fresh start's
            _, fresh = policy.predict(obs[ended], None)
            np.testing.assert_array_equal(state[ended], fresh)
        obs, _, terminated, truncated, _ = venv.step(action)
        ended = terminated | truncated
    assert resets == 2  # 50-step episodes: rows reset after steps 50 and 101
