"""Domain randomization: distributions, what each draw changes, reports, and single env seed s equal
to vector row seed s."""
import math

import numpy as np
import pytest

import smc_gym  # noqa: F401
from smc_gym.dynamics import PRESETS
from smc_gym.envs import TwoLinkTrackingEnv, TwoLinkTrackingVectorEnv
from smc_gym.scenarios import Distribution, load_scenario

HEAVY = PRESETS["heavy"].as_array()


def test_distributions_stay_in_bounds_and_have_their_shape():
    rng = np.random.default_rng(0)
    u = np.array([Distribution("uniform", 0.5, 2.0).sample(rng) for _ in range(4000)])
    lu = np.array([Distribution("loguniform", 0.5, 2.0).sample(rng) for _ in range(4000)])
    tn = np.array([Distribution("normal", 0.0, 3.0, mean=1.0, std=0.5).sample(rng) for _ in range(4000)])
    for x, lo, hi in ((u, 0.5, 2.0), (lu, 0.5, 2.0), (tn, 0.0, 3.0)):
        assert lo <= x.min() and x.max() <= hi
    assert abs(u.mean() - 1.25) < 0.03  # uniform: the midpoint
    assert abs(np.log(lu).mean()) < 0.03 and abs(np.median(lu) - 1.0) < 0.05  # log-uniform: symmetric in log
    # N(1, 0.5) truncated to [0, 3], i.e. to [-2, 4] sigma: mean 1 + 0.5 (phi(-2) - phi(4)) / Z
    phi = lambda z: np.exp(-z * z / 2) / np.sqrt(2 * np.pi)  # noqa: E731
    z = 0.5 * (math.erf(4 / np.sqrt(2)) - math.erf(-2 / np.sqrt(2)))
    mean = 1.0 + 0.5 * (phi(-2.0) - phi(4.0)) / z
    std = 0.5 * np.sqrt(1 + (-2.0 * phi(-2.0) - 4.0 * phi(4.0)) / z - ((phi(-2.0) - phi(4.0)) / z) ** 2)
    assert abs(tn.mean() - mean) < 4 * std / np.sqrt(len(tn)) and abs(tn.std() - std) < 0.02
    narrow = np.array([Distribution("normal", 0.9, 1.0, mean=1.0, std=1.0).sample(rng) for _ in range(500)])
    assert 0.9 <= narrow.min() and narrow.max() <= 1.0  # truncation holds when it bites


def test_randomized_scenario_reports_its_draws_and_applies_them():
    env = TwoLinkTrackingEnv(scenario="randomized", horizon=0.01)
    draws = []
    for seed in range(3):
        _, info = env.reset(seed=seed)
        r = info["randomized"]
        assert set(r) == {"plant", "disturbance_amplitude", "disturbance_frequency", "noise", "friction", "p"}
        assert 0.5 <= r["plant"] <= 2.0 and 0.0 <= r["disturbance_amplitude"] <= 2.0
        np.testing.assert_allclose(r["p"], r["plant"] * HEAVY, rtol=1e-15)
        np.testing.assert_array_equal(env.unwrapped.arm.params.as_array(), r["p"])
        assert env.unwrapped.nominal_arm.params.as_array().tolist() == HEAVY.tolist()  # the model stays
        assert env.unwrapped._fr[:4] == pytest.approx(tuple(r["friction"] * np.array([0.5, 0.5, 1.0, 1.0])))
        np.testing.assert_allclose(env.unwrapped._noise_scale, r["noise"] * np.array([1e-3, 1e-3, 1e-2, 1e-2]))
        *_, step_info = env.step(np.zeros(2))
        t = step_info["t"]  # tau_d -> s_A tau_d(s_f t) of case1's 1 + 2 sin(2 pi t)
        expected = r["disturbance_amplitude"] * (1 + 2 * np.sin(2 * np.pi * r["disturbance_frequency"] * t))
        np.testing.assert_allclose(step_info["disturbance"], [expected, expected], rtol=1e-12)
        draws.append(r["plant"])
    assert len(set(draws)) == 3
    _, again = env.reset(seed=1)
    assert again["randomized"]["plant"] == draws[1]  # seeded


