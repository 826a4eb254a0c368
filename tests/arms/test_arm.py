"""The n-DOF dynamics of smc_gym.arms against two independent oracles (Pinocchio, MuJoCo) and physics.

On random states of every arm of ARMS: M, C dq and G equal between the compiled kernel, Pinocchio and MuJoCo
to 1e-10 relative; dM/dt - 2C skew-symmetric with dM/dt from Pinocchio's analytic RNEA derivatives; energy
conserved over an unforced, undamped RK4 rollout at the integrator's order; the two-link arm equal to the
closed form of smc_gym.dynamics. Pinocchio and MuJoCo come with the dev extra (the tests skip without them).
"""
from __future__ import annotations

import numpy as np
import pytest

from smc_gym.arms.arm import ARMS, closed_form_two_link
from smc_gym.dynamics import PRESETS, _lumped, rk4_step

RTOL = 1e-10
NAMES = list(ARMS)
ROWS = 8


def _states(name: str, seed: int = 0):
    """ROWS random (q, dq, ddq) within +-pi [rad], +-2 [rad/s], +-5 [rad/s^2]."""
    rng = np.random.default_rng([seed, NAMES.index(name)])
    n = ARMS[name].arm().dof
    return rng.uniform(-np.pi, np.pi, (ROWS, n)), rng.uniform(-2, 2, (ROWS, n)), rng.uniform(-5, 5, (ROWS, n))


