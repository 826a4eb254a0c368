"""The generic checks Gymnasium runs on its own envs, written for TwoLinkTracking-v0: the env checker,
determinism, pickling, spec and JSON round trips, the standard wrappers, and the native vector env
against SyncVectorEnv and AsyncVectorEnv through an autoreset."""
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.env_match import check_environments_match

import smc_gym
from smc_gym.scenarios import load_scenario
from conftest import assert_infos_equal

ID = smc_gym.ENV_ID
INF_BOUNDS = ".*observation space m.* value is -?inf"  # the one warning: the observation is unbounded


def _has_time_limit(env) -> bool:
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            return True
        env = env.env
    return False


def test_spec_has_no_fixed_time_limit_the_scenario_horizon_ends_the_episode():
    assert gym.spec(ID).max_episode_steps is None
    for kw in ({}, {"max_episode_steps": None}, {"max_episode_steps": -1}):
        env = gym.make(ID, **kw)
        assert not _has_time_limit(env) and env.unwrapped.max_steps == load_scenario("case1").max_steps == 10_000
    assert _has_time_limit(gym.make(ID, max_episode_steps=5))


@pytest.mark.parametrize("limit", [None, -1])
def test_a_20_s_scenario_runs_20_s_in_both_envs(limit):
    """Before: the registered 10,000-step TimeLimit cut a 20 s scenario at 10 s, silently."""
    kw = {"horizon": 20.0, "disturbance": "none", "max_episode_steps": limit}
    env = gym.make(ID, **kw)
    env.reset(seed=0)
    a, steps = np.zeros(2, np.float32), 0
    while True:
        steps += 1
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert (steps, term, trunc, info["t"]) == (20_000, False, True, pytest.approx(20.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning: nothing cuts the horizon
        venv = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", **kw)
    venv.reset(seed=0)
    zeros = np.zeros((2, 2))
    trunc = [venv.step(zeros)[3].copy() for _ in range(20_000)]
    assert trunc[-1].all() and not np.any(trunc[:-1])


def test_max_episode_steps_only_shortens_the_same_in_both_envs():
    env = gym.make(ID, max_episode_steps=7, horizon=0.05)
    with pytest.warns(UserWarning, match="max_episode_steps=7 cuts episodes before the scenario's horizon"):
        venv = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=7, horizon=0.05)
    env.reset(seed=0)
    venv.reset(seed=0)
    single = [env.step(np.zeros(2, np.float32))[3] for _ in range(7)]
    rows = [venv.step(np.zeros((2, 2)))[3].copy() for _ in range(7)]
    assert single[-1] and not any(single[:-1])
    assert rows[-1].all() and not np.any(rows[:-1])
    for bad in (0, -2, 2.5, True, "7"):
        with pytest.raises(ValueError, match=r"max_episode_steps=.*integer >= 1, or None or -1"):
            gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=bad)


def test_env_checker_on_the_made_and_the_unwrapped_env():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=INF_BOUNDS)
        check_env(gym.make(ID, horizon=0.05, scenario="case2").unwrapped)
        check_env(gym.make(ID, horizon=0.05, disturbance="random").unwrapped)


def test_custom_horizon_and_time_limit_end_at_the_first_of_the_two():
    for kw, steps in [({"horizon": 0.02}, 20), ({"horizon": 0.05, "max_episode_steps": 7}, 7)]:
        env = gym.make(ID, **kw)
        env.reset(seed=0)
        flags = [env.step(np.zeros(2, np.float32))[2:4] for _ in range(steps)]
        assert flags[-1] == (False, True) and not any(map(any, flags[:-1]))


def _rollout(env, seed, n=30):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(1)
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-0.1, 0.1, 2).astype(np.float32))
        out.append(np.concatenate([obs, [r, term, trunc], info["q"], info["torque"]]))
    return np.concatenate(out)


@pytest.mark.parametrize("kw", [{"scenario": "case2"}, {"disturbance": "random"}])
def test_determinism_and_pickling(kw):
    a, b = gym.make(ID, horizon=0.5, **kw), gym.make(ID, horizon=0.5, **kw)
    np.testing.assert_array_equal(_rollout(a, 3), _rollout(b, 3))
    assert not np.array_equal(_rollout(a, 4), _rollout(b, 3))
    a.reset(seed=5)
    clone = pickle.loads(pickle.dumps(a))
    act = np.array([0.1, -0.2], np.float32)
    for _ in range(5):
        o1, r1, *_ = a.step(act)
        o2, r2, *_ = clone.step(act)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def test_spec_and_json_round_trips_make_matching_envs():
    env = gym.make(ID, scenario="case2", horizon=0.05)
    for spec in (env.spec, EnvSpec.from_json(env.spec.to_json()), pickle.loads(pickle.dumps(env.spec))):
        assert spec.kwargs == {"scenario": "case2", "horizon": 0.05}
        check_environments_match(env, gym.make(spec), num_steps=40, seed=3, skip_render=True)


