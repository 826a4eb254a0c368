"""TwoLinkTracking-v0, the single env: checkers, determinism, API conventions, failure handling."""
import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import smc_gym  # noqa: F401  (registers the env)
from smc_gym.envs import OBS_DQ, OBS_DQD, OBS_E, OBS_EDOT, OBS_Q, OBS_QD, TwoLinkTrackingEnv

INF_BOUNDS = "observation space m.* value is -?inf"  # the one warning the issue allows


def short_env(**kw):
    return gym.make("TwoLinkTracking-v0", horizon=kw.pop("horizon", 0.2), **kw)


def rollout(env, seed, n, actions=None):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(0)
    for _ in range(n):
        a = rng.uniform(-0.05, 0.05, 2).astype(np.float32) if actions is None else actions
        obs, r, term, trunc, info = env.step(a)
        out.append(np.concatenate([obs, [r], info["tracking_error"], info["torque"]]))
        if term or trunc:
            break
    return np.concatenate(out)


@pytest.mark.parametrize("scenario", ["case1", "case2", "light-arm", "mismatch"])
def test_gymnasium_and_sb3_checkers_pass_with_warnings_as_errors(scenario):
    env = gym.make("TwoLinkTracking-v0", scenario=scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=f".*{INF_BOUNDS}")
        gym_check_env(env.unwrapped, skip_render_check=False)
        sb3_check_env(env.unwrapped, warn=True)


def test_make_with_module_prefix_and_overrides():
    env = gym.make("smc_gym:TwoLinkTracking-v0", scenario="case1", horizon=2.0, disturbance="none")
    u = env.unwrapped
    assert isinstance(u, TwoLinkTrackingEnv)
    assert u.max_steps == 2000 and u.scenario.disturbance.kind == "none"
    assert u.nominal_arm is u.arm


def test_default_is_case1_with_paper_facts():
    env = gym.make("TwoLinkTracking-v0")
    u = env.unwrapped
    assert u.scenario.name == "case1" and u.dt == 1e-3 and u.max_steps == 10_000
    np.testing.assert_allclose(u.arm.params.as_array(), [7.0, 5.96, 1.2, 2.0, 1.2])
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[OBS_Q], [0.2, 0.8])
    np.testing.assert_array_equal(obs[OBS_DQ], [0.0, 0.0])
    np.testing.assert_allclose(obs[OBS_QD], [0.0, 1.0], atol=1e-15)  # [sin 0, cos 0]
    np.testing.assert_allclose(obs[OBS_DQD], [3.0, 0.0], atol=1e-15)  # [3 cos 0, -3 sin 0]
    np.testing.assert_allclose(obs[OBS_E], [0.2, -0.2], atol=1e-15)
    np.testing.assert_allclose(obs[OBS_EDOT], [-3.0, 0.0], atol=1e-15)


def test_truncation_after_exactly_max_steps_and_never_terminated():
    env = gym.make("TwoLinkTracking-v0", scenario="case1")
    env.reset(seed=0)
    a = np.zeros(2, np.float32)
    # gravity alone with zero torque: the arm falls but stays below the speed limit in 10 s? not
    # guaranteed, so hold it with the gravity torque of the nominal model instead
    u = env.unwrapped
    steps = 0
    while True:
        g = u.nominal_arm.gravity(np.array(u._state[:2])) / u.tau_max
        _obs, r, term, trunc, info = env.step(g.astype(np.float32) + a)
        steps += 1
        assert isinstance(r, float) and type(term) is bool and type(trunc) is bool
        assert not term
        if trunc:
            break
    assert steps == 10_000 and info["t"] == pytest.approx(10.0)


def test_same_seed_rolls_out_bit_exactly_and_reset_seed_reproduces():
    for scenario in ("case1", "case2"):
        kw = dict(scenario=scenario, disturbance="random") if scenario == "case1" else dict(scenario=scenario)
        a, b = short_env(**kw), short_env(**kw)
        ra, rb = rollout(a, 7, 150), rollout(b, 7, 150)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(rollout(a, 7, 150), ra)  # reset(seed) twice: the same episode
        assert not np.array_equal(rollout(a, 8, 150), ra)  # another seed: other noise/disturbance


