"""Realistic effects (friction, actuator delay, torque rate limit, encoder quantization): physics,
exact actuator semantics, and the single env equal to vector rows to 1e-12."""
import gymnasium as gym
import numpy as np
import pytest

import smc_gym  # noqa: F401
from smc_gym.envs import OBS_Q, TwoLinkTrackingEnv
from smc_gym.scenarios import load_scenario

FRICTION = {"viscous": [0.5, 0.3], "coulomb": [1.0, 0.6]}  # [N m s/rad], [N m]
#: RK4's energy error per step of the free heavy arm (dt = 1 ms): measured at most 3.2e-14 J per
#: step and 2.9e-12 J over 5 s from E0 = 29.1 J; the bound leaves a margin of 30
RK4_RISE = 1e-12


def free_energy(n, **kw):
    """Mechanical energy [J] along n unforced steps (tau = 0, no disturbance), from q0 = [0.2, 0.8]
    rad, dq0 = [2, -3] rad/s."""
    env = TwoLinkTrackingEnv(disturbance="none", horizon=n * 1e-3, dq0=[2.0, -3.0], **kw)
    env.reset(seed=0)
    arm = env.arm
    energy = [float(arm.energy(np.array([0.2, 0.8]), np.array([2.0, -3.0])))]
    for _ in range(n):
        *_, info = env.step(np.zeros(2))
        energy.append(float(arm.energy(info["q"], info["dq"])))
    return np.array(energy)


def test_without_friction_energy_is_conserved_to_the_integrators_drift():
    e = free_energy(3000)
    assert np.abs(e - e[0]).max() < 1e-10 and np.diff(e).max() < RK4_RISE


@pytest.mark.parametrize("friction", [FRICTION, {"coulomb": [1.0, 1.0]}, {"viscous": [0.5, 0.5]}])
def test_with_friction_energy_never_rises_and_does_fall(friction):
    e = free_energy(3000, friction=friction)
    assert np.diff(e).max() <= RK4_RISE
    assert e[-1] < e[0] - 5.0  # J, of 29.1


def test_friction_torque_is_b_dq_plus_regularized_coulomb():
    from smc_gym.dynamics import friction_torque

    fr = (0.5, 0.3, 1.0, 0.6, 1.0 / 0.01)
    f1, f2 = friction_torque(fr, 2.0, -1e-3)
    assert f1 == pytest.approx(0.5 * 2.0 + 1.0 * np.tanh(200.0), rel=1e-15)
    assert f2 == pytest.approx(0.3 * -1e-3 + 0.6 * np.tanh(-0.1), rel=1e-15)


@pytest.mark.parametrize("k", [1, 3])
def test_delay_shifts_the_applied_torque_exactly(k):
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.5, 0.5, (20, 2))
    delayed = TwoLinkTrackingEnv(horizon=0.05, delay_steps=k)
    plain = TwoLinkTrackingEnv(horizon=0.05)
    delayed.reset(seed=0)
    plain.reset(seed=0)
    for t, a in enumerate(actions):
        obs_d, r_d, *_, info = delayed.step(a)
        shifted = actions[t - k] if t >= k else np.zeros(2)  # what a delay of k means
        np.testing.assert_array_equal(info["torque"], shifted * 1000.0)
        obs_p, r_p, *_, _ = plain.step(shifted)
        np.testing.assert_array_equal(obs_d, obs_p)  # the plant sees only the applied torque
        assert r_d - r_p == pytest.approx(-0.01 * (a @ a - shifted @ shifted), abs=1e-12)  # reward: command


def test_rate_limit_bounds_each_torque_change():
    env = TwoLinkTrackingEnv(horizon=0.05, torque_rate_limit=[2e4, 5e3])  # N m/s: 20, 5 N m per step
    env.reset(seed=0)
    prev = np.zeros(2)
    for t in range(10):
        *_, info = env.step(np.array([0.1, -0.1]) if t < 8 else np.zeros(2))  # command 100, -100 N m
        step = info["torque"] - prev
        assert np.all(np.abs(step) <= [20.0 + 1e-9, 5.0 + 1e-9])
        prev = info["torque"]
        if t == 4:
            np.testing.assert_allclose(info["torque"], [100.0, -25.0])  # joint 1 arrived, joint 2 slewing
    np.testing.assert_allclose(prev, [60.0, -30.0])  # 2 steps back toward 0: 100 - 2 x 20, -40 + 2 x 5


def test_encoder_quantizes_the_observed_angles_only():
    r = 2 * np.pi / 4096  # a 12-bit encoder [rad per count]
    env = TwoLinkTrackingEnv(horizon=0.05, encoder_resolution=[r, 0.0])
    env.reset(seed=0)
    for _ in range(20):
        obs, _, _, _, info = env.step(np.array([0.3, 0.1]))
        counts = obs[OBS_Q][0] / r
        assert abs(counts - round(counts)) < 1e-9 and abs(obs[0] - info["q"][0]) <= r / 2 + 1e-15
        assert obs[1] == info["q"][1]  # joint 2: resolution 0, not quantized


EFFECTS = [
    {"friction": FRICTION},
    {"delay_steps": 3, "torque_rate_limit": [3e4, 3e4]},
    {"encoder_resolution": [1e-3, 2e-3], "scenario": "case2"},
    {"friction": FRICTION, "delay_steps": 2, "encoder_resolution": [1e-3, 1e-3], "substeps": 2,
     "disturbance": "random"},
]


@pytest.mark.slow
@pytest.mark.parametrize("kw", EFFECTS)
def test_effects_single_env_equals_vector_rows_through_autoreset(kw):
    n, horizon = 3, 0.02
    venv = gym.make_vec("TwoLinkTracking-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        horizon=horizon, **kw)
    envs = [gym.make("TwoLinkTracking-v0", horizon=horizon, **kw) for _ in range(n)]
    obs_v, _ = venv.reset(seed=4)
    obs = [e.reset(seed=4 + i)[0] for i, e in enumerate(envs)]
    done = np.zeros(n, bool)
    rng = np.random.default_rng(3)
    for _ in range(45):  # crosses two autoresets
        a = rng.uniform(-0.3, 0.3, (n, 2))
        obs_v, r_v, term_v, trunc_v, info_v = venv.step(a)
        for i, e in enumerate(envs):
            if done[i]:
                obs[i], _ = e.reset()
                continue
            obs[i], r, *_, info = e.step(a[i])
            assert r_v[i] == pytest.approx(r, abs=1e-12)
            np.testing.assert_allclose(info_v["torque"][i], info["torque"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(obs_v, np.array(obs), rtol=0, atol=1e-12)
        done = term_v | trunc_v


def test_effects_are_off_by_default_and_round_trip():
    s = load_scenario("case1")
    assert not s.friction.enabled and s.delay_steps == 0 and s.torque_rate_limit is None
    assert s.encoder_resolution == (0.0, 0.0)
    t = load_scenario("case1", friction=FRICTION, delay_steps=2, torque_rate_limit=[1e3, 1e3])
    assert type(s).from_dict(t.to_dict()) == t
