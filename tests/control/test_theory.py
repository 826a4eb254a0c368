"""Fixed-time bounds: T1 (Eq. 14) and T2 (Eq. 41)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from smc_gym.control import ArctanReachingLaw, FixedTimeSurface, load_controller_config
from smc_gym.control.theory import (
    fixed_time_bound,
    omegas,
    reaching_time_bound_T2,
    sliding_time_bound_T1,
    sliding_time_exact,
)


def test_T1_of_the_paper_gains():
    surface = load_controller_config("proposed").surface
    w1, w2, w3 = omegas(1.0, 1.0, 1.0, 1.8, 5 / 9)
    assert (w1, w2, w3) == pytest.approx((2.0, 2**1.4, 2 ** (7 / 9)))
    T1 = sliding_time_bound_T1(surface)
    assert T1.shape == (2,)
    assert T1 == pytest.approx([2.687, 2.687], abs=5e-4)
    # docs/design.md: 2.25 ln(1 + omega1/omega3) + 2/(0.8 omega2)
    assert T1[0] == pytest.approx(2.25 * math.log(1 + 2 / 2 ** (7 / 9)) + 2 / (0.8 * 2**1.4), rel=1e-12)


@pytest.mark.parametrize("gains", [dict(), dict(c1=0.3, c2=2.0, c3=0.5, a1=1.2, a2=0.8), dict(c1=5.0, a1=2.5, a2=0.55)])
def test_T1_equals_the_integral_bound_of_eq14(gains):
    s = FixedTimeSurface(**gains)
    c1, c2, c3, a1, a2 = (float(v[0]) for v in (s._c1, s._c2, s._c3, s._a1m1 + 1, s._a2))
    w1, w2, w3 = 2 * c1, c2 * 2 ** ((a1 + 1) / 2), 2 ** ((a2 + 1) / 2) * c3
    inner = quad(lambda V: 1 / (w1 * V + w3 * V ** ((a2 + 1) / 2)), 0, 1, limit=200)[0]
    outer = quad(lambda V: 1 / (w2 * V ** ((a1 + 1) / 2)), 1, np.inf, limit=200)[0]
    assert sliding_time_bound_T1(s)[0] == pytest.approx(inner + outer, rel=1e-7)


def test_exact_sliding_time_and_a_simulation_stay_within_T1():
    s = load_controller_config("proposed").surface
    exact = sliding_time_exact(s)
    ref = quad(lambda e: 1 / (e + e**1.8 + e ** (5 / 9)), 0, np.inf, limit=400)[0]
    assert exact == pytest.approx([ref, ref], rel=1e-6)
    assert ref == pytest.approx(2.142, abs=1e-3)  # docs/design.md section 2
    assert np.all(exact <= sliding_time_bound_T1(s))
    # RK4 on Eq. (11) from e0 = 1e4 and 1e-2: reaches ~0 before T1, nearly independent of e0
    f = lambda e: -(e + np.abs(e) ** 1.8 * np.sign(e) + np.abs(e) ** (5 / 9) * np.sign(e))  # noqa: E731
    for e0 in (1e4, 1.0, 1e-2):
        e, t, h = e0, 0.0, 1e-4
        while e > 1e-9 and t < 10:
            k1 = f(e); k2 = f(e + h / 2 * k1); k3 = f(e + h / 2 * k2); k4 = f(e + h * k3)  # noqa: E702
            e, t = e + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + h
        assert t < sliding_time_bound_T1(s)[0]


def test_T1_infinite_without_the_fixed_time_surface():
    assert np.all(np.isinf(sliding_time_bound_T1(load_controller_config("controller2").surface)))
    assert np.all(np.isinf(sliding_time_bound_T1(load_controller_config("controller3").surface)))


def test_T2_of_the_paper_gains_by_hand():
    """N_max = 0.7 pi/2, k4 = k5 = 2/N_max = 1.82: the min(., 1) caps bind, k7 = k8 = k9 = 1,
    k10 = 4^(-1/4); theta0 = 0.5: the second expression of Eq. (41) is the largest,
    2 ln 2 / 0.5 + 2 / (0.5 k10 0.5)."""
    k10 = 4 ** -0.25
    a = 2 * math.log(1 + 1 / 0.5) / 0.5 + 2 / (k10 * 0.5)
    b = 2 * math.log(2) / 0.5 + 2 / (0.5 * k10 * 0.5)
    c = 2 * math.log(1 + 0.5) / (0.5 * 0.5) + 2 / (k10 * 0.5)
    T2 = reaching_time_bound_T2(load_controller_config("proposed").reaching)
    assert T2 == pytest.approx([max(a, b, c)] * 2, rel=1e-12)
    assert T2[0] == pytest.approx(14.086, abs=1e-3)
    bounds = fixed_time_bound(load_controller_config("proposed"))
    assert bounds.total == pytest.approx(bounds.T1 + bounds.T2)


def test_T2_uncapped_gains_and_monotonicity():
    slow = reaching_time_bound_T2(ArctanReachingLaw(k1=0.1, k2=0.1, k3=0.1))
    fast = reaching_time_bound_T2(ArctanReachingLaw(k1=0.2, k2=0.2, k3=0.2))
    assert np.all(fast < slow)
    # hand value for k1 = k2 = k3 = 0.1, theta0 = 0.3
    n_max = 0.7 * math.pi / 2
    k7 = 0.1 / n_max * 2**1.25
    k8 = 0.1 / n_max * 2**0.75
    k9 = 0.2
    k10 = k7 * 4**-0.25
    th = 0.3
    exprs = [2 * math.log(1 + k9 / (th * k8)) / (k9 * 0.5) + 2 / (k10 * 0.5),
             2 * math.log(1 + k9 / k8) / (k9 * 0.5) + 2 / (th * k10 * 0.5),
             2 * math.log(1 + th * k9 / k8) / (th * k9 * 0.5) + 2 / (k10 * 0.5)]
    assert reaching_time_bound_T2(ArctanReachingLaw(k1=0.1, k2=0.1, k3=0.1), theta0=th)[0] == pytest.approx(max(exprs))


def test_T2_for_the_baselines_and_per_joint():
    assert np.all(np.isinf(reaching_time_bound_T2(load_controller_config("controller2").reaching)))
    assert np.all(np.isinf(reaching_time_bound_T2(load_controller_config("controller3").reaching)))
    t4 = reaching_time_bound_T2(load_controller_config("controller4").reaching)
    assert np.all(np.isfinite(t4))  # k9 = 0 limit of Eq. (41)
    T2 = reaching_time_bound_T2(ArctanReachingLaw(k1=[2.0, 0.1], k2=[2.0, 0.1]))
    assert T2[1] > T2[0]


def test_theta0_range():
    with pytest.raises(ValueError, match="theta0"):
        reaching_time_bound_T2(ArctanReachingLaw(), theta0=1.0)


def test_every_part_kind_states_its_bound_inputs_or_no_bound():
    from smc_gym.control import REACHING_LAWS, SURFACES
    from smc_gym.control.reaching import NoBound, ReachingBoundInputs
    from smc_gym.control.surfaces import SlidingBoundInputs

    for registry, inputs_type in ((REACHING_LAWS, ReachingBoundInputs), (SURFACES, SlidingBoundInputs)):
        for kind, cls in registry.items():
            out = cls().fixed_time_inputs()
            assert isinstance(out, (inputs_type, NoBound)), kind
            if isinstance(out, NoBound):
                assert out.reason and "\n" not in out.reason


def test_no_bound_is_explained_and_a_law_without_inputs_is_loud():
    import dataclasses

    assert fixed_time_bound(load_controller_config("proposed")).why == ""
    b2 = fixed_time_bound(load_controller_config("controller2"))
    assert np.all(np.isinf(b2.total))
    assert "surface of [24]" in b2.why and "power_rate reaching law (Eq. 52)" in b2.why
    b4 = fixed_time_bound(load_controller_config("controller4"))
    assert np.all(np.isfinite(b4.T2)) and "linear surface" in b4.why and "reaching" not in b4.why

    @dataclasses.dataclass(frozen=True)
    class NewLaw:  # a law kind that forgot fixed_time_inputs
        kind = "new"

    cfg = dataclasses.replace(load_controller_config("proposed"))
    object.__setattr__(cfg, "reaching", NewLaw())
    with pytest.raises(AttributeError, match="fixed_time_inputs"):
        fixed_time_bound(cfg)
