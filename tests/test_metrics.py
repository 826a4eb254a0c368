"""Metrics against hand-computed values on synthetic errors, torques and actions."""
import math

import numpy as np
import pytest

from smc_gym import metrics as m


def rad(x):
    return np.radians(np.asarray(x, dtype=np.float64))


def test_rmse_and_aae_eq58_59():
    # joint 1: 3, -4, 0, 0 deg -> RMSE sqrt(25/4) = 2.5, AAE 7/4 = 1.75
    # joint 2: 1, 1, 1, 1 deg -> RMSE 1, AAE 1
    e = rad([[3, 1], [-4, 1], [0, 1], [0, 1]])
    np.testing.assert_allclose(m.rmse_deg(e), [2.5, 1.0], rtol=1e-12)
    np.testing.assert_allclose(m.aae_deg(e), [1.75, 1.0], rtol=1e-12)


def test_settling_time_last_exceedance():
    dt = 0.1
    # samples at t = 0.1 .. 0.7; last |e| >= 0.5 deg is sample 4 (t = 0.5 s)
    e = rad([5, 3, 0.1, 0.2, 0.6, 0.1, -0.1])
    assert m.settling_time(e, dt, np.radians(0.5)) == pytest.approx(0.5)
    # a sign change does not matter, and exactly at the threshold counts as outside the band
    e = rad([-5, -0.5, 0.4, 0.4])
    assert m.settling_time(e, dt, np.radians(0.5)) == pytest.approx(0.2)
    # never outside: 0; outside at the last sample: not settled (inf)
    assert m.settling_time(rad([0.1, 0.2]), dt, np.radians(0.5)) == 0.0
    assert m.settling_time(rad([0.1, 0.7]), dt, np.radians(0.5)) == math.inf


def test_settling_time_batched_axes():
    e = rad(np.array([[[1.0, 0.0]], [[0.0, 0.0]], [[0.0, 1.0]]]))  # (T=3, N=1, 2)
    np.testing.assert_allclose(m.settling_time(e, 0.01, np.radians(0.5)), [[0.01, np.inf]])


def test_max_error_second_half():
    e = rad([[9, 0], [9, 0], [9, 0], [1, -2], [-3, 0.5], [2, 0.1]])  # T = 6: samples 3, 4, 5
    np.testing.assert_allclose(m.max_error_second_half_deg(e), [3.0, 2.0], rtol=1e-12)
    # odd T = 5: samples 2, 3, 4
    np.testing.assert_allclose(m.max_error_second_half_deg(rad([[9], [9], [4], [1], [0]])), [4.0], rtol=1e-12)


def test_rmse_second_half():
    e = rad([[9], [9], [9], [3], [-4], [0]])  # T = 6: samples 3, 4, 5 -> sqrt(25 / 3)
    np.testing.assert_allclose(m.rmse_second_half_deg(e), [math.sqrt(25 / 3)], rtol=1e-12)


def test_control_effort_chattering_saturation():
    tau = np.array([[1.0, -2.0], [2.0, -2.0], [3.0, 2.0]])
    # sum tau^2 dt: (1 + 4 + 9) * 0.5 = 7; (4 + 4 + 4) * 0.5 = 6
    np.testing.assert_allclose(m.control_effort(tau, 0.5), [7.0, 6.0])
    # total variation: |2-1| + |3-2| = 2; 0 + 4 = 4
    np.testing.assert_allclose(m.chattering(tau), [2.0, 4.0])
    np.testing.assert_allclose(m.chattering(np.array([[1.0, 3.0, 2.0, 2.0]]).T), [3.0])
    assert m.chattering(np.array([[5.0, 5.0]])).tolist() == [0.0, 0.0]
    a = np.array([[1.0, 0.0], [-1.0, 0.0], [0.5, 0.0], [0.99, -1.0]])
    np.testing.assert_allclose(m.saturation_fraction(a), [0.5, 0.25])


