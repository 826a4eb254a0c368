"""Reaching laws (Eq. 15-16, 52, 55, 57): s * s_dot < 0 for s != 0, on the law and on the ideal closed
loop (exact model, no disturbance); N(s) > 0 and F(s) > 0 everywhere."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smc_gym.control import (
    ArctanReachingLaw,
    DoublePowerReachingLaw,
    PowerRateReachingLaw,
    SlidingModeController,
    VariableRateReachingLaw,
    load_controller_config,
)
from smc_gym.dynamics import ArmParams, TwoLinkArm

NAMES = ("proposed", "controller2", "controller3", "controller4")
gain = st.floats(0.01, 100.0)


@st.composite
def laws(draw):
    b1, b2 = draw(st.floats(1.01, 3.0)), draw(st.floats(0.01, 0.99))
    kind = draw(st.sampled_from(["arctan", "power_rate", "variable_rate", "double_power"]))
    if kind == "arctan":
        return ArctanReachingLaw(k1=draw(gain), k2=draw(gain), k3=draw(gain), b1=b1, b2=b2, h2=draw(gain),
                                 h3=draw(st.floats(0.01, 1.0)), h4=draw(st.floats(2 / math.pi + 1e-6, 10.0)))
    if kind == "power_rate":
        return PowerRateReachingLaw(k2=draw(gain), k3=draw(gain), b2=b2)
    if kind == "variable_rate":
        return VariableRateReachingLaw(k2=draw(gain), k3=draw(gain), b2=b2, f1=draw(st.floats(0.01, 1.0)),
                                       f2=draw(gain), f3=draw(st.floats(2 / math.pi + 1e-6, 10.0)))
    return DoublePowerReachingLaw(k1=draw(gain), k2=draw(gain), b1=b1, b2=b2)


nonzero_s = st.floats(-1e6, 1e6).filter(lambda x: x != 0 and abs(x) > 1e-200)


@settings(max_examples=300, deadline=None)
@given(law=laws(), s=nonzero_s)
def test_s_times_s_dot_negative(law, s):
    s_dot = law(np.array([s, -s]))
    assert np.all(np.isfinite(s_dot))
    # s * s_dot < 0, stated on the signs: the product itself underflows to 0 for |s| ~ 1e-186
    assert np.sign(s_dot[0]) == -np.sign(s) and np.sign(s_dot[1]) == np.sign(s)


@pytest.mark.parametrize("name", NAMES)
def test_zero_at_zero(name):
    law = load_controller_config(name).reaching
    assert np.all(law(np.zeros(2)) == 0)


@settings(max_examples=300, deadline=None)
@given(law=laws(), s=st.floats(-1e300, 1e300))
def test_N_and_F_positive_and_bounded(law, s):
    x = np.array([s, 0.0])
    if isinstance(law, ArctanReachingLaw):
        n = law.N(x)
        assert np.all(n > 0) and np.all(n <= law._h4 * math.pi / 2 * (1 + 1e-15))
        assert n[1] == pytest.approx(law._h4[1] * math.pi / 2, rel=1e-15)  # N(0) = h4 pi/2
    if isinstance(law, VariableRateReachingLaw):
        f = law.F(x)
        assert np.all(f > 0) and np.all(f <= law._f3 * math.pi / 2 * (1 + 1e-15))


def test_N_is_eq16_and_decreasing():
    law = ArctanReachingLaw()  # paper gains
    s = np.repeat(np.array([0.0, 0.1, 1.0, 10.0, 1e3, 1e8])[:, None], 2, 1)
    expected = (math.pi / 2 - np.arctan(0.1 * s**0.6)) * 0.7
    np.testing.assert_allclose(law.N(s), expected, rtol=1e-12)
    assert np.all(np.diff(law.N(s), axis=0) < 0)
    assert law.N(np.array([1e40, -1e40]))[0] > 0  # the literal pi/2 - arctan(x) would round to 0 here


def test_F_is_eq55():
    law = VariableRateReachingLaw()  # f1 = 0.5, f2 = 1, f3 = 1
    s = np.repeat(np.array([0.0, 0.25, 1.0, 4.0, -9.0])[:, None], 2, 1)
    expected = 1.0 * (math.pi / 2 - np.arctan(1.0 * np.abs(s) ** 0.5))  # arccot x = pi/2 - arctan x, x >= 0
    np.testing.assert_allclose(law.F(s), expected, rtol=1e-12)


@pytest.mark.parametrize("law, expected", [
    (ArctanReachingLaw(), lambda s: -(2 * abs(s) ** 1.5 + 2 * abs(s) ** 0.5) * np.sign(s)
     / ((math.pi / 2 - np.arctan(0.1 * abs(s) ** 0.6)) * 0.7) - 2 * s),
    (PowerRateReachingLaw(), lambda s: -2 * abs(s) ** 0.5 * np.sign(s) - 2 * s),
    (VariableRateReachingLaw(), lambda s: -2 * abs(s) ** 0.5 * np.sign(s) / (math.pi / 2 - np.arctan(abs(s) ** 0.5)) - 2 * s),
    (DoublePowerReachingLaw(), lambda s: -2 * abs(s) ** 1.5 * np.sign(s) - 2 * abs(s) ** 0.5 * np.sign(s)),
], ids=["eq15", "eq52", "eq55", "eq57"])
def test_laws_match_their_equations(law, expected):
    s = np.array([[-3.0, -0.2], [1e-6, 0.7], [12.0, 0.0]])
    np.testing.assert_allclose(law(s), expected(s), rtol=1e-12)


def test_per_joint_gains():
    law = DoublePowerReachingLaw(k1=[1.0, 3.0], k2=[2.0, 0.5])
    np.testing.assert_allclose(law(np.array([1.0, 1.0])), [-3.0, -3.5])


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("with_estimates", [False, True])
def test_ideal_closed_loop_s_s_dot_negative(name, with_estimates):
    """Exact model, no disturbance: tau from the controller, ddq from the plant, s_dot = e_ddot + terms.
    Then s_dot = reaching(s) - compensation, and s * s_dot < 0 wherever s != 0."""
    arm = TwoLinkArm(ArmParams.preset("heavy"))
    ctrl = SlidingModeController(load_controller_config(name), arm, dt=1e-3)
    rng = np.random.default_rng(1)
    n = 2000
    q = rng.uniform(-3, 3, (n, 2))
    dq = rng.uniform(-5, 5, (n, 2))
    ddq_d = rng.uniform(-10, 10, (n, 2))
    e = rng.choice([1e-4, 3e-3, 0.05, 0.5, 2.0], (n, 2)) * rng.choice([-1, 1], (n, 2))
    e_dot = rng.normal(scale=rng.choice([1e-3, 0.1, 3.0], (n, 2)))
    v_hat = rng.uniform(0, 0.5, (n, 3, 2)) if with_estimates else np.zeros((n, 3, 2))
    tau, _, s = ctrl.step(q, dq, ddq_d, e, e_dot, v_hat)
    ddq = arm.forward_dynamics(q, dq, tau)
    _, terms = ctrl.surface(e, e_dot)
    s_dot = (ddq - ddq_d) + terms  # Eq. (23) with tau_d = 0
    expected = ctrl.reaching(s) - ctrl.adaptive.bound(v_hat, q, dq) * np.sign(s)
    np.testing.assert_allclose(s_dot, expected, rtol=1e-7, atol=1e-7 * (1 + np.abs(ddq_d).max()))
    mask = np.abs(s) > 1e-6  # beyond rounding of the model inversion
    assert np.all(s[mask] * s_dot[mask] < 0)
