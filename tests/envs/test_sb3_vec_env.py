"""TrackingVecEnv (SB3 VecEnv over the native vector env) against SB3's DummyVecEnv of single envs."""
import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

import smc_gym  # noqa: F401
from smc_gym.envs.sb3_vec_env import TrackingVecEnv, make_sb3_vec_env

N, SEED = 5, 7


def _dummy(n, scenario, max_episode_steps=None, **overrides):
    kw = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    return DummyVecEnv([lambda: gym.make("TwoLinkTracking-v0", scenario=scenario, **kw, **overrides)
                        for _ in range(n)])


def _actions(rng, k):
    """Small random torques; row 0 full torque (hits the speed limit: terminated early), row 1 a NaN
    now and then (a non-finite action: terminated without advancing)."""
    a = rng.uniform(-0.3, 0.3, (N, 2)).astype(np.float32)
    a[0] = rng.choice([-1.0, 1.0], 2) * 5.0
    if k % 37 == 11:
        a[1, 0] = np.nan
    return a


def _assert_info_equal(mine: dict, ref: dict, where: str):
    assert set(mine) == set(ref), where
    for key, value in ref.items():
        if isinstance(value, dict):
            _assert_info_equal(mine[key], value, f"{where} {key}")
        elif isinstance(value, np.ndarray):
            np.testing.assert_allclose(mine[key], value, rtol=0, atol=1e-12, err_msg=f"{where} {key}")
        elif isinstance(value, float):
            assert mine[key] == pytest.approx(value, rel=0, abs=1e-12), (where, key)
        else:
            assert mine[key] == value and type(mine[key]) is type(value), (where, key, mine[key], value)


@pytest.mark.parametrize("scenario,overrides,limit", [
    ("case1", {"horizon": 0.05}, None),           # 50 steps an episode: truncations at the horizon
    ("randomized", {"horizon": 0.05}, None),      # per-row plants, friction, noise, disturbance draws
    ("case2", {"horizon": 0.08}, 30),             # TimeLimit (max_episode_steps) cuts before the horizon
])
def test_step_by_step_equal_to_dummy_vec_env_across_episode_ends(scenario, overrides, limit):
    kw = {} if limit is None else {"max_episode_steps": limit}
    mine = make_sb3_vec_env(scenario, N, SEED, **kw, **overrides)
    ref = _dummy(N, scenario, limit, **overrides)
    ref.seed(SEED)
    np.testing.assert_allclose(mine.reset(), ref.reset(), rtol=0, atol=1e-12)
    for i in range(N):
        _assert_info_equal(mine.reset_infos[i], ref.reset_infos[i], f"reset row {i}")
    rng = np.random.default_rng(3)
    ends = {"terminated": 0, "truncated": 0}
    for k in range(160):
        a = _actions(rng, k)
        obs, rew, done, infos = mine.step(a)
        obs_r, rew_r, done_r, infos_r = ref.step(a)
        assert obs.shape == obs_r.shape and obs.dtype == obs_r.dtype
        np.testing.assert_allclose(obs, obs_r, rtol=0, atol=1e-12, err_msg=f"step {k}")
        assert rew.dtype == rew_r.dtype == np.float32
        # float32 rewards of float64 values equal to 1e-12: equal, or one float32 rounding apart
        np.testing.assert_allclose(rew, rew_r, rtol=2 ** -23, atol=0, err_msg=f"step {k}")
        np.testing.assert_array_equal(done, done_r)
        for i in range(N):
            where = f"step {k} row {i}"
            if done_r[i]:
                np.testing.assert_allclose(infos[i].pop("terminal_observation"),
                                           infos_r[i].pop("terminal_observation"), rtol=0, atol=1e-12)
                _assert_info_equal(mine.reset_infos[i], ref.reset_infos[i], where + " reset")
                ends["truncated" if infos_r[i]["TimeLimit.truncated"] else "terminated"] += 1
            _assert_info_equal(infos[i], infos_r[i], where)
    assert ends["terminated"] >= 4 and ends["truncated"] >= 4, ends  # both kinds of episode end were crossed


def test_seed_rule_and_options_are_dummy_vec_env_s():
    mine, ref = TrackingVecEnv(3, "randomized"), _dummy(3, "randomized")
    assert mine.seed(11) == ref.seed(11) == [11, 12, 13]
    np.testing.assert_allclose(mine.reset(), ref.reset(), rtol=0, atol=1e-12)
    q0 = [{"q0": np.array([0.1 * i, -0.2])} for i in range(3)]
    mine.set_options(q0)
    ref.set_options(q0)
    np.testing.assert_allclose(mine.reset(), ref.reset(), rtol=0, atol=1e-12)  # the generators went on
    np.testing.assert_allclose(mine.get_attr("plant"), [e.unwrapped.arm.params.as_array() for e in ref.envs],
                               rtol=1e-15)
    mine.set_options({"q0": [0.3, 0.3]})
    ref.set_options({"q0": [0.3, 0.3]})
    np.testing.assert_allclose(mine.reset(), ref.reset(), rtol=0, atol=1e-12)
    mine.set_options([{"q0": [0.0, 0.0]}, {}, {}])
    with pytest.raises(ValueError, match="same keys"):
        mine.reset()


def test_attributes_methods_render_and_wrappers():
    venv = make_sb3_vec_env("case1", 2, 0, monitor=True, render_mode="rgb_array", horizon=0.01)
    assert isinstance(venv, VecMonitor)
    base = venv.unwrapped
    assert base.get_attr("dt") == [0.001, 0.001] and base.get_attr("max_steps", indices=[1]) == [10]
    assert base.env_is_wrapped(gym.Wrapper) == [False, False]
    venv.reset()
    frames = base.get_images()
    assert len(frames) == 2 and frames[0].ndim == 3 and frames[0].dtype == np.uint8
    assert venv.render().ndim == 3
    with pytest.raises(ValueError, match="all rows"):
        base.set_attr("dt", 0.002, indices=[0])
    episodes = []
    for _ in range(25):
        *_, infos = venv.step(np.zeros((2, 2), np.float32))
        episodes += [info["episode"] for info in infos if "episode" in info]
    assert len(episodes) == 4 and all(e["l"] == 10 for e in episodes)  # VecMonitor's episode infos


def test_ppo_trains_on_it_under_vec_normalize():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_sb3_vec_env("case1", 4, 0, monitor=True, horizon=0.01))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    assert model.num_timesteps == 128
    assert len(model.ep_info_buffer) >= 4 and all(e["l"] == 10 for e in model.ep_info_buffer)
