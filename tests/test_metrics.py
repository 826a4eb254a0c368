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


def _random_batch(T, N, seed=1):
    rng = np.random.default_rng(seed)
    return (rng.normal(0, 0.01, (T, N, 2)), rng.normal(0, 10, (T, N, 2)),
            np.clip(rng.normal(0, 1, (T, N, 2)), -1, 1))


def _direct(e, tau, a, dt, thr_deg):
    """Every metric of one row from the (T, 2) array functions: the reference the stream must equal."""
    return {"rmse_deg": m.rmse_deg(e), "aae_deg": m.aae_deg(e), "settling_time_s": m.settling_time(e, dt, np.radians(thr_deg)),
            "max_err_2nd_half_deg": m.max_error_second_half_deg(e), "rmse_2nd_half_deg": m.rmse_second_half_deg(e),
            "control_effort_N2m2s": m.control_effort(tau, dt), "chattering_Nm": m.chattering(tau),
            "saturation_frac": m.saturation_fraction(a), "max_torque_Nm": np.abs(tau).max(axis=0)}


def test_stream_equals_direct_definitions_across_chunks():
    # T spans several chunks and ends mid-chunk; rows end early at chunk edges and inside chunks
    C = m.CHUNK_STEPS
    T = 3 * C + 17
    e, tau, a = _random_batch(T, 6)
    e[:, 2] *= 30.0  # joint errors above the settling band until late
    n = np.array([T, 1, C, C + 1, 2 * C + 5, T - 1])
    out = m.episode_metrics(e, tau, a, 0.01, n_steps=n, settle_threshold_deg=0.5)
    assert set(out) == {x.column for x in m.METRICS}
    for i, ni in enumerate(n):
        ref = _direct(e[:ni, i], tau[:ni, i], a[:ni, i], 0.01, 0.5)
        for col, v in ref.items():
            np.testing.assert_allclose(out[col][i], v, rtol=1e-12, atol=0, err_msg=f"{col} row {i} n={ni}")


def test_stream_marks_rows_ended_early_and_a_rerun_with_known_lengths_is_exact():
    C = m.CHUNK_STEPS
    T = 4 * C
    e, tau, a = _random_batch(T, 4, seed=2)
    # row 0 runs to T; row 1 ends inside the first chunk (its 2nd half there too); row 2 ends in chunk 3
    # with its 2nd half starting in chunk 1 (not exact); row 3 ends at T - 1 (2nd half from T // 2 - 1)
    ends = {1: 100, 2: 3 * C + 10, 3: T - 1}
    s = m.MetricStream(4, T, 0.01)
    for k in range(T):
        s.push(e[k], tau[k], a[k], ended=np.array([k + 1 == ends.get(i) for i in range(4)]))
    out = s.result()
    assert s.n.tolist() == [T, 100, 3 * C + 10, T - 1]
    assert s.exact.tolist() == [True, True, False, False]
    for i in (0, 1):  # exact rows: every metric equals the direct definitions
        ni = s.n[i]
        for col, v in _direct(e[:ni, i], tau[:ni, i], a[:ni, i], 0.01, 0.5).items():
            np.testing.assert_allclose(out[col][i], v, rtol=1e-12, err_msg=col)
    for i in (2, 3):  # inexact rows: the episode-wide metrics are still right, the 2nd-half ones are not
        ni = s.n[i]
        ref = _direct(e[:ni, i], tau[:ni, i], a[:ni, i], 0.01, 0.5)
        np.testing.assert_allclose(out["rmse_deg"][i], ref["rmse_deg"], rtol=1e-12)
        np.testing.assert_allclose(out["chattering_Nm"][i], ref["chattering_Nm"], rtol=1e-12)
        assert not np.allclose(out["rmse_2nd_half_deg"][i], ref["rmse_2nd_half_deg"], rtol=1e-9)
    rerun = m.MetricStream(4, T, 0.01, n_steps=s.n)
    rerun.push_block(e, tau, a)
    fixed = rerun.result()
    for i in (2, 3):
        ni = s.n[i]
        for col, v in _direct(e[:ni, i], tau[:ni, i], a[:ni, i], 0.01, 0.5).items():
            np.testing.assert_allclose(fixed[col][i], v, rtol=1e-12, err_msg=col)


def test_stream_refuses_steps_beyond_the_horizon():
    s = m.MetricStream(1, 2, 0.1)
    s.push(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)))
    s.push(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="horizon"):
        s.push(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)))


# --- the registry reaches every report ------------------------------------------------------------------

#: a metric added to the registry the way docs/contributing.md says (one entry), to show the reports follow it
EXTRA = m.Metric("peak_e_test_deg", "deg", "peak e (test)", "max |e| over the episode (a test-only entry)",
                 m.Peak(lambda c: np.abs(c.e), np.degrees), table="further")


@pytest.fixture(params=["registry", "registry+1"])
def registry(request, monkeypatch):
    """The shipped METRICS, and the same with one more entry (so that a report hard-coding its columns fails)."""
    if request.param == "registry+1":
        monkeypatch.setattr(m, "METRICS", (*m.METRICS, EXTRA))
    return m.METRICS


def test_every_metric_reaches_results_csv_and_leaderboard_md(registry, tmp_path):
    import csv

    from smc_gym import evaluate

    out = tmp_path / "board"
    assert evaluate.main(["--controllers", "proposed", "--scenarios", "case1", "--horizon", "0.03", "--seeds", "1",
                          "--jobs", "1", "--no-figures", "--quiet", "--out", str(out)]) == 0
    with open(out / "results.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert [c for c in header if c in {x.column for x in registry}] == [x.column for x in registry]
    board = (out / "leaderboard.md").read_text()
    for x in registry:
        assert (f"| {x.label} j1 [" in board) == (x.table != ""), x.column  # table "": results.csv only
        assert f"`{x.column}`" in board, x.column  # the column glossary


def test_every_metric_reaches_robustness_csv(registry, tmp_path):
    import csv

    from smc_gym import robustness

    out = tmp_path / "rob"
    assert robustness.main(["--controllers", "proposed", "--param", "disturbance_scale", "--values", "0,1",
                            "--horizon", "0.03", "--seeds", "1", "--quiet", "--out", str(out)]) == 0
    with open(out / "robustness.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert {x.column for x in registry} <= set(header), sorted({x.column for x in registry} - set(header))
