"""Env edges: reset options for one reset only, action dtypes, Gymnasium's order of calls."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import smc_gym  # noqa: F401
from smc_gym.envs import OBS_DQ, OBS_Q, TwoLinkTrackingEnv, TwoLinkTrackingVectorEnv

ID = "TwoLinkTracking-v0"


def test_reset_options_apply_to_one_reset_only_in_both_envs():
    single = TwoLinkTrackingEnv(horizon=0.01)
    venv = TwoLinkTrackingVectorEnv(2, horizon=0.01)
    for env, pick in ((single, lambda o: o), (venv, lambda o: o[1])):
        obs, _ = env.reset(seed=0, options={"q0": [0.5, 0.5], "dq0": [1.0, -1.0]})
        assert pick(obs)[OBS_DQ].tolist() == [1.0, -1.0]
        obs, _ = env.reset(options={"q0": [0.3, 0.4]})  # dq0 back to the scenario's [0, 0]
        assert pick(obs)[OBS_Q].tolist() == [0.3, 0.4] and pick(obs)[OBS_DQ].tolist() == [0.0, 0.0]
        obs, _ = env.reset()
        assert pick(obs)[OBS_Q].tolist() == [0.2, 0.8]


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64, bool, np.int8, np.int64, np.uint8])
def test_every_real_or_integer_action_dtype_and_both_envs_agree(dtype):
    a = np.array([[1, 0], [0, 1]]).astype(dtype)
    venv = TwoLinkTrackingVectorEnv(2, horizon=0.01)
    venv.reset(seed=0)
    obs_v, r_v, *_ = venv.step(a)
    for i in range(2):
        env = TwoLinkTrackingEnv(horizon=0.01)
        env.reset(seed=i)
        obs, r, *_ = env.step(a[i])
        np.testing.assert_allclose(obs_v[i], obs, rtol=0, atol=1e-12)
        assert r_v[i] == pytest.approx(r, abs=1e-12)
    from smc_gym.envs import vector

    # the action reaches the compiled step as float64 only: no compilation per dtype
    assert {str(sig[4].dtype) for sig in vector._step_rows.signatures} == {"float64"}


@pytest.mark.parametrize("bad", [np.array([1 + 1j, 0]), np.array(["a", "b"])])
def test_complex_or_text_actions_are_refused_by_both(bad):
    env, venv = TwoLinkTrackingEnv(horizon=0.01), TwoLinkTrackingVectorEnv(1, horizon=0.01)
    env.reset(seed=0)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="action dtype"):
        env.step(bad)
    with pytest.raises(ValueError, match="action dtype"):
        venv.step(bad[None])


def test_step_before_reset_is_an_error_in_both_envs():
    for env, a in ((TwoLinkTrackingEnv(disturbance="random"), np.zeros(2)),
                   (TwoLinkTrackingVectorEnv(2, disturbance="random"), np.zeros((2, 2)))):
        with pytest.raises(ResetNeeded, match="reset"):
            env.step(a)
    with pytest.raises(ResetNeeded):
        gym.make(ID).step(np.zeros(2, np.float32))


@pytest.mark.parametrize("end", ["truncated", "terminated"])
def test_single_env_refuses_steps_after_the_episode_ended(end):
    env = TwoLinkTrackingEnv(horizon=0.002)
    env.reset(seed=0)
    if end == "truncated":
        env.step(np.zeros(2))
        *_, term, trunc, _ = env.step(np.zeros(2))
        assert trunc and not term
    else:
        *_, term, _, _ = env.step(np.array([np.nan, 0.0]))
        assert term
    for a in (np.zeros(2), np.array([np.nan, 0.0])):  # never a reward (let alone a positive one)
        with pytest.raises(ResetNeeded, match="ended"):
            env.step(a)
    env.reset()
    env.step(np.zeros(2))  # a reset makes it usable again


def test_vector_env_keeps_autoreset_after_an_episode_ends():
    venv = TwoLinkTrackingVectorEnv(2, horizon=0.002)
    venv.reset(seed=0)
    venv.step(np.zeros((2, 2)))
    *_, trunc, _ = venv.step(np.zeros((2, 2)))
    assert trunc.all()
    obs, r, term, trunc, info = venv.step(np.full((2, 2), np.nan))  # the reset step: action ignored
    assert (r == 0).all() and not term.any() and not trunc.any()
    assert obs[:, OBS_Q].tolist() == [[0.2, 0.8], [0.2, 0.8]] and info["_q"].all()
    assert "tracking_error" not in info  # every row reset: only the reset's keys, as SyncVectorEnv


_NOT_NUMBERS = [{"q0": [True, 0.5]}, {"q0": np.array([True, False])}, {"disturbance_scale": True},
                {"delay_steps": np.bool_(True)}, {"q0": "0.5"}, {"q0": ["0.2", "0.8"]}, {"disturbance_scale": "2"},
                {"q0": np.array([0.2 + 1e-9j, 0.8])}, {"friction_scale": 1 + 0j}, {"p": [1, 2, 3, 4, "5"]},
                {"q0": np.array([0.2, 0.8], dtype=object).astype(str)}]


@pytest.mark.parametrize("options", _NOT_NUMBERS, ids=lambda o: f"{next(iter(o))}={next(iter(o.values()))!r}")
def test_reset_options_refuse_bools_strings_and_complex_in_both_envs(options):
    """Before: np.asarray(..., float64) took True as 1.0, "0.5" as 0.5 and dropped an imaginary part."""
    from smc_gym.config_io import ConfigError

    key = next(iter(options))
    for env in (TwoLinkTrackingEnv(horizon=0.01), TwoLinkTrackingVectorEnv(2, horizon=0.01)):
        with pytest.raises(ConfigError, match=rf"^reset option {key}=.*: expected real numbers") as exc:
            env.reset(seed=0, options=options)
        assert "\n" not in str(exc.value)


def test_reset_options_take_python_and_numpy_integers_and_floats():
    for env in (TwoLinkTrackingEnv(horizon=0.01), TwoLinkTrackingVectorEnv(2, horizon=0.01)):
        _, info = env.reset(seed=0, options={"q0": [0, np.float32(0.5)], "delay_steps": np.int32(3),
                                             "disturbance_scale": np.uint8(2)})
        assert np.asarray(info["delay_steps"]).tolist() in (3, [3, 3])


def test_num_envs_is_bounded_by_the_env_memory_per_row():
    from smc_gym.envs import vector
    from smc_gym.scenarios import load_scenario

    quiet, noisy = load_scenario("case1"), load_scenario("case2")
    assert not quiet.noise.enabled and noisy.noise.enabled
    top = vector.max_num_envs(noisy)
    assert top == vector.MAX_ENV_BYTES // (vector.ROW_BYTES + vector.NOISE_ROW_BYTES) == 124_491
    assert vector.max_num_envs(quiet) == vector.MAX_ENV_BYTES // vector.ROW_BYTES > 1_000_000
    with pytest.raises(ValueError, match=r"^num_envs=124492: at most 124,491 for this scenario"):
        gym.make_vec(ID, num_envs=top + 1, vectorization_mode="vector_entry_point", scenario="case2")


def test_step_and_reset_after_close_raise_in_both_envs():
    """Before: the vector env kept stepping after close()."""
    from gymnasium.error import ClosedEnvironmentError

    for env, a in ((gym.make(ID, horizon=0.01), np.zeros(2, np.float32)),
                   (gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", horizon=0.01), np.zeros((2, 2)))):
        env.reset(seed=0)
        env.step(a)
        env.close()
        env.close()  # twice is fine
        with pytest.raises(ClosedEnvironmentError, match="was closed: step"):
            env.step(a)
        with pytest.raises(ClosedEnvironmentError, match="was closed"):
            env.reset(seed=0)
