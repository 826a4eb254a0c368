"""Golden torques: each controller's tau (Eq. 20, 53, 55, 57) and next v_hat (Eq. 19, forward Euler) at
fixed states, worked out independently with sympy from the paper's equations and docs/design.md section 2
(phi_dot by symbolic differentiation of phi(e(t)), not from Eq. (9)); the implementation is only called
to be compared."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from smc_gym.control import SlidingModeController, load_controller_config
from smc_gym.dynamics import ArmParams, TwoLinkArm
from smc_gym.policies import SMCPolicy

R = sp.Rational
t = sp.Symbol("t", real=True)
E = sp.Function("E", real=True)(t)
DT = R(1, 1000)

# heavy arm (docs/design.md section 2): m1 = 0.5, m2 = 1.5, l1 = 1, lc2 = 0.8, I1 = I2 = 5
P1, P2, P3, P4, P5, G = R(7), R(149, 25), R(6, 5), R(2), R(6, 5), R(49, 5)

# paper gains (docs/design.md section 2), exact
C1 = C2 = C3 = R(1)
A1, A2, A3, W1, MU = R(9, 5), R(5, 9), R(9, 5), R(2, 5), R(1, 100)
K1 = K2 = K3 = R(2)
B1, B2 = R(3, 2), R(1, 2)
H2, H3, H4 = R(1, 10), R(3, 5), R(7, 10)
F1, F2, F3 = R(1, 2), R(1), R(1)
PA, MA = R(8, 1000), R(1, 100)  # p1 = p2 = p3, m1 = m2 = m3


def sig(x, a, sgn):
    """|x|^a sign(x) for x of known sign sgn (+1/-1): avoids Abs so that sympy differentiates cleanly."""
    return sgn * (sgn * x) ** a


def phi_proposed(x, e_val):
    sgn = 1 if e_val > 0 else -1
    if abs(e_val) >= MU:
        return sig(x, A2, sgn)  # Eq. (5), outer
    den = A3 - sp.pi * W1 / 2 - 1
    n1 = (A3 - sp.pi * W1 / 2 - A2) / den * MU ** (A2 - 1)  # Eq. (7)
    n2 = (A2 - 1) / den * MU ** (A2 - A3)  # Eq. (8)
    return n1 * x + n2 * (1 + W1 * sp.cos(sp.pi * x / (2 * MU))) * sig(x, A3, sgn)  # Eq. (5), inner


def phi_terminal(x, e_val):
    sgn = 1 if e_val > 0 else -1
    if abs(e_val) >= MU:
        return sig(x, A2, sgn)
    r1 = (2 - A2) * MU ** (A2 - 1)
    r2 = (A2 - 1) * MU ** (A2 - 2)
    return r1 * x + r2 * sig(x, 2, sgn)  # Eq. (51) with exponent 2 (docs/design.md)


def surface_expr(name, e_val):
    """alpha(E) + c3 phi(E) as a function of E(t) (s = E' + this)."""
    sgn = 1 if e_val > 0 else -1
    if name in ("proposed", "proposed-sat"):
        return C1 * E + C2 * sig(E, A1, sgn) + C3 * phi_proposed(E, e_val)  # Eq. (4)
    if name == "controller2":
        return C1 * E + C3 * phi_terminal(E, e_val)  # Eq. (50)
    return C1 * E  # Eq. (54)/(56)


def reaching_expr(name, s):
    a, sg = sp.Abs(s), sp.sign(s)
    if name in ("proposed", "proposed-sat"):
        N = (sp.pi / 2 - sp.atan(H2 * a**H3)) * H4  # Eq. (16)
        return -K1 / N * a**B1 * sg - K2 / N * a**B2 * sg - K3 * s  # Eq. (15)
    if name == "controller2":
        return -K2 * a**B2 * sg - K3 * s  # Eq. (52)
    if name == "controller3":
        F = F3 * sp.acot(F2 * a**F1)  # Eq. (55)
        return -K2 / F * a**B2 * sg - K3 * s
    return -K1 * a**B1 * sg - K2 * a**B2 * sg  # Eq. (57)


def golden(name, q, dq, ddq_d, e, e_dot, v_hat, boundary_layer=None):
    q, dq, ddq_d, e, e_dot = ([R(str(x)) for x in v] for v in (q, dq, ddq_d, e, e_dot))
    v_hat = [[R(str(x)) for x in row] for row in v_hat]
    u, v_next = [], [[None, None] for _ in range(3)]
    for j in range(2):
        expr = surface_expr(name, float(e[j]))
        at = {E: e[j]}
        terms = sp.diff(expr, t).subs(sp.Derivative(E, t), e_dot[j]).subs(at)  # alpha_dot + c3 phi_dot
        s = e_dot[j] + expr.subs(at)
        sw = sp.sign(s) if boundary_layer is None else sp.Max(-1, sp.Min(1, s / boundary_layer))
        comp = (v_hat[0][j] + v_hat[1][j] * sp.Abs(q[j]) + v_hat[2][j] * dq[j] ** 2) * sw  # Eq. (20)
        u.append(ddq_d[j] - terms + reaching_expr(name, s) - comp)
        reg = [sp.Abs(s), sp.Abs(s) * sp.Abs(q[j]), sp.Abs(s) * dq[j] ** 2]
        for k in range(3):
            v_next[k][j] = v_hat[k][j] + DT * PA * (reg[k] - MA * v_hat[k][j])  # Eq. (19), forward Euler
    M = sp.Matrix([[P1 + P2 + 2 * P3 * sp.cos(q[1]), P2 + P3 * sp.cos(q[1])], [P2 + P3 * sp.cos(q[1]), P2]])
    C = sp.Matrix([[-P3 * dq[1] * sp.sin(q[1]), -P3 * (dq[0] + dq[1]) * sp.sin(q[1])],
                   [P3 * dq[0] * sp.sin(q[1]), 0]])
    Gv = sp.Matrix([P4 * G * sp.cos(q[0]) + P5 * G * sp.cos(q[0] + q[1]), P5 * G * sp.cos(q[0] + q[1])])
    tau = M * sp.Matrix(u) + C * sp.Matrix(dq) + Gv
    return (np.array([float(sp.N(x, 30)) for x in tau]),
            np.array([[float(sp.N(x, 30)) for x in row] for row in v_next]))


STATES = {
    # joint 1 inside |e| < mu, joint 2 outside
    "inner-outer": dict(q=[0.3, 1.1], dq=[0.8, -1.2], ddq_d=[-2.1, 0.7], e=[0.004, -0.25], e_dot=[-0.6, 0.35],
                        v_hat=[[0.01, 0.02], [0.003, 0.004], [0.005, 0.001]]),
    # joint 1 outside (negative), joint 2 inside
    "outer-inner": dict(q=[-1.3, 0.4], dq=[-2.5, 0.9], ddq_d=[1.5, -8.0], e=[-0.8, 0.0072], e_dot=[1.3, -0.02],
                        v_hat=[[0.2, 0.0], [0.0, 0.1], [0.05, 0.3]]),
    # both inside, small, and large rates
    "both-inner": dict(q=[2.0, -0.7], dq=[4.0, 3.0], ddq_d=[0.0, 9.0], e=[-0.003, 0.0099], e_dot=[0.01, -2.0],
                       v_hat=[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]),
}


def _arm():
    return TwoLinkArm(ArmParams.preset("heavy"))


def test_heavy_preset_is_the_golden_arm():
    p = ArmParams.preset("heavy").as_array()
    np.testing.assert_allclose(p, [7.0, 5.96, 1.2, 2.0, 1.2], rtol=1e-14)


@pytest.mark.parametrize("state", STATES, ids=list(STATES))
@pytest.mark.parametrize("name", ["proposed", "controller2", "controller3", "controller4", "proposed-sat"])
def test_torque_golden(name, state):
    x = STATES[state]
    bl = R(1, 2) if name == "proposed-sat" else None
    cfg = load_controller_config("proposed", boundary_layer=0.5) if bl is not None else load_controller_config(name)
    tau_ref, v_ref = golden(name, **x, boundary_layer=bl)
    ctrl = SlidingModeController(cfg, _arm(), dt=1e-3)
    arrays = {k: np.array(v, dtype=np.float64) for k, v in x.items()}
    tau, v_next, _ = ctrl.step(arrays["q"], arrays["dq"], arrays["ddq_d"], arrays["e"], arrays["e_dot"],
                               arrays["v_hat"])
    np.testing.assert_allclose(tau, tau_ref, rtol=1e-11, atol=1e-9)
    np.testing.assert_allclose(v_next, v_ref, rtol=1e-12, atol=1e-15)
    # the same through the policy: observation layout of the env, action = tau / tau_max
    q, dq, ddq_d, e, e_dot = (arrays[k] for k in ("q", "dq", "ddq_d", "e", "e_dot"))
    obs = np.concatenate([q, dq, q - e, dq - e_dot, ddq_d, e, e_dot])
    policy = SMCPolicy(cfg, _arm(), tau_max=[1000.0, 1000.0], dt=1e-3)
    action, state = policy.predict(obs, arrays["v_hat"][None])
    np.testing.assert_allclose(action, (tau_ref / 1000.0).clip(-1, 1).astype(np.float32), rtol=1e-6)
    np.testing.assert_allclose(state[0], v_ref, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", ["proposed", "controller2", "controller3", "controller4"])
def test_zero_error_gives_the_computed_torque(name):
    """e = e_dot = 0: s = 0, terms = 0, reaching = 0, sign(0) = 0, so tau = M ddq_d + C dq + G exactly,
    with no floating-point warning (no |e|^(a2-1) at e = 0)."""
    arm = _arm()
    ctrl = SlidingModeController(load_controller_config(name), arm, dt=1e-3)
    q, dq, ddq_d = np.array([0.4, -1.0]), np.array([1.5, -0.3]), np.array([-9.0, 9.0])
    v_hat = np.full((3, 2), 0.7)
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        tau, v_next, s = ctrl.step(q, dq, ddq_d, np.zeros(2), np.zeros(2), v_hat)
    assert np.all(s == 0)
    np.testing.assert_allclose(tau, arm.inverse_dynamics(q, dq, ddq_d), rtol=1e-13)
    np.testing.assert_allclose(v_next, v_hat * (1 - 1e-3 * 0.008 * 0.01), rtol=1e-15)  # leakage only


def test_boundary_layer_makes_the_compensation_continuous():
    arm = _arm()
    sign = SlidingModeController(load_controller_config("proposed"), arm, dt=1e-3)
    sat = SlidingModeController(load_controller_config("proposed", boundary_layer=[0.1, 0.0]), arm, dt=1e-3)
    s = np.array([[1e-9, 1e-9], [-1e-9, -1e-9], [0.05, 0.05], [0.3, -0.3]])
    np.testing.assert_array_equal(sign.switch(s, np.sign(s)), np.sign(s))
    np.testing.assert_allclose(sat.switch(s, np.sign(s))[:, 0], [1e-8, -1e-8, 0.5, 1.0])  # sat(s / 0.1)
    np.testing.assert_array_equal(sat.switch(s, np.sign(s))[:, 1], np.sign(s[:, 1]))  # joint 2: off
    # the torque jump across s = 0 vanishes with the layer (joint 1) and stays with sign(s)
    q, dq = np.array([0.3, 1.1]), np.array([0.8, -1.2])
    v_hat = np.full((3, 2), 0.5)

    def tau_at(ctrl, e_dot1):  # s1 = e_dot1 crosses 0, joint 2 held at s2 = 0.5
        return ctrl.step(q, dq, np.zeros(2), np.zeros(2), np.array([e_dot1, 0.5]), v_hat)[0]

    jump_sign = np.abs(tau_at(sign, 1e-12) - tau_at(sign, -1e-12))
    jump_sat = np.abs(tau_at(sat, 1e-12) - tau_at(sat, -1e-12))
    assert jump_sign.min() > 1.0 and jump_sat.max() < 1e-3  # what is left: k2 |s|^b2 sign(s), |s|^0.5 = 1e-6
