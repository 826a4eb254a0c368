"""Closed-loop behaviour on the paper's case1: the fixed-time property (Fig. 7) and the ranking of
Table 1 (proposed best on both joints)."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import smc_gym  # noqa: F401  (registers the env)
from smc_gym.control.theory import fixed_time_bound
from smc_gym.envs import OBS_E
from smc_gym.policies import make_policy

NAMES = ("proposed", "controller2", "controller3", "controller4")
TOL = 1e-3  # [rad]


def test_fixed_time_convergence_without_disturbance():
    """From initial position errors of 1e-3 .. 1 rad (both signs, dq0 = 0 so e_dot(0) = -dq_d(0) = [-3, 0]),
    |e| stays below 1e-3 rad on both joints from some time <= T1 + T2 on (T1 = 2.687 s, T2 = 14.09 s)."""
    cfg_policy_env = gym.make("TwoLinkTracking-v0", scenario="case1", disturbance={"kind": "none"})
    bound = float(fixed_time_bound(make_policy("proposed", cfg_policy_env).config).total.max())
    horizon = math.ceil(bound) + 1.0  # run past the bound to see that the error stays small
    e0 = np.array([1e-3, -1e-3, 1e-2, -3e-2, 0.1, -0.1, 0.5, -0.5, 1.0, -1.0, 0.7, -0.2])
    e0 = np.stack([e0, e0[::-1]], -1)  # (12, 2): different errors on the two joints
    env = gym.make_vec("TwoLinkTracking-v0", num_envs=len(e0), vectorization_mode="vector_entry_point",
                       scenario="case1", disturbance={"kind": "none"}, horizon=horizon, max_episode_steps=None)
    policy = make_policy("proposed", env)
    q_d0 = np.array([0.0, 1.0])  # q_d(0) = [sin 0, cos 0]
    obs, _ = env.reset(seed=0, options={"q0": q_d0 + e0})
    np.testing.assert_allclose(obs[:, OBS_E], e0, atol=1e-15)
    state = None
    dt = env.dt
    last_above = np.zeros(len(e0))
    for k in range(env.max_steps):
        action, state = policy.predict(obs, state)
        obs, _, term, trunc, info = env.step(action)
        assert not term.any(), info["failure"]
        above = np.abs(info["tracking_error"]).max(1) >= TOL
        last_above[above] = (k + 1) * dt
    assert trunc.all()
    assert np.all(last_above <= bound), dict(zip(map(tuple, e0), last_above, strict=False))
    # and the paper's Fig. 7 picture: settling depends little on the initial error
    assert last_above.max() - last_above.min() < 1.0


def _rmse_deg(name):
    env = gym.make("TwoLinkTracking-v0", scenario="case1")
    policy = make_policy(name, env)
    obs, _ = env.reset(seed=0)
    state, errors = None, []
    while True:
        action, state = policy.predict(obs, state)
        obs, _, term, trunc, info = env.step(action)
        errors.append(info["tracking_error"])
        if term or trunc:
            break
    assert not term and len(errors) == 10_000
    e = np.degrees(np.array(errors))
    return np.sqrt(np.mean(e**2, axis=0))  # Eq. (58), per joint


@pytest.fixture(scope="module")
def rmse():
    return {name: _rmse_deg(name) for name in NAMES}


def test_proposed_has_the_lowest_rmse_on_both_joints(rmse):
    for joint in (0, 1):
        others = {n: rmse[n][joint] for n in NAMES[1:]}
        assert rmse["proposed"][joint] < min(others.values()), (joint, rmse)


def test_all_controllers_track(rmse):
    for name in NAMES:
        assert np.all(np.isfinite(rmse[name])) and np.all(rmse[name] < 10.0), (name, rmse[name])