def test_episode_metrics_full_and_early_termination():
    rng = np.random.default_rng(0)
    T, N = 50, 3
    e = rng.normal(0, 0.01, (T, N, 2))
    tau = rng.normal(0, 10, (T, N, 2))
    a = np.clip(rng.normal(0, 1, (T, N, 2)), -1, 1)
    n = np.array([T, 7, T])
    out = m.episode_metrics(e, tau, a, 0.01, n_steps=n, settle_threshold_deg=0.5)
    assert set(out) == {x.column for x in m.METRICS}
    for col, v in out.items():
        assert v.shape == (N, 2), col
    # full rows equal the direct reductions; the early row only sees its own 7 samples
    np.testing.assert_allclose(out["rmse_deg"][0], m.rmse_deg(e[:, 0]))
    np.testing.assert_allclose(out["rmse_deg"][1], m.rmse_deg(e[:7, 1]))
    np.testing.assert_allclose(out["aae_deg"][2], m.aae_deg(e[:, 2]))
    np.testing.assert_allclose(out["control_effort_N2m2s"][1], m.control_effort(tau[:7, 1], 0.01))
    np.testing.assert_allclose(out["chattering_Nm"][1], m.chattering(tau[:7, 1]))
    np.testing.assert_allclose(out["saturation_frac"][1], m.saturation_fraction(a[:7, 1]))
    np.testing.assert_allclose(out["max_err_2nd_half_deg"][1], m.max_error_second_half_deg(e[:7, 1]))
    np.testing.assert_allclose(out["rmse_2nd_half_deg"][1], m.rmse_second_half_deg(e[:7, 1]))
    np.testing.assert_allclose(out["settling_time_s"][0], m.settling_time(e[:, 0], 0.01, np.radians(0.5)))


def test_episode_metrics_hand_values():
    # one row, T = 4, dt = 0.5: e = 2, 1, 0.2, 0.1 deg on joint 1, 0 on joint 2
    e = rad(np.array([[2.0, 0.0], [1.0, 0.0], [0.2, 0.0], [0.1, 0.0]]))[:, None, :]
    tau = np.array([[4.0, 0.0], [2.0, 0.0], [2.0, 0.0], [0.0, 0.0]])[:, None, :]
    a = np.array([[1.0, 0.0], [0.5, 0.0], [0.5, 0.0], [0.0, 0.0]])[:, None, :]
    out = m.episode_metrics(e, tau, a, 0.5, settle_threshold_deg=0.5)
    assert out["rmse_deg"][0, 0] == pytest.approx(math.sqrt((4 + 1 + 0.04 + 0.01) / 4))
    assert out["aae_deg"][0, 0] == pytest.approx(3.3 / 4)
    assert out["settling_time_s"][0].tolist() == [pytest.approx(1.0), 0.0]  # last >= 0.5 deg: sample 1, t = 1.0 s
    assert out["max_err_2nd_half_deg"][0, 0] == pytest.approx(0.2)
    assert out["rmse_2nd_half_deg"][0, 0] == pytest.approx(math.sqrt((0.04 + 0.01) / 2))
    assert out["control_effort_N2m2s"][0, 0] == pytest.approx((16 + 4 + 4 + 0) * 0.5)
    assert out["chattering_Nm"][0, 0] == pytest.approx(2 + 0 + 2)
    assert out["saturation_frac"][0].tolist() == [0.25, 0.0]


def test_episode_metrics_rejects_bad_shapes():
    with pytest.raises(ValueError):
        m.episode_metrics(np.zeros((5, 2)), np.zeros((5, 2)), np.zeros((5, 2)), 0.1)
    with pytest.raises(ValueError):
        m.episode_metrics(np.zeros((5, 1, 2)), np.zeros((5, 1, 2)), np.zeros((5, 1, 2)), 0.1, n_steps=np.array([6]))
