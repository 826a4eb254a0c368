"""The textbook baselines: computed-torque, PID, super-twisting (smc_gym/control/{computed_torque,pid,
super_twisting}.py). Goldens from sympy, the closed-loop error bound of computed torque, the PID's
anti-windup, the super-twisting gain condition, and the predict contract on every kind of env."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import sympy as sp
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from smc_gym.config_io import ConfigError
from smc_gym.control import load_controller_config
from smc_gym.control.computed_torque import ComputedTorquePolicy
from smc_gym.control.pid import PIDPolicy
from smc_gym.control.super_twisting import SuperTwistingPolicy, levant_k1_min
from smc_gym.dynamics import PRESETS
from smc_gym.envs import OBS_DDQD, OBS_DIM, OBS_DQ, OBS_DQD, OBS_E, OBS_EDOT, OBS_Q, OBS_QD
from smc_gym.policies import make_policy

from conftest import random_observations

BASELINES = ("computed-torque", "pid", "super-twisting")
P_HEAVY = (7.0, 5.96, 1.2, 2.0, 1.2)  # docs/design.md section 2: p of the heavy preset
G = 9.8


ENV_ARGS = {"scenario": "case1", "horizon": 0.3}  #: the conftest ``env`` fixture


def _obs(q, dq, qd, dqd, ddqd):
    o = np.zeros(OBS_DIM)
    o[OBS_Q], o[OBS_DQ], o[OBS_QD], o[OBS_DQD], o[OBS_DDQD] = q, dq, qd, dqd, ddqd
    o[OBS_E], o[OBS_EDOT] = np.subtract(q, qd), np.subtract(dq, dqd)
    return o


# --- goldens: the p-form model of docs/design.md section 2 in sympy, the laws written out by hand ----------

def _sym_model():
    p1, p2, p3, p4, p5 = (sp.Rational(str(v)) for v in P_HEAVY)
    q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2")
    M = sp.Matrix([[p1 + p2 + 2 * p3 * sp.cos(q2), p2 + p3 * sp.cos(q2)], [p2 + p3 * sp.cos(q2), p2]])
    C = sp.Matrix([[-p3 * dq2 * sp.sin(q2), -p3 * (dq1 + dq2) * sp.sin(q2)], [p3 * dq1 * sp.sin(q2), 0]])
    g = sp.Rational("9.8")
    Gv = sp.Matrix([p4 * g * sp.cos(q1) + p5 * g * sp.cos(q1 + q2), p5 * g * sp.cos(q1 + q2)])
    return (q1, q2, dq1, dq2), M, C, Gv


STATE = dict(q=[0.3, -0.7], dq=[0.5, -1.2], qd=[0.25, -0.6], dqd=[0.9, -1.0], ddqd=[-2.0, 1.5])


def _golden(u_of_e):
    (q1, q2, dq1, dq2), M, C, Gv = _sym_model()
    q, dq = STATE["q"], STATE["dq"]
    subs = {q1: q[0], q2: q[1], dq1: dq[0], dq2: dq[1]}
    e = sp.Matrix(np.subtract(q, STATE["qd"]).tolist())
    e_dot = sp.Matrix(np.subtract(dq, STATE["dqd"]).tolist())
    return u_of_e(M.subs(subs), C.subs(subs) * sp.Matrix(dq), Gv.subs(subs), e, e_dot)


def _torque(policy, state=None):
    obs = _obs(**STATE)[None]
    return policy._torque(obs, state)


def test_computed_torque_golden(env):
    policy = make_policy("computed-torque", env)
    ddqd = sp.Matrix(STATE["ddqd"])
    want = _golden(lambda M, Cdq, Gv, e, e_dot: M * (ddqd - 20 * e_dot - 100 * e) + Cdq + Gv)
    tau, state = _torque(policy)
    assert state is None
    np.testing.assert_allclose(tau[0], np.array(want, dtype=float).ravel(), rtol=1e-13)


@pytest.mark.parametrize("gravity", [False, True])
def test_pid_golden(env, gravity):
    policy = make_policy("pid", env, gravity_compensation=gravity)
    J = [7.0 + 5.96 + 2 * 1.2, 5.96]  # max_q M11 = p1 + p2 + 2 p3 (q2 = 0), M22 = p2
    w = 10.0
    kp, ki, kd = [3 * j * w**2 for j in J], [j * w**3 for j in J], [3 * j * w for j in J]
    np.testing.assert_allclose(policy.gains["kp"], kp, rtol=1e-15)
    z = np.array([[0.01, -0.02]])
    want = _golden(lambda M, Cdq, Gv, e, e_dot: sp.Matrix(
        [-(kp[i] * e[i] + ki[i] * z[0, i] + kd[i] * e_dot[i]) + (Gv[i] if gravity else 0) for i in range(2)]))
    tau, z_next = _torque(policy, z)
    np.testing.assert_allclose(tau[0], np.array(want, dtype=float).ravel(), rtol=1e-13)
    # not saturated (tau_max = 1000 N m): z_(k+1) = z_k + dt e_k
    np.testing.assert_allclose(z_next, z + 1e-3 * np.subtract(STATE["q"], STATE["qd"]), rtol=1e-15)


def test_super_twisting_golden(env):
    policy = make_policy("super-twisting", env)
    z = np.array([[0.3, -0.4]])
    ddqd = sp.Matrix(STATE["ddqd"])

    def law(M, Cdq, Gv, e, e_dot):
        s = e_dot + 10 * e
        v = sp.Matrix([-7 * sp.sqrt(abs(s[i])) * sp.sign(s[i]) + z[0, i] for i in range(2)])
        return M * (ddqd - 10 * e_dot + v) + Cdq + Gv

    tau, z_next = _torque(policy, z)
    np.testing.assert_allclose(tau[0], np.array(_golden(law), dtype=float).ravel(), rtol=1e-13)
    s = np.subtract(STATE["dq"], STATE["dqd"]) + 10 * np.subtract(STATE["q"], STATE["qd"])
    np.testing.assert_allclose(z_next, z - 1e-3 * 6.0 * np.sign(s), rtol=1e-15)


# --- closed loop ------------------------------------------------------------------------------------------

def _run(policy, env, steps=None, options=None):
    obs, _ = env.reset(seed=0, options=options)
    state, es, taus, qs = None, [obs[OBS_E].copy()], [], [obs[OBS_Q].copy()]
    while True:
        action, state = policy.predict(obs, state)
        taus.append(action.astype(np.float64) * env.unwrapped.tau_max)
        obs, _, terminated, truncated, _ = env.step(action)
        es.append(obs[OBS_E].copy())
        qs.append(obs[OBS_Q].copy())
        if terminated or truncated or (steps is not None and len(taus) >= steps):
            return np.array(es), np.array(taus), np.array(qs), state, terminated


def test_computed_torque_error_follows_its_linear_dynamics():
    """Exact model, no disturbance, e_dot(0) = 0: e'' + Kd e' + Kp e = w with w the zero-order-hold
    residual, so |e(t)| <= |e0| (1 + omega_n t) exp(-omega_n t) + W / omega_n^2.

    The first term is the critically damped solution (omega_n = 10 rad/s, zeta = 1) from e(0) = e0,
    e_dot(0) = 0. The torque is held over each 1 ms period while the continuous law would move by at
    most the next step's increment, so the acceleration residual is |w| <= W = max_k |M^-1 (tau_(k+1) - tau_k)|
    per joint; the impulse response t exp(-omega_n t) has L1 norm 1 / omega_n^2 (float32 actions add
    ~6e-5 N m, below W by orders of magnitude)."""
    env = gym.make("TwoLinkTracking-v0", scenario="case1", disturbance={"kind": "none"}, horizon=2.0)
    policy = make_policy("computed-torque", env)
    es, taus, qs, _, _ = _run(policy, env, options={"dq0": [3.0, 0.0]})  # dq_d(0) = [3, 0]: e_dot(0) = 0
    e0 = es[0]
    assert np.allclose(e0, [0.2, -0.2])
    t = np.arange(len(es))[:, None] * env.unwrapped.dt
    omega = 10.0
    m_inv = np.linalg.inv(env.unwrapped.arm.mass_matrix(qs[:-2]))
    W = np.abs(np.einsum("nij,nj->ni", m_inv, np.diff(taus, axis=0))).max(axis=0)
    bound = np.abs(e0) * (1 + omega * t) * np.exp(-omega * t) + W / omega**2
    assert np.all(W / omega**2 < 0.01)  # the slack is small next to e0 = 0.2 rad
    assert np.all(np.abs(es) <= bound)
    assert np.all(np.abs(es[1000:]) < 0.01)  # and at t >= 1 s the error is gone to the slack


@pytest.mark.parametrize("name", BASELINES)
def test_bounded_error_with_the_paper_disturbance(name):
    """case1 (tau_d = 1 + 2 sin(2 pi t)): the error stays bounded after the 2 s transient.

    * computed torque: e'' + 20 e' + 100 e = M^-1 tau_d, |M^-1 tau_d| <= 0.611 rad/s^2 on the heavy arm and
      the impulse response has L1 norm 1 / omega_n^2, so |e| <= 0.0061 rad;
    * super-twisting: s = 0 in finite time for |d/dt M^-1 tau_d| <= L (tested below), then e -> 0; the
      discretised loop keeps a residual far below 0.01 rad;
    * PID (no feedforward): the reference q_d = sin 3t alone leaves |S(3j)| = 27 / 109^1.5 = 0.0237 rad,
      S(s) = s^3 / (s + 10)^3 the sensitivity of the pole placement; gravity, coupling and tau_d come on
      top, so the bound is twice that, 0.05 rad."""
    env = gym.make("TwoLinkTracking-v0", scenario="case1", horizon=4.0)
    es, _, _, _, terminated = _run(make_policy(name, env), env)
    assert not terminated and np.all(np.isfinite(es))
    late = np.abs(es[2000:]).max(axis=0)
    assert np.all(late < {"computed-torque": 0.0062, "super-twisting": 0.01, "pid": 0.05}[name]), late


def test_pid_integrator_bounded_while_the_torque_saturates():
    env = gym.make("TwoLinkTracking-v0", scenario="case1", tau_max=[15.0, 15.0], horizon=1.0)
    policy = make_policy("pid", env)
    z_max = policy.gains["z_max"]
    np.testing.assert_allclose(z_max, 15.0 / policy.gains["ki"])
    obs, _ = env.reset(seed=0)
    z, saturated, held = None, 0, 0
    for _ in range(1000):
        action, z_next = policy.predict(obs, z)
        tau, _ = policy._torque(obs[None], policy.initial_state(1) if z is None else z)
        sat = np.abs(tau[0]) > 15.0
        saturated += int(sat.any())
        if z is not None:
            wind = sat & (obs[OBS_E] * tau[0] < 0)
            held += int(wind.any())
            assert np.all(np.where(wind, z_next[0] == z[0], True))  # conditional integration holds z
        assert np.all(np.abs(z_next) <= z_max)
        z = z_next
        obs, *_ = env.step(action)
    assert saturated > 500 and held > 100  # the torque really saturated, and the anti-windup acted


def test_super_twisting_gains_meet_levants_condition_for_case1():
    """L = max |d/dt (M^-1 tau_d)| over q2 and |dq2| <= 5 rad/s for the heavy arm and the paper's tau_d
    (|tau_d| <= 3 N m, |tau_d'| <= 4 pi N m/s; M' = -p3 sin(q2) dq2 [[2, 1], [1, 0]]), recomputed here on a
    grid and maximised over t in closed form: max_t |a 4 pi cos(2 pi t) + b (1 + 2 sin(2 pi t))| =
    |b| + sqrt((4 pi a)^2 + (2 b)^2)."""
    p = PRESETS["heavy"]
    p1, p2, p3 = p.p1, p.p2, p.p3
    q2 = np.linspace(-math.pi, math.pi, 1441)[:, None]
    w = np.linspace(-5.0, 5.0, 401)[None, :]
    M = np.empty(q2.shape[:1] + w.shape[1:] + (2, 2))
    M[..., 0, 0] = p1 + p2 + 2 * p3 * np.cos(q2)
    M[..., 0, 1] = M[..., 1, 0] = p2 + p3 * np.cos(q2)
    M[..., 1, 1] = p2
    Mdot = (-p3 * np.sin(q2) * w)[..., None, None] * np.array([[2.0, 1.0], [1.0, 0.0]])
    Minv = np.linalg.inv(M)
    a = Minv @ np.ones(2)
    b = -np.einsum("...ij,...j->...i", Minv @ Mdot, a)
    L = (np.abs(b) + np.sqrt((4 * math.pi * a) ** 2 + (2 * b) ** 2)).max(axis=(0, 1))
    np.testing.assert_allclose(L, [0.444, 2.604], atol=1e-3)  # the numbers in super_twisting.py
    cfg = load_controller_config("super-twisting")
    assert np.all(L < cfg.L)
    assert cfg.k2 > cfg.L and cfg.k1 >= levant_k1_min(cfg.k2, cfg.L)  # Levant (1998)
    assert levant_k1_min(6.0, 3.0) == pytest.approx(6.0)


def test_one_line_errors_name_the_gain_and_the_range(env):
    cases = [
        ("computed-torque", {"kp": -1.0}, r"kp: -1.0 is out of range; allowed: kp > 0 \[1/s\^2\]"),
        ("computed-torque", {"kd": [20.0, 0.0]}, r"kd: 0.0 in \[20.0, 0.0\] is out of range; allowed: kd > 0"),
        ("pid", {"ki": 0.0}, r"ki: 0.0 is out of range; allowed: ki > 0"),
        ("pid", {"omega": -10.0}, r"omega: -10.0 is out of range; allowed: omega > 0"),
        ("super-twisting", {"k2": 3.0}, r"k2=3.0: allowed k2 > L = 3 \(Levant 1998\)"),
        ("super-twisting", {"k1": 5.9}, r"k1=5.9: allowed k1 >= sqrt\(4 L \(k2 \+ L\) / \(k2 - L\)\) = 6 \(Levant 1998\)"),
        ("super-twisting", {"c1": 0.0}, r"c1: 0.0 is out of range; allowed: c1 > 0"),
        ("pid", {"gain": 1.0}, r"override gain: unknown parameter of controller 'pid'; allowed: name, description, omega"),
    ]
    for name, overrides, message in cases:
        with pytest.raises(ConfigError, match=message) as info:
            make_policy(name, env, **overrides)
        assert "\n" not in str(info.value)


# --- the predict contract -------------------------------------------------------------------------------

def _observations(n, seed=0):
    obs = random_observations(n, seed)
    obs[::5, OBS_E] = 0.0
    obs[::5, OBS_EDOT] = 0.0  # s = 0 rows: sign(0) = 0
    return obs


@pytest.mark.parametrize("name", BASELINES)
def test_batch_equals_row_by_row_and_actions_inside_the_space(env, name):
    policy = make_policy(name, env)
    for scale in (1e-3, 1.0, 1e3):
        obs = _observations(64) * scale
        state = policy.initial_state(64)
        if state is not None:
            state = np.random.default_rng(2).normal(size=state.shape) * 0.01
        actions, new_state = policy.predict(obs, state)
        assert actions.shape == (64, 2) and actions.dtype == np.float32
        assert all(env.action_space.contains(a) for a in actions)
        for i in range(64):
            a, s = policy.predict(obs[i], None if state is None else state[i])
            np.testing.assert_allclose(a, actions[i], rtol=1e-6, atol=1e-7)
            if s is not None:
                np.testing.assert_allclose(s[0], new_state[i], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", ["pid", "super-twisting"])
def test_episode_start_resets_the_state_per_row(env, name):
    policy = make_policy(name, env)
    obs = _observations(3)
    state = np.full((3, 2), 0.5)
    start = np.array([False, True, False])
    a, s = policy.predict(obs, state, episode_start=start)
    a_ref, s_ref = policy.predict(obs, np.where(start[:, None], 0.0, state))
    np.testing.assert_array_equal(a, a_ref)
    np.testing.assert_array_equal(s, s_ref)
    assert not np.array_equal(a[0], policy.predict(obs[:1], np.zeros((1, 2)))[0][0])


@pytest.mark.parametrize("name", BASELINES)
def test_every_kind_of_env_and_evaluate_policy(name):
    single = gym.make("TwoLinkTracking-v0", scenario="case1", horizon=0.05)
    vec = gym.make_vec("TwoLinkTracking-v0", num_envs=4, vectorization_mode="vector_entry_point", scenario="case1",
                       horizon=0.05)
    sb3 = make_vec_env("TwoLinkTracking-v0", n_envs=2, env_kwargs={"scenario": "case1", "horizon": 0.05})
    kinds = {"computed-torque": ComputedTorquePolicy, "pid": PIDPolicy, "super-twisting": SuperTwistingPolicy}
    for e in (single, vec, sb3):
        policy = make_policy(name, e)
        assert isinstance(policy, kinds[name]) and policy.name == name
    obs, _ = vec.reset(seed=0)
    action, _ = make_policy(name, vec).predict(obs)
    assert action.shape == (4, 2) and vec.action_space.contains(action)
    mean, std = evaluate_policy(make_policy(name, single), single, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean) and std == 0.0
    _, lengths = evaluate_policy(make_policy(name, sb3), sb3, n_eval_episodes=4, return_episode_rewards=True,
                                       warn=False)
    assert lengths == [50] * 4
    sb3.close()


@pytest.mark.parametrize("name,rows", [("computed-torque", [{"kp": 100.0}, {"kp": 400.0, "kd": 40.0}]),
                                       ("pid", [{"omega": 10.0}, {"omega": 5.0, "gravity_compensation": True}]),
                                       ("super-twisting", [{"k1": 7.0}, {"k1": 20.0, "c1": 5.0}])])
def test_per_row_gains_of_the_baselines(env, name, rows):
    policy = make_policy(name, env, row_gains=rows)
    obs = _observations(2)
    actions, _ = policy.predict(obs)
    for i, row in enumerate(rows):
        a, _ = make_policy(name, env, **row).predict(obs[i])
        np.testing.assert_allclose(actions[i], a, rtol=1e-12)
    assert not np.array_equal(actions[0], actions[1])
