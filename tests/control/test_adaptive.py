"""The adaptive law (Eq. 19, forward Euler) and its compensation (Eq. 20): the law itself, and the
estimates on the case1 closed loop (bounded, rising while |s| > 0)."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import smc_gym  # noqa: F401  (registers the env)
from smc_gym.control import AdaptiveLaw
from smc_gym.envs import OBS_DQ, OBS_E, OBS_EDOT, OBS_Q
from smc_gym.policies import make_policy


def test_rate_is_eq19():
    law = AdaptiveLaw(p1=0.1, p2=0.2, p3=0.3, m1=1.0, m2=2.0, m3=3.0)
    v = np.array([[0.5, 0.1], [0.2, 0.0], [0.3, 0.4]])
    abs_s, q, dq = np.array([2.0, 0.5]), np.array([-1.5, 0.2]), np.array([3.0, -0.5])
    expected = np.array([
        0.1 * (abs_s - 1.0 * v[0]),
        0.2 * (abs_s * np.abs(q) - 2.0 * v[1]),
        0.3 * (abs_s * dq**2 - 3.0 * v[2]),
    ])
    np.testing.assert_allclose(law.rate(v, abs_s, q, dq), expected, rtol=1e-15)
    np.testing.assert_allclose(law.step(v, abs_s, q, dq, 1e-3), v + 1e-3 * expected, rtol=1e-15)
    # compensation (v1 + v2 |q| + v3 dq^2) sign(s), Eq. (20)
    sgn = np.array([-1.0, 1.0])
    np.testing.assert_allclose(law.compensation(v, q, dq, sgn), (v[0] + v[1] * np.abs(q) + v[2] * dq**2) * sgn)


def test_rises_from_zero_while_s_nonzero_and_leaks_at_s_zero():
    law = AdaptiveLaw()
    v0 = law.initial_state()
    assert v0.shape == (3, 2) and np.all(v0 == 0)
    v1 = law.step(v0, np.array([0.3, 1e-9]), np.array([0.5, -0.2]), np.array([1.0, -2.0]), 1e-3)
    assert np.all(v1 > 0)
    v2 = law.step(v1, np.zeros(2), np.zeros(2), np.zeros(2), 1e-3)
    assert np.all(v2 < v1) and np.all(v2 > 0)  # leakage only: decays, stays positive
    assert np.all(law.compensation(v1, np.ones(2), np.ones(2), np.zeros(2)) == 0)  # sign(0) = 0


def test_batched_state():
    law = AdaptiveLaw(p1=(0.1, 0.2))
    v = np.zeros((5, 3, 2))
    out = law.step(v, np.ones((5, 2)), np.ones((5, 2)), np.ones((5, 2)), 0.5)
    np.testing.assert_allclose(out[:, 0, :], np.tile([0.05, 0.1], (5, 1)))


def _rollout(name):
    env = gym.make("TwoLinkTracking-v0", scenario="case1")
    policy = make_policy(name, env)
    obs, _ = env.reset(seed=0)
    state, vs, ss, qs, dqs = None, [np.zeros((3, 2))], [], [], []
    while True:
        s, _ = policy.controller.surface(obs[OBS_E], obs[OBS_EDOT])
        ss.append(s)
        qs.append(obs[OBS_Q])
        dqs.append(obs[OBS_DQ])
        action, state = policy.predict(obs, state)
        vs.append(state[0])
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            break
    assert not term
    return np.array(vs), np.array(ss), np.array(qs), np.array(dqs), policy.controller.adaptive


@pytest.mark.parametrize("name", ["proposed", "controller2", "controller3", "controller4"])
def test_estimates_bounded_and_rising_on_case1(name):
    v, s, q, dq, law = _rollout(name)
    assert v.shape == (10001, 3, 2)
    assert np.all(np.isfinite(v)) and np.all(v >= 0)
    a = np.abs(s)
    # bounded by the leakage: v_k <= sup(|s| g) / m (Euler of Eq. 19 from 0, 1 - dt p m > 0)
    regs = [a, a * np.abs(q), a * dq**2]
    leak = (law._pm[0] / law._p[0], law._pm[1] / law._p[1], law._pm[2] / law._p[2])
    for k, (reg, m) in enumerate(zip(regs, leak, strict=True)):
        assert np.all(v[:, k, :] <= reg.max(0) / m * (1 + 1e-12))
        # rising exactly where the driving term exceeds the leakage (|s| > 0 and v_hat still small)
        rising = reg > m * v[:-1, k, :]
        assert np.all(v[1:, k, :][rising] > v[:-1, k, :][rising])
        assert np.all(v[1:, k, :][~rising] <= v[:-1, k, :][~rising])
    # during the reaching phase (first 0.5 s, |s| clearly > 0) every estimate rises monotonically
    assert np.all(np.diff(v[:500, 0, :], axis=0) > 0)
    assert np.all(v[-1] > 0)