def test_noise_is_on_observation_only_and_truth_is_in_info():
    env = short_env(scenario="case2")
    obs, _ = env.reset(seed=3)
    obs, _r, _term, _trunc, info = env.step(np.zeros(2, np.float32))
    meas_err = obs[OBS_E]
    true_err = info["tracking_error"]
    assert not np.allclose(meas_err, true_err, atol=1e-9)
    np.testing.assert_allclose(meas_err, true_err, atol=5e-3)  # sigma_q = 1e-3 rad
    np.testing.assert_allclose(info["q"] - obs[OBS_QD], true_err, atol=1e-15)


def test_wrong_action_shape_raises_value_error():
    env = short_env()
    env.reset(seed=0)
    for bad in (np.zeros(3, np.float32), np.zeros((1, 2), np.float32), 0.5):
        with pytest.raises(ValueError, match="action shape"):
            env.step(bad)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_terminates_with_finite_obs_and_reward(bad):
    env = short_env()
    obs0, _ = env.reset(seed=0)
    obs, r, term, _trunc, info = env.step(np.array([bad, 0.0], np.float32))
    assert term is True and info["failure"] == "non-finite action"
    assert np.all(np.isfinite(obs)) and np.isfinite(r) and r < 0
    np.testing.assert_array_equal(obs, obs0)


def test_exploding_state_terminates_without_non_finite_output():
    # the largest torque limit the value gate allows drives the arm past the speed limit in one step
    env = short_env(tau_max=[1e6, 1e6])
    env.reset(seed=0)
    obs, r, term, _, info = env.step(np.array([1.0, -1.0], np.float32))
    assert term is True and info["failure"] == "joint speed limit"
    assert np.all(np.isfinite(obs)) and np.isfinite(r)
    env = short_env()
    env.reset(seed=0)
    env.unwrapped._tau_max_pair = (1e300, 1e300)  # past the gate: the integrator overflows
    obs, r, term, _trunc, info = env.step(np.array([1.0, -1.0], np.float32))
    assert term is True and info["failure"] == "non-finite state"
    assert np.all(np.isfinite(obs)) and np.isfinite(r)


def test_reward_is_minus_weighted_error_and_torque_after_the_step():
    env = short_env()
    env.reset(seed=0)
    a = np.array([0.3, -0.2], np.float32)
    _obs, r, *_, info = env.step(a)
    e = info["tracking_error"]
    expected = -(10.0 * (e @ e) + 0.01 * float(a.astype(np.float64) @ a.astype(np.float64)))
    assert r == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(info["torque"], a.astype(np.float64) * 1000.0)


def test_saturation_flag_and_clipping():
    env = short_env()
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([2.0, 0.0], np.float32))
    assert info["saturated"] is True
    np.testing.assert_allclose(info["torque"], [1000.0, 0.0])
    _, _, _, _, info = env.step(np.array([0.5, 0.0], np.float32))
    assert info["saturated"] is False


def test_reset_options_set_initial_state():
    env = short_env()
    obs, _info = env.reset(seed=0, options={"q0": [0.5, -0.3], "dq0": [0.1, 0.2]})
    np.testing.assert_array_equal(obs[OBS_Q], [0.5, -0.3])
    np.testing.assert_array_equal(obs[OBS_DQ], [0.1, 0.2])
    with pytest.raises(ValueError, match="q0"):
        env.reset(options={"q0": [1.0]})
    with pytest.raises(ValueError, match="unknown key"):
        env.reset(options={"qq": [1.0, 2.0]})


def test_pickle_and_deepcopy_round_trip_continue_identically():
    env = short_env(scenario="case2")
    env.reset(seed=5)
    for _ in range(10):
        env.step(np.array([0.01, 0.02], np.float32))
    clones = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    a = np.array([0.02, -0.01], np.float32)
    ref = [env.step(a) for _ in range(20)]
    for c in clones:
        got = [c.step(a) for _ in range(20)]
        for (o1, r1, *_), (o2, r2, *_) in zip(ref, got, strict=False):
            np.testing.assert_array_equal(o1, o2)
            assert r1 == r2


