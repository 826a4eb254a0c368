"""Sliding surfaces (Eq. 4-9, Eq. 50-51, Eq. 54/56): continuity at |e| = mu, phi_dot against a numerical
derivative, the surface derivative terms, no NaN/inf at e = 0 or e_dot = 0."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smc_gym.control import FixedTimeSurface, LinearSurface, NonsingularTerminalSurface, load_controller_config

# --- strategies of valid parameters ------------------------------------------------------------


@st.composite
def fixed_time_surfaces(draw):
    a2 = draw(st.floats(0.51, 0.99))
    a3 = draw(st.floats(1.01, 1.99))
    w1 = draw(st.floats(0.0, 0.99)) * 2.0 * (a3 - 1.0) / math.pi  # 0 <= w1 < 2 (a3 - 1)/pi
    mu = draw(st.floats(1e-4, 1.0))
    return FixedTimeSurface(c1=draw(st.floats(0.1, 10)), c2=draw(st.floats(0.1, 10)), c3=draw(st.floats(0.1, 10)),
                            a1=draw(st.floats(1.01, 3.0)), a2=a2, a3=a3, w1=w1, mu=mu)


@st.composite
def terminal_surfaces(draw):
    return NonsingularTerminalSurface(c1=draw(st.floats(0.1, 10)), c3=draw(st.floats(0.1, 10)),
                                      a2=draw(st.floats(0.51, 0.99)), mu=draw(st.floats(1e-4, 1.0)))


piecewise_surfaces = st.one_of(fixed_time_surfaces(), terminal_surfaces())

PAPER = [load_controller_config(n).surface for n in ("proposed", "controller2", "controller3", "controller4")]


def _jump(fn, mu, rel=1e-9):
    """|fn(mu (1 + rel)) - fn(mu (1 - rel))| on both sides of +mu and -mu, and the scale of fn there."""
    x = np.array([mu * (1 + rel), mu * (1 - rel), -mu * (1 + rel), -mu * (1 - rel)])
    v = fn(np.stack([x, x], -1))[:, 0]
    return max(abs(v[0] - v[1]), abs(v[2] - v[3])), max(abs(v).max(), 1e-300)


# --- continuity at |e| = mu --------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(surface=piecewise_surfaces)
def test_phi_continuous_at_mu(surface):
    mu = float(surface._mu[0])
    # phi is C1: a jump across mu over a relative step of 1e-9 must be O(1e-9) of phi's scale
    jump, scale = _jump(surface.phi, mu)
    assert jump <= 1e-6 * scale
    # and the outer value at exactly mu is sig^a2(mu) = mu^a2
    a2 = float(surface._a2[0])
    assert surface.phi(np.array([mu, -mu]))[0] == pytest.approx(mu**a2, rel=1e-12)
    inner_limit = surface.phi(np.array([mu * (1 - 1e-12), 0.0]))[0]
    assert inner_limit == pytest.approx(mu**a2, rel=1e-9)


@settings(max_examples=200, deadline=None)
@given(surface=piecewise_surfaces, e_dot=st.floats(0.1, 10.0))
def test_phi_dot_continuous_at_mu(surface, e_dot):
    mu = float(surface._mu[0])
    jump, scale = _jump(lambda e: surface.phi_dot(e, np.full_like(e, e_dot)), mu)
    # phi_dot is continuous; its own slope near mu is bounded by ~ mu^(a2-2)/(a3 - pi w1/2 - 1)
    assert jump <= 1e-4 * scale
    a2 = float(surface._a2[0])
    assert surface.phi_dot(np.array([mu * (1 - 1e-12), 0.0]), np.array([e_dot, 0.0]))[0] == pytest.approx(
        a2 * mu ** (a2 - 1) * e_dot, rel=1e-8)


def test_coefficients_of_paper_gains():
    """n1, n2 (Eq. 7-8) and r1, r2 ([24], docs/design.md section 2) for mu = 0.01, a2 = 5/9, a3 = 1.8, w1 = 0.4."""
    prop, c2 = PAPER[0], PAPER[1]
    A = 1.8 - math.pi * 0.4 / 2
    assert prop.n1 == pytest.approx((A - 5 / 9) / (A - 1) * 0.01 ** (5 / 9 - 1), rel=1e-12)
    assert prop.n2 == pytest.approx((5 / 9 - 1) / (A - 1) * 0.01 ** (5 / 9 - 1.8), rel=1e-12)
    assert c2.r1 == pytest.approx((2 - 5 / 9) * 0.01 ** (5 / 9 - 1), rel=1e-12)
    assert c2.r2 == pytest.approx((5 / 9 - 1) * 0.01 ** (5 / 9 - 2), rel=1e-12)


def test_a_wrong_inner_coefficient_would_be_caught():
    """The continuity check is sharp: perturbing n1 by 1e-3 relative gives a visible jump."""
    s = FixedTimeSurface()
    object.__setattr__(s, "_n1", s._n1 * (1 + 1e-3))
    jump, scale = _jump(s.phi, 0.01)
    assert jump > 1e-6 * scale


# --- phi_dot and the surface terms against numerical derivatives ---------------------------------


def _path(mu):
    """e(t) = 3 mu sin(2 t) + 0.2 mu (joint 1) and half of it (joint 2): crosses 0 and |e| = mu often."""
    amp = np.array([1.0, 0.5])
    e = lambda t: amp * (3 * mu * np.sin(2 * t) + 0.2 * mu)  # noqa: E731
    e_dot = lambda t: amp * 6 * mu * np.cos(2 * t)  # noqa: E731
    e_ddot = lambda t: amp * -12 * mu * np.sin(2 * t)  # noqa: E731
    return e, e_dot, e_ddot


T0 = 1e-3 * math.pi
ENDS = [0.3, 0.9, 1.6, 2.5, 4.0, 6.0]


def _integral(f, t1, joint):
    import warnings

    from scipy.integrate import IntegrationWarning, quad

    with warnings.catch_warnings():  # roundoff notices near the kinks at e = 0; accuracy is checked below
        warnings.simplefilter("ignore", IntegrationWarning)
        return quad(lambda t: f(t)[joint], T0, t1, limit=400, epsabs=1e-13, epsrel=1e-12)[0]


@pytest.mark.parametrize("surface", [*PAPER[:2], FixedTimeSurface(mu=0.05, w1=0.2, a3=1.5),
                                     NonsingularTerminalSurface(mu=[0.02, 0.05])],
                         ids=["proposed", "controller2", "ft-custom", "terminal-custom"])
def test_phi_dot_is_the_time_derivative_of_phi(surface):
    mu = float(surface._mu.max())
    e, e_dot, _ = _path(mu)
    phi = lambda t: surface.phi(e(t))  # noqa: E731
    phi_dot = lambda t: surface.phi_dot(e(t), e_dot(t))  # noqa: E731
    scale = max(abs(phi(t)).max() for t in np.linspace(0, 6, 200))
    # phi(t1) - phi(t0) = int_t0^t1 phi_dot dt (adaptive quadrature, accurate across the branch switches)
    for t1 in ENDS:
        for j in (0, 1):
            assert phi(t1)[j] - phi(T0)[j] == pytest.approx(_integral(phi_dot, t1, j), abs=1e-9 * scale)
    # pointwise central differences along the path, away from e = 0
    h = 1e-7
    for t in np.linspace(0.1, 6.0, 301):
        fd = (phi(t + h) - phi(t - h)) / (2 * h)
        away = np.abs(e(t)) > 1e-3 * mu
        np.testing.assert_allclose(fd[away], phi_dot(t)[away], rtol=1e-5, atol=1e-6 * scale / mu)


@pytest.mark.parametrize("surface", PAPER[:3], ids=["proposed", "controller2", "linear"])
def test_surface_terms_are_s_dot_minus_e_ddot(surface):
    e, e_dot, e_ddot = _path(0.01)
    s = lambda t: surface(e(t), e_dot(t))[0]  # noqa: E731
    s_dot = lambda t: e_ddot(t) + surface(e(t), e_dot(t))[1]  # noqa: E731  Eq. (23)
    for t1 in ENDS:
        for j in (0, 1):
            assert s(t1)[j] - s(T0)[j] == pytest.approx(_integral(s_dot, t1, j), abs=1e-8)


def test_outer_branch_is_eq10():
    """|e| >= mu: s = e_dot + c1 e + c2 sig^a1(e) + c3 sig^a2(e) (Eq. 10)."""
    s = FixedTimeSurface(c1=[1.0, 2.0], c2=[0.5, 1.5], c3=[1.0, 3.0], a1=[1.8, 1.3], a2=[5 / 9, 0.7])
    e = np.array([[0.3, -0.7], [-2.0, 5.0]])
    e_dot = np.array([[0.1, 0.2], [-1.0, 3.0]])
    c1, c2, c3, a1, a2 = (np.array(v) for v in ([1, 2], [0.5, 1.5], [1, 3], [1.8, 1.3], [5 / 9, 0.7]))
    sig = lambda x, a: np.abs(x) ** a * np.sign(x)  # noqa: E731
    expected = e_dot + c1 * e + c2 * sig(e, a1) + c3 * sig(e, a2)
    np.testing.assert_allclose(s(e, e_dot)[0], expected, rtol=1e-14)
    # alpha_dot + c3 phi_dot, outer branch
    terms = c1 * e_dot + a1 * c2 * np.abs(e) ** (a1 - 1) * e_dot + c3 * a2 * np.abs(e) ** (a2 - 1) * e_dot
    np.testing.assert_allclose(s(e, e_dot)[1], terms, rtol=1e-14)


def test_linear_surface():
    s, terms = LinearSurface(c1=[1.0, 3.0])(np.array([0.5, -0.5]), np.array([1.0, 2.0]))
    np.testing.assert_allclose(s, [1.5, 0.5])
    np.testing.assert_allclose(terms, [1.0, 6.0])


# --- no NaN / inf, no floating-point warnings ----------------------------------------------------

SPECIAL = np.array([0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e-12, -1e-8, 0.01, -0.01, 0.0099999, 1.0, -3.0, 1e6])


@pytest.mark.parametrize("surface", [*PAPER[:3], FixedTimeSurface(w1=0.0), NonsingularTerminalSurface(mu=1e-06)],
                         ids=["proposed", "controller2", "linear", "ft-w1=0", "terminal-tiny-mu"])
def test_no_nan_or_inf_at_zero(surface):
    e, e_dot = np.meshgrid(SPECIAL, np.concatenate([SPECIAL, [0.0]]))
    e = np.stack([e.ravel(), e.ravel()[::-1]], -1)
    e_dot = np.stack([e_dot.ravel(), e_dot.ravel()], -1)
    with np.errstate(divide="raise", invalid="raise", over="raise"):  # 0 ** negative, inf - inf, 0/0 raise
        s, terms = surface(e, e_dot)
        if hasattr(surface, "phi"):
            phi, phi_dot = surface.phi(e), surface.phi_dot(e, e_dot)
            assert np.all(np.isfinite(phi)) and np.all(np.isfinite(phi_dot))
            assert np.all(phi[e == 0] == 0)
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(terms))
    # at e = e_dot = 0 the surface and its terms vanish
    s0, t0 = surface(np.zeros(2), np.zeros(2))
    assert np.all(s0 == 0) and np.all(t0 == 0)


@settings(max_examples=100, deadline=None)
@given(surface=piecewise_surfaces, e=st.floats(-10, 10), e_dot=st.floats(-100, 100))
def test_finite_everywhere(surface, e, e_dot):
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        s, terms = surface(np.array([e, 0.0]), np.array([e_dot, 0.0]))
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(terms))


def test_single_row_and_batch_agree():
    surface = PAPER[0]
    rng = np.random.default_rng(0)
    e = rng.normal(scale=0.02, size=(64, 2))
    e_dot = rng.normal(size=(64, 2))
    s, terms = surface(e, e_dot)
    for i in range(64):
        si, ti = surface(e[i], e_dot[i])
        np.testing.assert_allclose(si, s[i], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(ti, terms[i], rtol=1e-13, atol=1e-15)


def test_s_bar_eq6():
    s = PAPER[0]
    e, e_dot = np.array([0.005, -0.3]), np.array([0.1, -0.2])
    expected = e_dot + e + np.abs(e) ** 1.8 * np.sign(e) + np.abs(e) ** (5 / 9) * np.sign(e)
    np.testing.assert_allclose(s.s_bar(e, e_dot), expected, rtol=1e-12)
