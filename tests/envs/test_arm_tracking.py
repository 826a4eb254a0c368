"""ArmTracking-v0 (smc_gym.envs.arm_tracking) on every arm of smc_gym.arms.ARMS: Gymnasium's checks, the
native vector env against SyncVectorEnv/AsyncVectorEnv and the single env, the dynamics against an
independent RK4 on the arm interface (and the two-link closed form), and each effect and failure rule."""
from __future__ import annotations

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import smc_gym
from smc_gym.arms.arm import ARMS, closed_form_two_link
from smc_gym.dynamics import PRESETS, _lumped, rk4_step
from smc_gym.envs.arm_tracking import ARM_ENV_ID, joint_sine, obs_slices
from conftest import assert_infos_equal

ID = ARM_ENV_ID
ARM_NAMES = list(ARMS)
INF_BOUNDS = ".*observation space m.* value is -?inf"


def _vec(n, mode="vector_entry_point", **kw):
    return gym.make_vec(ID, num_envs=n, vectorization_mode=mode, **kw)


@pytest.mark.parametrize("arm", ARM_NAMES)
def test_env_checker_on_every_arm(arm):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=INF_BOUNDS)
        check_env(gym.make(ID, arm=arm, horizon=0.05).unwrapped)
        check_env(gym.make(ID, arm=arm, horizon=0.05, noise={"sigma_q": 1e-3, "sigma_dq": 1e-2},
                           disturbance={"bias": 1.0, "amplitude": 2.0}).unwrapped)