def test_render_rgb_array_headless_and_close_twice():
    env = short_env(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) >= 3  # background, arm and target drawn
    env.step(np.array([0.5, 0.5], np.float32))
    assert env.render().shape == frame.shape
    env.close()
    env.close()
    with pytest.raises(ValueError, match="render_mode"):
        TwoLinkTrackingEnv(render_mode="human")


def test_mismatch_scenario_hands_controllers_a_different_model():
    env = gym.make("TwoLinkTracking-v0", scenario="mismatch")
    u = env.unwrapped
    np.testing.assert_allclose(u.nominal_arm.params.as_array(), 0.8 * u.arm.params.as_array())
    assert u.nominal_arm != u.arm


def test_paper_disturbance_is_evaluated_at_stage_times():
    # with the disturbance at the stage times, RK4 converges at 4th order against a fine reference
    def final_q(dt):
        env = gym.make("TwoLinkTracking-v0", dt=dt, horizon=0.2, tau_max=[50.0, 50.0])
        env.reset(seed=0)
        for _ in range(env.unwrapped.max_steps):
            _, _, _, _, info = env.step(np.array([0.2, 0.1], np.float32))
        return info["q"]

    ref = final_q(1e-4 / 4)
    e1, e2 = np.abs(final_q(2e-3) - ref).max(), np.abs(final_q(1e-3) - ref).max()
    assert 10.0 < e1 / e2 < 22.0, (e1, e2)


# --- the reference preview (off by default) ---------------------------------------------------------
def _preview_rollout(steps=40, **kw):
    env = gym.make("TwoLinkTracking-v0", horizon=0.2, **kw)
    obs = [env.reset(seed=5)[0]]
    rng = np.random.default_rng(1)
    for _ in range(steps):
        obs.append(env.step(rng.uniform(-0.05, 0.05, 2).astype(np.float32))[0])
    return env, np.array(obs)


@pytest.mark.parametrize("reference", [None, {"kind": "multisine", "seed": 11}, {"kind": "circle"}])
def test_preview_carries_the_next_k_reference_samples_exactly(reference):
    kw = {} if reference is None else {"reference": reference}
    K = 7
    env, obs = _preview_rollout(preview=K, scenario="case2", **kw)
    assert env.observation_space.shape == (14 + 2 * K,) and obs.shape[1] == 14 + 2 * K
    assert all(env.observation_space.contains(o) for o in obs)
    for n in range(len(obs) - K):
        for j in range(1, K + 1):  # the preview's j-th sample is what the observation shows j steps later
            np.testing.assert_array_equal(obs[n, 14 + 2 * (j - 1):16 + 2 * (j - 1)], obs[n + j, OBS_QD])
    dt = env.unwrapped.dt
    ref = env.unwrapped.reference
    np.testing.assert_array_equal(obs[0, 14:16], ref.scalar(dt)[:2])


def test_preview_env_passes_the_checkers():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", INF_BOUNDS)
        gym_check_env(TwoLinkTrackingEnv(preview=3, horizon=0.05), skip_render_check=True)
        sb3_check_env(TwoLinkTrackingEnv(preview=3, horizon=0.05), warn=False)


def test_default_observation_is_unchanged_by_the_preview_option():
    env0, default = _preview_rollout(scenario="case2")
    _, with_k = _preview_rollout(scenario="case2", preview=3)
    assert env0.observation_space.shape == (14,) and default.shape[1] == 14
    assert default.tobytes() == with_k[:, :14].copy().tobytes()  # same noise, same state, byte for byte
    _, zero = _preview_rollout(scenario="case2", preview=0)
    assert zero.tobytes() == default.tobytes()


@pytest.mark.parametrize("bad", [-1, 1001, 2.0, True, "3"])
def test_preview_rejects_bad_lengths(bad):
    with pytest.raises(ValueError, match="preview="):
        TwoLinkTrackingEnv(preview=bad)