def _close(actual, expected, rtol=RTOL):
    """max |actual - expected| <= rtol * max |expected| (relative to the quantity's scale)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = np.abs(expected).max()
    err = np.abs(actual - expected).max()
    assert err <= rtol * scale, f"max error {err:.3e} > {rtol:g} x scale {scale:.3e}"


# --- Pinocchio ---------------------------------------------------------------------------------------

def _pinocchio(name):
    pin = pytest.importorskip("pinocchio", reason="pin (Pinocchio) not installed: pip install -e .[dev]")
    model = pin.buildModelFromXML(ARMS[name].urdf_text())
    model.gravity.linear[:] = ARMS[name].gravity
    return pin, model, model.createData()


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_kernel_equals_pinocchio(name):
    pin, model, data = _pinocchio(name)
    arm = ARMS[name].arm()
    q, dq, ddq = _states(name)
    assert model.nq == model.nv == arm.dof
    M, G, Cdq, C = arm.mass_matrix(q), arm.gravity(q), arm.coriolis_force(q, dq), arm.coriolis(q, dq)
    tau = arm.inverse_dynamics(q, dq, ddq)
    fd = arm.forward_dynamics(q, dq, tau)
    for k in range(ROWS):
        Mp = pin.crba(model, data, q[k]).copy()
        Mp = np.triu(Mp) + np.triu(Mp, 1).T  # Pinocchio fills the upper triangle
        _close(M[k], Mp)
        _close(G[k], pin.computeGeneralizedGravity(model, data, q[k]))
        Cp = pin.computeCoriolisMatrix(model, data, q[k], dq[k]).copy()
        _close(Cdq[k], Cp @ dq[k])
        _close(C[k], Cp)  # Pinocchio's C is the Christoffel one too
        _close(tau[k], pin.rnea(model, data, q[k], dq[k], ddq[k]))
        _close(fd[k], ddq[k])
        _close(fd[k], pin.aba(model, data, q[k], dq[k], tau[k]))


@pytest.mark.parametrize("name", NAMES)
def test_christoffel_matrix_makes_mdot_minus_2c_skew(name):
    """dM/dt = sum_k dM/dq_k dq_k from Pinocchio's analytic RNEA derivatives (not from the kernel):
    column j of d(M e_j)/dq is dtau/dq at (q, 0, e_j) without gravity."""
    pin, model, data = _pinocchio(name)
    model.gravity.linear[:] = 0.0
    arm = ARMS[name].arm()
    n = arm.dof
    q, dq, _ = _states(name, seed=1)
    dM_kernel = arm.mass_matrix_derivative(q)
    C = arm.coriolis(q, dq)
    for k in range(ROWS):
        dM = np.empty((n, n, n))  # [l, i, j] = dM_ij / dq_l
        for j in range(n):
            pin.computeRNEADerivatives(model, data, q[k], np.zeros(n), np.eye(n)[j])
            dM[:, :, j] = data.dtau_dq.T
        _close(dM_kernel[k], dM)
        Mdot = np.einsum("lij,l->ij", dM, dq[k])
        N = Mdot - 2.0 * C[k]
        scale = max(np.abs(Mdot).max(), np.abs(C[k]).max())
        assert np.abs(N + N.T).max() <= 1e-9 * scale
        assert np.abs(N).max() > 1e-3 * scale  # the test has something to check: N itself is not zero


# --- MuJoCo ------------------------------------------------------------------------------------------

#: MuJoCo's URDF import, set so that its model is the URDF's: the inertials as written (no inertia from
#: geometry, no balancing or lower bounds on mass and inertia), fixed-joint links fused into their parents
#: (as the reader merges them), visuals dropped.
MUJOCO_COMPILER = ('<mujoco><compiler discardvisual="true" fusestatic="true" inertiafromgeom="false" '
                   'balanceinertia="false" boundmass="0" boundinertia="0"/></mujoco>')


def _mujoco(name):
    mujoco = pytest.importorskip("mujoco", reason="mujoco not installed: pip install -e .[dev]")
    xml = ARMS[name].urdf_text().replace("</robot>", MUJOCO_COMPILER + "</robot>")
    model = mujoco.MjModel.from_xml_string(xml)
    model.opt.gravity[:] = ARMS[name].gravity
    # no armature (none in the URDFs); joint damping and friction are passive forces (not in qfrc_bias),
    # zeroed anyway so that the model has exactly the URDF's rigid-body dynamics
    assert not model.dof_armature.any()
    model.dof_damping[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    return mujoco, model, mujoco.MjData(model)


@pytest.mark.parametrize("name", NAMES)
def test_kernel_equals_mujoco(name):
    mujoco, model, data = _mujoco(name)
    arm = ARMS[name].arm()
    q, dq, _ = _states(name, seed=2)
    assert model.nv == arm.dof
    M, G, Cdq = arm.mass_matrix(q), arm.gravity(q), arm.coriolis_force(q, dq)
    gravity = model.opt.gravity.copy()
    for k in range(ROWS):
        data.qpos[:], data.qvel[:] = q[k], dq[k]
        model.opt.gravity[:] = gravity
        mujoco.mj_forward(model, data)
        Mm = np.zeros((arm.dof, arm.dof))
        mujoco.mj_fullM(model, data, Mm)
        _close(M[k], Mm)
        bias = data.qfrc_bias.copy()  # C dq + G
        _close(Cdq[k] + G[k], bias)
        model.opt.gravity[:] = 0.0
        mujoco.mj_forward(model, data)
        _close(Cdq[k], data.qfrc_bias)
        data.qvel[:] = 0.0
        model.opt.gravity[:] = gravity
        mujoco.mj_forward(model, data)
        _close(G[k], data.qfrc_bias)


# --- physics -----------------------------------------------------------------------------------------

def _energy_drift(arm, q, dq, dt, duration):
    """max over the rollout of |E(t) - E(0)| per row, unforced (tau = 0) and undamped, RK4 at ``dt``."""
    e0 = arm.energy(q, dq)
    drift = np.zeros(len(q))
    tau = np.zeros_like(q)
    for _ in range(round(duration / dt)):
        q, dq = arm.step(q, dq, tau, dt)
        drift = np.maximum(drift, np.abs(arm.energy(q, dq) - e0))
    return drift


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_energy_is_conserved_to_the_integrators_order(name):
    """RK4's global error is O(dt^4): halving dt divides the energy drift by 2^4 = 16 (we accept 8-32 for
    the pre-asymptotic range), and the drift at dt = 1.25 ms is at most that of dt_ref = 5 ms scaled by
    (dt / dt_ref)^4 (x 2). A wrong C, G or M (a dynamics that is not a Lagrangian system's) drifts at O(1)
    whatever the step."""
    arm = ARMS[name].arm()
    rng = np.random.default_rng(NAMES.index(name))
    q, dq = rng.uniform(-1, 1, (3, arm.dof)), rng.uniform(-1, 1, (3, arm.dof))
    d_ref = _energy_drift(arm, q, dq, 0.005, 1.0)
    d_half = _energy_drift(arm, q, dq, 0.0025, 1.0)
    assert np.all(d_ref > 0)
    ratio = d_ref / d_half
    assert np.all((ratio > 8) & (ratio < 32)), ratio
    d_fine = _energy_drift(arm, q, dq, 0.00125, 1.0)
    assert np.all(d_fine <= 2 * d_ref * (0.00125 / 0.005) ** 4), (d_fine, d_ref)


def test_two_link_equals_the_closed_form():
    """The kernel on the two-link URDF (preset 'heavy') equals smc_gym.dynamics' closed form to rounding,
    and its RK4 step equals smc_gym.dynamics.rk4_step."""
    arm, closed = ARMS["two-link"].arm(), closed_form_two_link()
    q, dq, ddq = _states("two-link", seed=3)
    tau = closed.inverse_dynamics(q, dq, ddq)
    for a, b in [(arm.mass_matrix(q), closed.mass_matrix(q)), (arm.coriolis(q, dq), closed.coriolis(q, dq)),
                 (arm.coriolis_force(q, dq), closed.coriolis_force(q, dq)), (arm.gravity(q), closed.gravity(q)),
                 (arm.inverse_dynamics(q, dq, ddq), tau), (arm.forward_dynamics(q, dq, tau), ddq),
                 (arm.energy(q, dq), closed.energy(q, dq))]:
        _close(a, b, 1e-12)
    dt = 1e-3
    q1, dq1 = arm.step(q, dq, tau, dt)
    c = _lumped(PRESETS["heavy"])
    for k in range(ROWS):
        ref = rk4_step(c, *q[k], *dq[k], *tau[k], (0.0,) * 6, dt)
        _close(np.r_[q1[k], dq1[k]], np.array(ref), 1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_rows_equal_single_calls(name):
    """A batch of rows gives each row's single-row result exactly (the vector env's contract)."""
    arm = ARMS[name].arm()
    q, dq, ddq = _states(name, seed=4)
    tau = arm.inverse_dynamics(q, dq, ddq)
    q1, dq1 = arm.step(q, dq, tau, 1e-3)
    for k in range(ROWS):
        np.testing.assert_array_equal(arm.mass_matrix(q[k]), arm.mass_matrix(q)[k])
        np.testing.assert_array_equal(arm.forward_dynamics(q[k], dq[k], tau[k]), arm.forward_dynamics(q, dq, tau)[k])
        step = arm.step(q[k], dq[k], tau[k], 1e-3)
        np.testing.assert_array_equal(step[0], q1[k])
        np.testing.assert_array_equal(step[1], dq1[k])