@pytest.mark.parametrize("arm", ARM_NAMES)
def test_spaces_limits_and_the_reference_come_from_the_urdf(arm):
    env = gym.make(ID, arm=arm).unwrapped
    chain, n = ARMS[arm].chain(), env.dof
    assert env.action_space.shape == (n,) and env.observation_space.shape == (7 * n,)
    effort = np.where(np.isfinite(chain.effort), chain.effort, 1000.0)
    np.testing.assert_array_equal(env.tau_max, effort)
    c, A, w, phi = env.task.ref
    # every reference stays inside the joint range, its peak rate at most half the velocity limit
    assert np.all(c - A >= chain.lower) and np.all(c + A <= chain.upper)
    assert np.all(A * w <= 0.5 * chain.velocity + 1e-12) and np.all(A > 0)
    # the observation's reference is q_d, its derivative and second derivative (central differences)
    h = 1e-5
    qd = lambda t: c + A * np.sin(w * t + phi)  # noqa: E731
    ref = env.task.reference_at(0.3)
    np.testing.assert_allclose(ref[0], qd(0.3), atol=1e-15)
    np.testing.assert_allclose(ref[1], (qd(0.3 + h) - qd(0.3 - h)) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(ref[2], (qd(0.3 + h) - 2 * qd(0.3) + qd(0.3 - h)) / h**2, atol=1e-4)


def test_panda_torque_and_velocity_limits_are_the_urdf_values():
    env = gym.make(ID, arm="panda").unwrapped
    np.testing.assert_array_equal(env.tau_max, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_array_equal(env.task.velocity, [2.175] * 4 + [2.61] * 3)
    _, A, w, _ = joint_sine(env.task.lower, env.task.upper, env.task.velocity, speed=0.25)
    np.testing.assert_allclose(A * w, np.minimum(0.25 * env.task.velocity, A * 2.0))


@pytest.mark.parametrize("arm", ARM_NAMES)
def test_observation_layout_and_reward(arm):
    env = gym.make(ID, arm=arm, horizon=0.02)
    obs, info = env.reset(seed=0)
    n = env.unwrapped.dof
    s = obs_slices(n)
    a = (np.linspace(-0.05, 0.05, n) / env.unwrapped.tau_max).astype(np.float32)  # +-0.05 N m
    obs, r, term, trunc, info = env.step(a)
    np.testing.assert_array_equal(obs[s["q"]], info["q"])
    np.testing.assert_array_equal(obs[s["dq"]], info["dq"])
    np.testing.assert_allclose(obs[s["e"]], obs[s["q"]] - obs[s["q_d"]], atol=1e-15)
    np.testing.assert_allclose(obs[s["e_dot"]], obs[s["dq"]] - obs[s["dq_d"]], atol=1e-15)
    np.testing.assert_allclose(obs[s["q_d"]], env.unwrapped.task.reference_at(1e-3)[0], atol=1e-15)
    np.testing.assert_allclose(info["tracking_error"], obs[s["e"]], atol=1e-15)
    np.testing.assert_allclose(info["torque"], a.astype(np.float64) * env.unwrapped.tau_max, rtol=1e-15)
    e = info["tracking_error"]
    assert r == pytest.approx(-(10.0 * e @ e + 0.01 * float(a.astype(np.float64) @ a.astype(np.float64))), rel=1e-12)
    assert (term, trunc, info["failure"], info["t"]) == (False, False, None, 1e-3)


def _rk4_reference(arm, q, dq, tau, dt, dist=None, t0=0.0, fric=None, inv_v=100.0, s=1.0):
    """RK4 on the arm interface (mass_matrix, bias), independent of the env's kernel: s M ddq = tau + tau_d
    - tau_f - s (C dq + G)."""
    def f(t, q, v):
        total = tau.copy()
        if dist is not None:
            total += dist[0] + dist[1] * np.sin(2 * np.pi * dist[2] * t)
        if fric is not None:
            total -= fric[0] * v + fric[1] * np.tanh(v * inv_v)
        return np.linalg.solve(s * arm.mass_matrix(q), total - s * arm.bias(q, v))
    k1 = f(t0, q, dq)
    v2 = dq + dt / 2 * k1
    k2 = f(t0 + dt / 2, q + dt / 2 * dq, v2)
    v3 = dq + dt / 2 * k2
    k3 = f(t0 + dt / 2, q + dt / 2 * v2, v3)
    v4 = dq + dt * k3
    k4 = f(t0 + dt, q + dt * v3, v4)
    return q + dt / 6 * (dq + 2 * v2 + 2 * v3 + v4), dq + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("arm", ARM_NAMES)
@pytest.mark.parametrize("with_effects", [False, True])
def test_the_step_is_rk4_of_the_arm_with_the_disturbance_friction_and_plant_scale(arm, with_effects):
    u = 1e-3 if arm == "puma560" else 1.0  # [N m] PUMA's wrist inertia is 4e-5 kg m^2
    effects = {} if not with_effects else {
        "disturbance": {"bias": 0.5 * u, "amplitude": [1.0 * u], "frequency": 3.0},
        "friction": {"viscous": 0.3 * u, "coulomb": 0.2 * u, "velocity_eps": 0.05},
        "randomize": {"plant_scale": [0.5, 2.0]}}
    env = gym.make(ID, arm=arm, **effects).unwrapped
    env.reset(seed=3, options={"dq0": np.linspace(-1, 1, env.dof)})
    n, dt = env.dof, env.dt
    rng = np.random.default_rng(0)
    s = env._rows.plant_scale[0]
    assert (s == 1.0) == (not effects)
    dist = None if not effects else np.array([[0.5 * u] * n, [1.0 * u] * n, [3.0] * n])
    fric = None if not effects else np.array([[0.3 * u] * n, [0.2 * u] * n])
    q, dq = env._rows.q[0].copy(), env._rows.dq[0].copy()
    for k in range(5):
        a = rng.uniform(-0.3, 0.3, n) * u / env.tau_max  # +-0.3 u N m
        q, dq = _rk4_reference(env.arm, q, dq, a * env.tau_max, dt, dist, k * dt, fric, 20.0, s)
        _, _, term, _, info = env.step(a)
        assert not term
        scale = np.max(np.abs(dq)) + 1.0
        np.testing.assert_allclose(info["q"], q, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(info["dq"], dq, rtol=0, atol=1e-11 * scale)
        if dist is not None:
            want = u * (0.5 + np.sin(2 * np.pi * 3.0 * (k + 1) * dt))
            np.testing.assert_allclose(info["disturbance"], want, rtol=1e-14)


def test_the_two_link_arm_steps_as_the_two_link_closed_form_rk4():
    """ArmTracking(two-link) integrates as TwoLinkTracking-v0's case1 (RK4 at 1 ms): dynamics.rk4_step."""
    env = gym.make(ID, arm="two-link").unwrapped
    env.reset(seed=0, options={"q0": [0.2, 0.8], "dq0": [0.5, -0.3]})
    c = _lumped(PRESETS["heavy"])
    x = (0.2, 0.8, 0.5, -0.3)
    rng = np.random.default_rng(1)
    for _ in range(50):
        a = rng.uniform(-0.05, 0.05, 2)
        tau = a * 1000.0
        x = rk4_step(c, *x, tau[0], tau[1], (0.0,) * 6, 1e-3)
        _, _, _, _, info = env.step(a)
        np.testing.assert_allclose(info["q"], x[:2], rtol=0, atol=1e-12)
        np.testing.assert_allclose(info["dq"], x[2:], rtol=0, atol=1e-11)
    assert closed_form_two_link().dof == env.dof


EFFECTS = {"disturbance": {"bias": 1.0, "amplitude": 2.0}, "noise": {"sigma_q": 1e-3, "sigma_dq": 1e-2},
           "friction": {"viscous": 0.1, "coulomb": 0.1}, "delay_steps": 2, "randomize": {"plant_scale": [0.8, 1.2]}}


@pytest.mark.parametrize("arm", ["two-link", "panda"])
def test_vector_rows_equal_single_envs_with_every_effect_and_row_options(arm):
    N, steps = 3, 150  # past NOISE_BLOCK (100): the noise block is redrawn
    venv = _vec(N, arm=arm, horizon=0.1, **EFFECTS)
    n = venv.unwrapped.dof
    opts = {"plant_scale": [0.9, 1.0, 1.1], "disturbance_scale": [0.0, 1.0, 3.0], "noise_scale": 2.0,
            "friction_scale": [1.0, 0.0, 5.0], "delay_steps": [0, 1, 3], "dq0": np.full((N, n), 0.1)}
    vobs, vinfo = venv.reset(seed=7, options=opts)
    rng = np.random.default_rng(2)
    actions = rng.uniform(-0.2, 0.2, (steps, N, n))
    out = [venv.step(actions[k]) for k in range(steps)]
    for i in range(N):
        env = gym.make(ID, arm=arm, horizon=0.1, **EFFECTS)
        row = {k: (v[i] if np.ndim(v) else v) for k, v in opts.items()}
        obs, info = env.reset(seed=7 + i, options=row)
        np.testing.assert_array_equal(obs, vobs[i])
        assert info["plant_scale"] == vinfo["plant_scale"][i] == opts["plant_scale"][i]
        for k in range(steps):
            if k and (out[k - 1][2][i] or out[k - 1][3][i]):
                obs, info = env.reset()
                np.testing.assert_array_equal(out[k][0][i], obs)
                continue
            obs, r, term, trunc, info = env.step(actions[k, i])
            np.testing.assert_array_equal(out[k][0][i], obs)
            assert (out[k][1][i], out[k][2][i], out[k][3][i]) == (r, term, trunc)
            for key in ("q", "dq", "torque", "disturbance", "tracking_error"):
                np.testing.assert_array_equal(out[k][4][key][i], info[key])


@pytest.mark.parametrize("arm", ARM_NAMES)
def test_native_sync_and_async_vector_envs_agree_through_autoresets(arm):
    n_env = 3
    kw = {"arm": arm, "horizon": 0.008, "randomize": {"plant_scale": [0.5, 2.0]}}
    modes = ("vector_entry_point", "sync", "async") if arm == "panda" else ("vector_entry_point", "sync")
    envs = [_vec(n_env, mode, **kw) for mode in modes]
    n = envs[0].unwrapped.dof if hasattr(envs[0].unwrapped, "dof") else None
    try:
        resets = [e.reset(seed=11) for e in envs]
        for obs, info in resets[1:]:
            np.testing.assert_array_equal(resets[0][0], obs)
            assert_infos_equal(resets[0][1], info, "reset info")
        rng = np.random.default_rng(0)
        n_auto = 0
        for step in range(20):
            a = rng.uniform(-0.5, 0.5, (n_env, n)).astype(np.float32)
            if step == 4:
                a[step % n_env, 0] = np.nan  # one row fails: staggered resets
            out = [e.step(a) for e in envs]
            for o in out[1:]:
                np.testing.assert_array_equal(out[0][0], o[0])
                np.testing.assert_array_equal(out[0][1], o[1])
                np.testing.assert_array_equal(out[0][2], o[2])
                np.testing.assert_array_equal(out[0][3], o[3])
                assert_infos_equal(out[0][4], o[4], f"step {step}")
            n_auto += int((~out[0][4].get("_tracking_error", np.zeros(n_env, bool))).sum())
        assert n_auto >= 4
    finally:
        for e in envs:
            e.close()


def test_measurement_noise_and_its_scale():
    env = gym.make(ID, arm="ur5", horizon=1.0, noise={"sigma_q": 1e-3, "sigma_dq": [1e-2] * 6})
    s = obs_slices(6)
    env.reset(seed=0)
    dev = []
    for _ in range(300):
        obs, *_, info = env.step(np.zeros(6, np.float32))
        dev.append(np.concatenate([obs[s["q"]] - info["q"], obs[s["dq"]] - info["dq"]]))
    dev = np.array(dev)
    std = dev.std(axis=0)
    assert np.all(np.abs(std[:6] / 1e-3 - 1) < 0.15) and np.all(np.abs(std[6:] / 1e-2 - 1) < 0.15)
    env.reset(seed=0, options={"noise_scale": 0.0})
    obs, *_, info = env.step(np.zeros(6, np.float32))
    np.testing.assert_array_equal(obs[s["q"]], info["q"])


def test_actuator_delay_holds_the_commands_back():
    env = gym.make(ID, arm="panda", horizon=0.05, delay_steps=3)
    env.reset(seed=0)
    cmds = [np.full(7, 0.01 * (k + 1)) for k in range(10)]
    torques = [env.step(c)[4]["torque"] for c in cmds]
    tau_max = env.unwrapped.tau_max
    for k in range(10):
        want = np.zeros(7) if k < 3 else cmds[k - 3] * tau_max
        np.testing.assert_allclose(torques[k], want, rtol=1e-15)
    env.reset(seed=0, options={"delay_steps": 0})
    np.testing.assert_allclose(env.step(cmds[0])[4]["torque"], cmds[0] * tau_max)


def test_randomized_plant_scale_is_drawn_per_episode_and_reported():
    env = gym.make(ID, arm="panda", randomize={"plant_scale": [0.5, 2.0]})
    scales = {env.reset(seed=s)[1]["randomized"]["plant_scale"] for s in range(5)}
    assert len(scales) == 5 and all(0.5 <= v <= 2.0 for v in scales)
    _, info = env.reset(seed=0, options={"plant_scale": 1.5})
    assert info["plant_scale"] == 1.5 and env.unwrapped._rows.plant_scale[0] == 1.5


@pytest.mark.parametrize("arm", ["two-link", "panda"])
def test_failures_end_the_episode_with_the_failure_reward(arm):
    env = gym.make(ID, arm=arm, horizon=0.01)
    n = env.unwrapped.dof
    env.reset(seed=0)
    env.step(np.zeros(n))
    q = env.unwrapped._rows.q[0].copy()
    a = np.zeros(n)
    a[0] = np.nan
    _, r, term, trunc, info = env.step(a)
    assert (term, trunc, info["failure"]) == (True, False, "non-finite action")
    assert r == pytest.approx(-10.0 * n * math.pi**2 * (10 - 1 + 1))
    np.testing.assert_array_equal(info["q"], q)
    np.testing.assert_array_equal(info["torque"], np.zeros(n))
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(n))
    env.reset(seed=0, options={"dq0": np.full(n, 0.5)})
    env2 = gym.make(ID, arm=arm, horizon=0.01, max_joint_speed=0.5)
    env2.reset(seed=0, options={"dq0": np.full(n, 0.49)})
    _, r, term, _, info = env2.step(np.ones(n))
    assert term and info["failure"] == "joint speed limit" and np.max(np.abs(info["dq"])) > 0.5
    assert r == pytest.approx(-10.0 * n * math.pi**2 * (10 - 1 + 1))


def test_truncation_at_the_horizon_and_pickling():
    env = gym.make(ID, arm="ur5", horizon=0.005)
    env.reset(seed=0)
    flags = [env.step(np.zeros(6))[2:4] for _ in range(5)]
    assert flags[-1] == (False, True) and not any(map(any, flags[:-1]))
    env.reset(seed=1)
    clone = pickle.loads(pickle.dumps(env))
    a = np.full(6, 0.1)
    np.testing.assert_array_equal(env.step(a)[0], clone.step(a)[0])


@pytest.mark.parametrize("kwargs, match", [
    ({"arm": "kuka"}, "arm='kuka': allowed: two-link, puma560, ur5, panda"),
    ({"arm": "ur5", "tau_max": [1.0, 2.0]}, r"tau_max=\[1.0, 2.0\]: expected a number or 6 numbers"),
    ({"arm": "ur5", "tau_max": -1.0}, r"tau_max=-1.0: expected finite values in \[1e-06, 1e\+06\]"),
    ({"arm": "ur5", "disturbance": {"bias": 1, "phase": 0}}, "disturbance: unknown key 'phase'"),
    ({"arm": "ur5", "delay_steps": 1.5}, r"delay_steps=1.5: expected an integer in \[0, 1000\]"),
    ({"arm": "ur5", "randomize": {"plant_scale": [2.0, 1.0]}}, "low <= high"),
    ({"arm": "ur5", "render_mode": "human"}, "render_mode='human': allowed: None"),
])
def test_bad_arguments_are_one_line_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ID, **kwargs)


@pytest.mark.parametrize("options, match", [
    ({"q0": [0.0, 1.0]}, r"reset option q0=.*shape \(7,\)"),
    ({"plant_scale": 0.0}, r"plant_scale=0.0: expected finite real numbers in \[0.001, 1000\]"),
    ({"noise_scale": 2.0}, "the env has none"),
    ({"delay_steps": 2.5}, "expected integers"),
    ({"p": 1.0}, "unknown key 'p'"),
])
def test_bad_reset_options_are_one_line_value_errors(options, match):
    env = gym.make(ID, arm="panda")
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_vector_env_arguments():
    with pytest.warns(UserWarning, match="max_episode_steps=3 cuts episodes before the horizon"):
        venv = _vec(2, arm="panda", max_episode_steps=3, horizon=0.01)
    venv.reset(seed=[4, 5])
    assert venv.unwrapped.np_random_seed == (4, 5)
    trunc = [venv.step(np.zeros((2, 7)))[3].copy() for _ in range(3)]
    assert trunc[-1].all() and not np.any(trunc[:-1])
    with pytest.raises(ValueError, match=r"actions shape \(2, 6\): expected \(2, 7\)"):
        venv.step(np.zeros((2, 6)))
    for bad in (0, True, 2.5):
        with pytest.raises(ValueError, match="num_envs"):
            _vec(bad, arm="panda")
    with pytest.raises(ValueError, match=r"reset option q0=.*shape \(7,\) or \(2, 7\)"):
        venv.reset(options={"q0": np.zeros((3, 7))})


def test_two_link_tracking_is_still_registered_unchanged():
    spec = gym.spec(smc_gym.ENV_ID)
    assert spec.entry_point == "smc_gym.envs.two_link_tracking:TwoLinkTrackingEnv"
    assert gym.spec(ID).entry_point == "smc_gym.envs.arm_tracking:ArmTrackingEnv"


@pytest.mark.parametrize("arm", ARM_NAMES)
def test_spec_and_json_round_trips_make_matching_envs(arm):
    from gymnasium.envs.registration import EnvSpec
    from gymnasium.utils.env_match import check_environments_match

    kw = {"arm": arm, "horizon": 0.05, "disturbance": {"bias": 1e-3, "amplitude": 2e-3}}
    env = gym.make(ID, **kw)
    for spec in (env.spec, EnvSpec.from_json(env.spec.to_json()), pickle.loads(pickle.dumps(env.spec))):
        assert spec.kwargs == kw
        check_environments_match(env, gym.make(spec), num_steps=40, seed=3, skip_render=True)


@pytest.mark.parametrize("arm", ARM_NAMES)
def test_standard_single_and_vector_wrappers(arm):
    from gymnasium.wrappers import vector as vw

    n = ARMS[arm].chain().dof
    env = gym.wrappers.RecordEpisodeStatistics(gym.make(ID, arm=arm, horizon=0.01))
    env.reset(seed=0)
    for _ in range(10):
        *_, trunc, info = env.step(np.zeros(n, np.float32))
    assert trunc and info["episode"]["l"] == 10 and info["episode"]["r"] < 0
    for wrap in (gym.wrappers.ClipAction, gym.wrappers.NormalizeObservation, gym.wrappers.NormalizeReward,
                 lambda e: gym.wrappers.RescaleAction(e, -2.0, 2.0), gym.wrappers.FlattenObservation,
                 lambda e: gym.wrappers.FrameStackObservation(e, 3),
                 lambda e: gym.wrappers.DtypeObservation(e, np.float32)):
        e = wrap(gym.make(ID, arm=arm, horizon=0.01))
        e.reset(seed=0)
        obs, r, *_ = e.step(np.zeros(n, np.float32))
        assert e.observation_space.contains(obs) and np.isfinite(r)
    for wrap in (vw.ClipAction, vw.NormalizeObservation, vw.NormalizeReward,
                 lambda e: vw.RescaleAction(e, -2.0, 2.0), vw.FlattenObservation, vw.RecordEpisodeStatistics):
        e = wrap(_vec(3, arm=arm, horizon=0.01))
        e.reset(seed=0)
        obs, r, *_ = e.step(np.zeros((3, n), np.float32))
        assert obs.shape == (3, 7 * n) and np.isfinite(r).all()
