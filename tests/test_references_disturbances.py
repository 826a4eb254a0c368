"""Desired trajectories (exact derivatives, scalar = batch) and disturbance models."""
import math

import gymnasium as gym
import numpy as np
import pytest

import smc_gym  # noqa: F401
from smc_gym.config_io import ConfigError
from smc_gym.disturbances import DisturbanceConfig, NoiseConfig, make_disturbance
from smc_gym.references import ReferenceConfig, make_reference

REFERENCES = [
    ReferenceConfig(),  # the paper's [sin 3t, cos 3t]
    ReferenceConfig(amplitude=(0.5, 0.2), omega=(1.0, 4.0), phase=(0.3, -1.0), offset=(0.1, -0.2)),
    ReferenceConfig(kind="point-to-point", start=(0.2, -0.4), goal=(1.0, 0.5), duration=1.5),
]


def test_paper_reference_is_sin_3t_cos_3t():
    ref = make_reference(ReferenceConfig())
    for t in (0.0, 0.37, 2.5, 9.999):
        qd1, qd2, dqd1, dqd2, ddqd1, ddqd2 = ref.scalar(t)
        np.testing.assert_allclose([qd1, qd2], [math.sin(3 * t), math.cos(3 * t)], atol=1e-15)
        np.testing.assert_allclose([dqd1, dqd2], [3 * math.cos(3 * t), -3 * math.sin(3 * t)], atol=1e-14)
        np.testing.assert_allclose([ddqd1, ddqd2], [-9 * math.sin(3 * t), -9 * math.cos(3 * t)], atol=1e-13)


@pytest.mark.parametrize("cfg", REFERENCES, ids=["paper", "sine", "point-to-point"])
def test_derivatives_match_central_differences(cfg):
    ref = make_reference(cfg)
    h = 1e-5
    for t in np.linspace(0.01, 3.0, 37):
        lo, hi = np.array(ref.scalar(t - h)), np.array(ref.scalar(t + h))
        mid = np.array(ref.scalar(t))
        np.testing.assert_allclose((hi[:2] - lo[:2]) / (2 * h), mid[2:4], atol=1e-7)  # dq_d
        np.testing.assert_allclose((hi[2:4] - lo[2:4]) / (2 * h), mid[4:6], atol=1e-6)  # ddq_d


@pytest.mark.parametrize("cfg", REFERENCES, ids=["paper", "sine", "point-to-point"])
def test_batch_equals_scalar(cfg):
    ref = make_reference(cfg)
    t = np.linspace(0.0, 4.0, 17)
    qd, dqd, ddqd = ref.batch(t)
    for i, ti in enumerate(t):
        np.testing.assert_allclose(np.r_[qd[i], dqd[i], ddqd[i]],
                                   np.array(ref.scalar(ti))[[0, 1, 2, 3, 4, 5]], atol=1e-14)