def test_per_parameter_plant_and_delay_draws():
    rnd = {"plant": {"dist": "uniform", "low": 0.8, "high": 1.25, "per_parameter": True},
           "delay_steps": {"dist": "uniform", "low": 0.0, "high": 4.0}}
    env = TwoLinkTrackingEnv(horizon=0.01, randomize=rnd)
    delays = set()
    for seed in range(12):
        _, info = env.reset(seed=seed)
        r = info["randomized"]
        assert r["plant"].shape == (5,) and len(set(r["plant"].tolist())) == 5
        np.testing.assert_allclose(r["p"], r["plant"] * HEAVY, rtol=1e-15)
        assert isinstance(r["delay_steps"], int) and 0 <= r["delay_steps"] <= 4
        delays.add(r["delay_steps"])
    assert len(delays) >= 3


@pytest.mark.parametrize("kw", [{"scenario": "randomized"},
                                {"randomize": {"delay_steps": {"dist": "uniform", "low": 0.0, "high": 3.0},
                                               "plant": {"dist": "normal", "low": 0.5, "high": 2.0, "mean": 1.0,
                                                         "std": 0.3, "per_parameter": True}}}])
def test_single_env_with_seed_s_equals_vector_row_with_seed_s(kw):
    n, horizon = 3, 0.01
    venv = TwoLinkTrackingVectorEnv(n, horizon=horizon, **kw)
    envs = [TwoLinkTrackingEnv(horizon=horizon, **kw) for _ in range(n)]
    obs_v, info_v = venv.reset(seed=20)
    for i, e in enumerate(envs):
        obs, info = e.reset(seed=20 + i)
        np.testing.assert_allclose(obs_v[i], obs, rtol=0, atol=1e-12)
        for key, value in info["randomized"].items():
            np.testing.assert_array_equal(info_v["randomized"][key][i], value)
    np.testing.assert_array_equal(venv.plants, [e.arm.params.as_array() for e in envs])
    done = np.zeros(n, bool)
    rng = np.random.default_rng(0)
    for _ in range(35):  # three episodes: two autoresets with fresh draws
        a = rng.uniform(-0.2, 0.2, (n, 2))
        obs_v, r_v, term_v, trunc_v, info_v = venv.step(a)
        for i, e in enumerate(envs):
            if done[i]:
                obs, info = e.reset()
                assert info_v["_randomized"][i]
                for key, value in info["randomized"].items():
                    np.testing.assert_array_equal(info_v["randomized"][key][i], value)
            else:
                obs, r, *_ = e.step(a[i])
                assert r_v[i] == pytest.approx(r, abs=1e-12)
            np.testing.assert_allclose(obs_v[i], obs, rtol=0, atol=1e-12)
        done = term_v | trunc_v


def test_sb3_vec_envs_train_with_domain_randomization():
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("TwoLinkTracking-v0", n_envs=2, seed=5, env_kwargs={"scenario": "randomized", "horizon": 0.01})
    venv.reset()
    first = [venv.reset_infos[i]["randomized"]["plant"] for i in range(2)]
    assert first[0] != first[1]
    for _ in range(12):  # through SB3's own autoreset
        venv.step(np.zeros((2, 2), np.float32))
    assert [venv.reset_infos[i]["randomized"]["plant"] for i in range(2)] != first


def test_randomized_scenario_extends_case1():
    s, c1 = load_scenario("randomized"), load_scenario("case1")
    assert (s.arm, s.reference, s.disturbance, s.q0) == (c1.arm, c1.reference, c1.disturbance, c1.q0)
    assert s.randomize.plant.dist == "loguniform" and (s.randomize.plant.low, s.randomize.plant.high) == (0.5, 2.0)
    assert s.randomize.enabled and not c1.randomize.enabled
