"""Desired trajectories (exact derivatives, scalar = batch) and disturbance models."""
import math

import gymnasium as gym
import numpy as np
import pytest

import smc_gym  # noqa: F401
from smc_gym.config_io import ConfigError
from smc_gym.disturbances import DisturbanceConfig, NoiseConfig, make_disturbance
from smc_gym.references import ReferenceConfig, make_reference

REFERENCES = [
    ReferenceConfig(),  # the paper's [sin 3t, cos 3t]
    ReferenceConfig(amplitude=(0.5, 0.2), omega=(1.0, 4.0), phase=(0.3, -1.0), offset=(0.1, -0.2)),
    ReferenceConfig(kind="point-to-point", start=(0.2, -0.4), goal=(1.0, 0.5), duration=1.5),
]


def test_paper_reference_is_sin_3t_cos_3t():
    ref = make_reference(ReferenceConfig())
    for t in (0.0, 0.37, 2.5, 9.999):
        qd1, qd2, dqd1, dqd2, ddqd1, ddqd2 = ref.scalar(t)
        np.testing.assert_allclose([qd1, qd2], [math.sin(3 * t), math.cos(3 * t)], atol=1e-15)
        np.testing.assert_allclose([dqd1, dqd2], [3 * math.cos(3 * t), -3 * math.sin(3 * t)], atol=1e-14)
        np.testing.assert_allclose([ddqd1, ddqd2], [-9 * math.sin(3 * t), -9 * math.cos(3 * t)], atol=1e-13)


@pytest.mark.parametrize("cfg", REFERENCES, ids=["paper", "sine", "point-to-point"])
def test_derivatives_match_central_differences(cfg):
    ref = make_reference(cfg)
    h = 1e-5
    for t in np.linspace(0.01, 3.0, 37):
        lo, hi = np.array(ref.scalar(t - h)), np.array(ref.scalar(t + h))
        mid = np.array(ref.scalar(t))
        np.testing.assert_allclose((hi[:2] - lo[:2]) / (2 * h), mid[2:4], atol=1e-7)  # dq_d
        np.testing.assert_allclose((hi[2:4] - lo[2:4]) / (2 * h), mid[4:6], atol=1e-6)  # ddq_d


@pytest.mark.parametrize("cfg", REFERENCES, ids=["paper", "sine", "point-to-point"])
def test_batch_equals_scalar(cfg):
    ref = make_reference(cfg)
    t = np.linspace(0.0, 4.0, 17)
    qd, dqd, ddqd = ref.batch(t)
    for i, ti in enumerate(t):
        np.testing.assert_allclose(np.r_[qd[i], dqd[i], ddqd[i]],
                                   np.array(ref.scalar(ti))[[0, 1, 2, 3, 4, 5]], atol=1e-14)


def test_point_to_point_starts_and_ends_at_rest():
    ref = make_reference(REFERENCES[2])
    start, end = np.array(ref.scalar(0.0)), np.array(ref.scalar(1.5))
    np.testing.assert_allclose(start, [0.2, -0.4, 0, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(end, [1.0, 0.5, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(ref.scalar(5.0), ref.scalar(1.5))  # hold


def test_paper_disturbance_values():
    d = make_disturbance(DisturbanceConfig())
    d.set_params(d.sample(np.random.default_rng(0)))
    for t in (0.0, 0.125, 0.25, 0.8):
        v = 1.0 + 2.0 * math.sin(2.0 * math.pi * t)
        np.testing.assert_allclose(d.scalar(t), (v, v), atol=1e-15)


def test_step_disturbance_switches_on_and_off():
    d = make_disturbance(DisturbanceConfig(kind="step", magnitude=(3.0, -2.0), t_on=1.0, t_off=1.5))
    assert d.scalar(0.999) == (0.0, 0.0)
    assert d.scalar(1.0) == (3.0, -2.0) and d.scalar(1.49) == (3.0, -2.0)
    assert d.scalar(1.5) == (0.0, 0.0)
    d.set_params(np.zeros((3, 0)))
    np.testing.assert_array_equal(d.batch(np.array([0.5, 1.2, 2.0])), [[0, 0], [3, -2], [0, 0]])


def test_random_disturbance_is_seeded_bounded_and_batch_equals_scalar():
    cfg = DisturbanceConfig(kind="random", amplitude=(2.0, 1.0), n_components=4, max_frequency=3.0)
    d = make_disturbance(cfg)
    p1, p2 = d.sample(np.random.default_rng(5)), d.sample(np.random.default_rng(5))
    np.testing.assert_array_equal(p1, p2)
    assert not np.array_equal(p1, d.sample(np.random.default_rng(6)))
    d.set_params(p1)
    t = np.linspace(0, 5, 200)
    vals = np.array([d.scalar(ti) for ti in t])
    assert np.all(np.abs(vals[:, 0]) <= 4 * 2.0) and np.all(np.abs(vals[:, 1]) <= 4 * 1.0)
    d.set_params(np.stack([p1] * len(t)))
    np.testing.assert_allclose(d.batch(t), vals, atol=1e-13)


def test_env_step_disturbance_moves_the_arm():
    a = np.zeros(2, np.float32)
    finals = []
    for kind in ("none", "step"):
        env = gym.make("TwoLinkTracking-v0", horizon=0.3,
                       disturbance={"kind": kind, "magnitude": [20.0, 20.0], "t_on": 0.1})
        env.reset(seed=0)
        for _ in range(300):
            *_, info = env.step(a)
        finals.append(info["q"])
        if kind == "step":
            np.testing.assert_allclose(info["disturbance"], [20.0, 20.0])
    assert np.abs(finals[0] - finals[1]).max() > 1e-3


@pytest.mark.parametrize("kw,match", [
    (dict(kind="step", t_on=2.0, t_off=1.0), "t_off"),
    (dict(kind="random", n_components=0), "n_components"),
    (dict(kind="random", max_frequency=0.0), "max_frequency"),
])
def test_disturbance_config_errors(kw, match):
    with pytest.raises(ConfigError, match=match):
        DisturbanceConfig(**kw)


def test_noise_config():
    assert not NoiseConfig().enabled and NoiseConfig(sigma_dq=(0.0, 0.1)).enabled
    with pytest.raises(ConfigError, match="sigma_dq"):
        NoiseConfig(sigma_dq=(-1.0, 0.0))