def test_point_to_point_starts_and_ends_at_rest():
    ref = make_reference(REFERENCES[2])
    start, end = np.array(ref.scalar(0.0)), np.array(ref.scalar(1.5))
    np.testing.assert_allclose(start, [0.2, -0.4, 0, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(end, [1.0, 0.5, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(ref.scalar(5.0), ref.scalar(1.5))  # hold


def test_paper_disturbance_values():
    d = make_disturbance(DisturbanceConfig())
    d.set_params(d.sample(np.random.default_rng(0)))
    for t in (0.0, 0.125, 0.25, 0.8):
        v = 1.0 + 2.0 * math.sin(2.0 * math.pi * t)
        np.testing.assert_allclose(d.scalar(t), (v, v), atol=1e-15)


def test_step_disturbance_switches_on_and_off():
    d = make_disturbance(DisturbanceConfig(kind="step", magnitude=(3.0, -2.0), t_on=1.0, t_off=1.5))
    assert d.scalar(0.999) == (0.0, 0.0)
    assert d.scalar(1.0) == (3.0, -2.0) and d.scalar(1.49) == (3.0, -2.0)
    assert d.scalar(1.5) == (0.0, 0.0)
    d.set_params(np.zeros((3, 0)))
    np.testing.assert_array_equal(d.batch(np.array([0.5, 1.2, 2.0])), [[0, 0], [3, -2], [0, 0]])


def test_random_disturbance_is_seeded_bounded_and_batch_equals_scalar():
    cfg = DisturbanceConfig(kind="random", amplitude=(2.0, 1.0), n_components=4, max_frequency=3.0)
    d = make_disturbance(cfg)
    p1, p2 = d.sample(np.random.default_rng(5)), d.sample(np.random.default_rng(5))
    np.testing.assert_array_equal(p1, p2)
    assert not np.array_equal(p1, d.sample(np.random.default_rng(6)))
    d.set_params(p1)
    t = np.linspace(0, 5, 200)
    vals = np.array([d.scalar(ti) for ti in t])
    assert np.all(np.abs(vals[:, 0]) <= 4 * 2.0) and np.all(np.abs(vals[:, 1]) <= 4 * 1.0)
    d.set_params(np.stack([p1] * len(t)))
    np.testing.assert_allclose(d.batch(t), vals, atol=1e-13)


def test_env_step_disturbance_moves_the_arm():
    a = np.zeros(2, np.float32)
    finals = []
    for kind in ("none", "step"):
        env = gym.make("TwoLinkTracking-v0", horizon=0.3,
                       disturbance={"kind": kind, "magnitude": [20.0, 20.0], "t_on": 0.1})
        env.reset(seed=0)
        for _ in range(300):
            *_, info = env.step(a)
        finals.append(info["q"])
        if kind == "step":
            np.testing.assert_allclose(info["disturbance"], [20.0, 20.0])
    assert np.abs(finals[0] - finals[1]).max() > 1e-3


@pytest.mark.parametrize("kw,match", [
    (dict(kind="step", t_on=2.0, t_off=1.0), "t_off"),
    (dict(kind="random", n_components=0), "n_components"),
    (dict(kind="random", max_frequency=0.0), "max_frequency"),
])
def test_disturbance_config_errors(kw, match):
    with pytest.raises(ConfigError, match=match):
        DisturbanceConfig(**kw)


def test_noise_config():
    assert not NoiseConfig().enabled and NoiseConfig(sigma_dq=(0.0, 0.1)).enabled
    with pytest.raises(ConfigError, match="sigma_dq"):
        NoiseConfig(sigma_dq=(-1.0, 0.0))


# --- the reference families: sampled parameter sets, declared limits, derivatives, scalar = batch ------
FAMILIES = ("sine", "point-to-point", "multisine", "waypoints", "chirp", "circle", "figure-eight")


def _path_config(kind: str, rng: np.random.Generator) -> ReferenceConfig:
    """A circle or figure-eight inside the admissible annulus of random link lengths."""
    from smc_gym.references import SIN_Q2_MIN

    l1, l2 = rng.uniform(0.5, 1.2), rng.uniform(0.4, 1.2)
    cm = math.sqrt(1 - SIN_Q2_MIN**2)
    lo, hi = math.sqrt(l1**2 + l2**2 - 2 * l1 * l2 * cm), math.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * cm)
    radius = rng.uniform(0.05, 0.45) * (hi - lo)
    dist = rng.uniform(lo + radius, hi - radius)
    ang = rng.uniform(-math.pi, math.pi)
    return ReferenceConfig(kind=kind, center=(dist * math.cos(ang), dist * math.sin(ang)), radius=radius,
                           speed=rng.uniform(0.05, 1.5), elbow=int(rng.choice([-1, 1])), link_lengths=(l1, l2))


def random_reference(kind: str, rng: np.random.Generator) -> ReferenceConfig:
    """A random valid parameter set of family ``kind``."""
    pair = lambda lo, hi: tuple(rng.uniform(lo, hi, 2).tolist())  # noqa: E731
    if kind in ("circle", "figure-eight"):
        return _path_config(kind, rng)
    common = {"amplitude": pair(-1.5, 1.5), "offset": pair(-1.0, 1.0), "seed": int(rng.integers(0, 2**32))}
    if kind == "sine":
        return ReferenceConfig(kind=kind, omega=pair(-6.0, 6.0), phase=pair(-4.0, 4.0), **common)
    if kind == "point-to-point":
        return ReferenceConfig(kind=kind, start=pair(-2, 2), goal=pair(-2, 2), duration=rng.uniform(0.2, 4.0))
    if kind == "multisine":
        lo = rng.uniform(0.05, 1.0)
        return ReferenceConfig(kind=kind, components=int(rng.integers(1, 12)), band=(lo, lo + rng.uniform(0, 2.0)),
                               **common)
    if kind == "waypoints":
        return ReferenceConfig(kind=kind, waypoints=int(rng.integers(2, 9)), duration=rng.uniform(0.3, 3.0),
                               dwell=rng.uniform(0.0, 1.0), **common)
    f0, f1 = rng.uniform(0.0, 2.0, 2)
    return ReferenceConfig(kind=kind, band=(f0, f1), duration=rng.uniform(1.0, 8.0), phase=pair(-4, 4), **common)


def _sampled(kind: str, n: int = 40):
    rng = np.random.default_rng(1000 + FAMILIES.index(kind))
    return [make_reference(random_reference(kind, rng)) for _ in range(n)]


def _kinks(ref) -> list[float]:
    """Times where ddq_d may jump (the chirp's sweep start and end)."""
    return [0.0, ref.T] if hasattr(ref, "k") else []


@pytest.mark.parametrize("kind", FAMILIES)
def test_family_derivatives_match_central_differences(kind):
    h = 1e-5
    for ref in _sampled(kind):
        lim = ref.limits
        t = np.linspace(0.013, 11.0, 401)
        t = t[np.all([np.abs(t - k) > 4 * h for k in _kinks(ref)], axis=0)] if _kinks(ref) else t
        q_lo, dq_lo, _ = ref.batch(t - h)
        q_hi, dq_hi, _ = ref.batch(t + h)
        _, dq, ddq = ref.batch(t)
        np.testing.assert_allclose((q_hi - q_lo) / (2 * h), dq, rtol=0, atol=1e-6 * (1 + max(lim.ddq_max)))
        np.testing.assert_allclose((dq_hi - dq_lo) / (2 * h), ddq, rtol=0, atol=1e-6 * (1 + max(lim.ddq_max))**1.5)


@pytest.mark.parametrize("kind", FAMILIES)
def test_family_keeps_its_declared_limits(kind):
    t = np.linspace(0.0, 30.0, 30_001)
    for ref in _sampled(kind):
        q, dq, ddq = ref.batch(t)
        lim = ref.limits
        tol = 1e-9
        assert np.all(q >= np.array(lim.q_low) - tol) and np.all(q <= np.array(lim.q_high) + tol)
        assert np.all(np.abs(dq) <= np.array(lim.dq_max) + tol)
        assert np.all(np.abs(ddq) <= np.array(lim.ddq_max) + tol)
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(ddq))


@pytest.mark.parametrize("kind", FAMILIES)
def test_family_scalar_equals_batch(kind):
    t = np.linspace(0.0, 12.0, 97)
    for ref in _sampled(kind, 10):
        q, dq, ddq = ref.batch(t)
        for i, ti in enumerate(t):
            np.testing.assert_allclose(ref.scalar(float(ti)), [*q[i], *dq[i], *ddq[i]], rtol=1e-14, atol=1e-14)
            assert all(type(v) is float for v in ref.scalar(float(ti)))


@pytest.mark.parametrize("kind", ["circle", "figure-eight"])
def test_paths_follow_the_end_effector_curve(kind):
    """Forward kinematics of q_d is the declared curve, on the declared elbow branch."""
    for ref in _sampled(kind, 20):
        t = np.linspace(0.0, 10.0, 501)
        q, _, _ = ref.batch(t)
        x = ref.l1 * np.cos(q[:, 0]) + ref.l2 * np.cos(q.sum(1))
        y = ref.l1 * np.sin(q[:, 0]) + ref.l2 * np.sin(q.sum(1))
        curve, _, _ = ref._path(ref.rate * t)
        np.testing.assert_allclose(np.stack((x, y), 1), curve, atol=1e-12)
        assert np.all(np.sign(q[:, 1]) == ref.elbow)
        assert np.all(np.abs(np.diff(q[:, 0])) < 0.1)  # q1 continuous (no wrap at +-pi)


def test_seeded_families_are_reproducible_and_seed_dependent():
    for kind in ("multisine", "waypoints"):
        a, b = (make_reference(ReferenceConfig(kind=kind, seed=s)) for s in (3, 3))
        c = make_reference(ReferenceConfig(kind=kind, seed=4))
        t = np.linspace(0, 10, 50)
        np.testing.assert_array_equal(a.batch(t)[0], b.batch(t)[0])
        assert not np.allclose(a.batch(t)[0], c.batch(t)[0])


def test_chirp_sweeps_its_band():
    ref = make_reference(ReferenceConfig(kind="chirp", band=(0.5, 2.0), duration=4.0, amplitude=(1, 1),
                                         phase=(0, 0)))
    # instantaneous frequency dphi/dt / 2 pi from the exact derivatives at zero crossings of q_d
    for t, f in ((0.0, 0.5), (2.0, 1.25), (4.0, 2.0), (7.0, 2.0)):
        q, dq, _ = ref.batch(np.array([t]))
        # q = sin phi, dq = cos phi dphi: dphi = hypot(dq, q'') is not exact; use dq / cos phi
        phi = np.arcsin(np.clip(q[0, 0], -1, 1))
        if abs(math.cos(phi)) > 0.2:
            assert abs(abs(dq[0, 0] / math.cos(phi)) / (2 * math.pi) - f) < 1e-9


@pytest.mark.parametrize("data, match", [
    ({"kind": "multisine", "band": [0.0, 1.0]}, "multisine needs 0 < low"),
    ({"kind": "multisine", "band": [1.0, 200.0]}, r"band: 200.0 in \[1.0, 200.0\] is out of range; allowed: 0 <= band <= 100"),
    ({"kind": "multisine", "components": 0}, r"components: 0 is out of range; allowed: 1 <= components <= 64"),
    ({"kind": "waypoints", "waypoints": 1}, r"waypoints: 1 is out of range; allowed: 2 <= waypoints <= 1000"),
    ({"kind": "waypoints", "dwell": -1.0}, r"dwell: -1.0 is out of range; allowed: 0 <= dwell"),
    ({"kind": "circle", "center": [1.7, 0.0], "radius": 0.3}, "allowed within"),
    ({"kind": "figure-eight", "center": [0.1, 0.0], "radius": 0.05}, "allowed within"),
    ({"kind": "circle", "elbow": 0}, r"elbow=0: allowed -1 \(q2 < 0\) or 1"),
    ({"kind": "chirp", "seed": -1}, r"seed: -1 is out of range; allowed: 0 <= seed"),
])
def test_family_config_errors(data, match):
    from smc_gym.config_io import from_mapping

    with pytest.raises(ConfigError, match=match):
        from_mapping(ReferenceConfig, data, "reference")


@pytest.mark.parametrize("kind", FAMILIES)
def test_every_family_runs_in_both_envs(kind):
    """Row 0 of the vector env equals the single env on every family (reference through the scenario)."""
    cfg = random_reference(kind, np.random.default_rng(7))
    import dataclasses

    ref = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(cfg).items()}
    env = gym.make("TwoLinkTracking-v0", horizon=0.02, reference=ref)
    venv = gym.make_vec("TwoLinkTracking-v0", num_envs=2, vectorization_mode="vector_entry_point", horizon=0.02,
                        reference=ref)
    o1, _ = env.reset(seed=0)
    o2, _ = venv.reset(seed=0)
    np.testing.assert_allclose(o2[0], o1, atol=1e-12)
    for _ in range(5):
        o1, *_ = env.step(np.array([0.01, -0.01], np.float32))
        o2, *_ = venv.step(np.tile(np.array([0.01, -0.01], np.float32), (2, 1)))
        np.testing.assert_allclose(o2[0], o1, atol=1e-12)