def test_standard_single_env_wrappers():
    # TimeAwareObservation needs a time limit: the spec registers none (the scenario's horizon ends episodes)
    with pytest.raises(ValueError, match="TimeLimit"):
        gym.wrappers.TimeAwareObservation(gym.make(ID, horizon=0.01))
    env = gym.wrappers.TimeAwareObservation(gym.make(ID, horizon=0.01, max_episode_steps=10))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (15,) and obs[-1] == 0
    env = gym.wrappers.RecordEpisodeStatistics(gym.make(ID, horizon=0.01))
    env.reset(seed=0)
    for _ in range(10):
        *_, trunc, info = env.step(np.zeros(2, np.float32))
    assert trunc and info["episode"]["l"] == 10 and info["episode"]["r"] < 0
    for wrap in (gym.wrappers.ClipAction, gym.wrappers.NormalizeObservation, gym.wrappers.NormalizeReward,
                 lambda e: gym.wrappers.RescaleAction(e, -2.0, 2.0), gym.wrappers.FlattenObservation,
                 lambda e: gym.wrappers.FrameStackObservation(e, 3), gym.wrappers.DtypeObservation and
                 (lambda e: gym.wrappers.DtypeObservation(e, np.float32))):
        e = wrap(gym.make(ID, horizon=0.01))
        e.reset(seed=0)
        obs, r, *_ = e.step(e.action_space.sample())
        assert e.observation_space.contains(obs) and np.isfinite(r)


def test_standard_vector_wrappers_on_the_native_vector_env():
    from gymnasium.wrappers import vector as vw

    make = lambda: gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point", horizon=0.01)  # noqa: E731
    env = vw.RecordEpisodeStatistics(make())
    env.reset(seed=0)
    for _ in range(10):
        *_, trunc, info = env.step(np.zeros((3, 2), np.float32))
    assert trunc.all() and info["_episode"].all() and (info["episode"]["l"] == 10).all()
    for wrap in (vw.ClipAction, vw.NormalizeObservation, vw.NormalizeReward,
                 lambda e: vw.RescaleAction(e, -2.0, 2.0), vw.FlattenObservation):
        e = wrap(make())
        e.reset(seed=0)
        obs, r, *_ = e.step(e.action_space.sample())
        assert obs.shape == (3, 14) and np.isfinite(r).all()


@pytest.mark.parametrize("kw", [{"scenario": "case2"},
                                {"scenario": "randomized", "max_episode_steps": 5}])
def test_native_sync_and_async_vector_envs_agree_through_autoresets(kw):
    n = 3
    kw = {"horizon": 0.008, **kw}
    envs = [gym.make_vec(ID, num_envs=n, vectorization_mode=mode, **kw)
            for mode in ("vector_entry_point", "sync", "async")]
    try:
        resets = [e.reset(seed=11) for e in envs]
        for obs, info in resets[1:]:
            np.testing.assert_allclose(resets[0][0], obs, rtol=0, atol=1e-12)
            assert_infos_equal(resets[0][1], info, "reset info")
        rng = np.random.default_rng(0)
        n_auto = 0
        for step in range(20):
            a = rng.uniform(-0.5, 0.5, (n, 2)).astype(np.float32)
            a[step % n] = [np.nan, 0.0] if step == 4 else a[step % n]  # one row fails: staggered resets
            out = [e.step(a) for e in envs]
            for o in out[1:]:
                np.testing.assert_allclose(out[0][0], o[0], rtol=0, atol=1e-12)
                np.testing.assert_allclose(out[0][1], o[1], rtol=0, atol=1e-9)
                np.testing.assert_array_equal(out[0][2], o[2])
                np.testing.assert_array_equal(out[0][3], o[3])
                assert_infos_equal(out[0][4], o[4], f"step {step}")
            n_auto += int((~out[0][4].get("_tracking_error", np.zeros(n, bool))).sum())
        assert n_auto >= 4  # autoreset rows were compared
    finally:
        for e in envs:
            e.close()


def test_make_vec_kwargs_seed_and_num_envs():
    env = gym.make_vec(ID, num_envs=np.int64(2), vectorization_mode="vector_entry_point", max_episode_steps=5)
    assert env.num_envs == 2 and env.unwrapped._limit == 5  # TimeLimit steps
    env.reset(seed=42)
    assert env.unwrapped.np_random_seed == 42
    env.reset(seed=[1, 2])
    assert env.unwrapped.np_random_seed == (1, 2)
    single = gym.make(ID)
    single.reset(seed=42)
    assert single.unwrapped.np_random_seed == 42
    for bad in (0, True, 2.5, "2"):
        with pytest.raises(ValueError, match="num_envs"):
            gym.make_vec(ID, num_envs=bad, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="autoreset_mode"):
        gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode="same-step")


def test_entry_point_function_and_kernel_cache_outside_the_package():
    from pathlib import Path

    from smc_gym.envs import register_envs, vector

    register_envs()  # the `gymnasium.envs` entry point's function: registered on import
    assert ID in gym.registry
    package = Path(smc_gym.__file__).resolve().parent
    for kernel in (vector._step_rows, vector._observe_rows):
        cache_dir = Path(kernel._cache._cache_path).resolve()
        assert package not in cache_dir.parents, cache_dir


def test_vector_env_warns_when_max_episode_steps_cuts_the_horizon():
    with pytest.warns(UserWarning, match="cuts episodes before the scenario's horizon"):
        gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", horizon=20.0, max_episode_steps=10_000)
    for limit in ({}, {"max_episode_steps": None}, {"max_episode_steps": -1}):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            env = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", horizon=20.0, **limit)
        assert env.unwrapped.max_steps == 20_000 and env.unwrapped._limit > 20_000
