"""smc_gym.paper.fit (``python -m smc_gym.paper_fit``): the scoring on synthetic tables with known answers
(the paper check's), the closed loop of the shipped scenario table1-radians, the per-row noise scale
against the env's own noise, and the CLI."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

import smc_gym
from smc_gym import paper_fit
from smc_gym.paper import claims
from smc_gym.paper import fit as pf
from smc_gym.paper import fit_grid
from smc_gym.paper import zhang2022
from smc_gym.config_io import ConfigError
from smc_gym.metrics import aae_deg, rmse_deg
from smc_gym.scenarios import load_scenario

R2D = 180.0 / math.pi


def _paper() -> np.ndarray:
    t = pf.paper_table1()
    return np.array([t[c] for c in pf.CONTROLLERS], dtype=float)  # (4, 2, 2)


# --- score -------------------------------------------------------------------------------------------
def test_score_known_answer_and_flip():
    p = _paper()
    table = np.stack([p, p * R2D, p * R2D * 1.1])  # as labelled; as radians; radians 10% high everywhere
    rad = pf.score(table, pf.paper_table1(), "radians")
    np.testing.assert_allclose(rad.worst_ratio, 0.0, atol=1e-12)  # uniform scalings keep every ratio
    np.testing.assert_allclose(rad.worst_value, [1 - 1 / R2D, 0.0, 0.1], atol=1e-12)
    assert pf.rank_order(rad).tolist() == [1, 2, 0]
    deg = pf.score(table, pf.paper_table1(), "degrees")
    np.testing.assert_allclose(deg.worst, [0.0, R2D - 1, 1.1 * R2D - 1], atol=1e-12)
    assert pf.rank_order(deg).tolist() == [0, 1, 2]
    # 30% on proposed's RMSE of joint 1: value 0.3, the three ratios over it 1 - 1/1.3; setting 2 now wins
    table[1, 0, 0, 0] *= 1.3
    rad = pf.score(table, pf.paper_table1(), "radians")
    assert rad.worst_value[1] == pytest.approx(0.3)
    assert rad.worst_ratio[1] == pytest.approx(1 - 1 / 1.3)
    np.testing.assert_allclose(rad.ratio_dev[1, :, 0, 0], 1 - 1 / 1.3)
    assert rad.ratio_dev[1, :, 1].max() == pytest.approx(0.0, abs=1e-12)
    assert pf.rank_order(rad).tolist() == [2, 1, 0]


def test_score_ratio_deviation_reading_free_and_mapping_input():
    p = _paper()
    m = p * R2D
    m[2, 1, 1] *= 0.8  # controller 3, AAE joint 2
    as_map = {c: m[i].tolist() for i, c in enumerate(pf.CONTROLLERS)}
    rad, deg = pf.score(as_map, pf.paper_table1(), "radians"), pf.score(m, pf.paper_table1(), "degrees")
    assert rad.worst_ratio == pytest.approx(0.2) and deg.worst_ratio == pytest.approx(0.2)
    assert rad.worst == pytest.approx(0.2)


def test_score_non_finite_is_inf_and_last():
    p = _paper() * R2D
    table = np.stack([p * 1.5, p])
    table[1, 3, 0, 1] = np.nan  # a failed setting
    s = pf.score(table, pf.paper_table1(), "radians")
    assert np.isinf(s.worst[1]) and np.isfinite(s.worst[0])
    assert pf.rank_order(s).tolist() == [0, 1]


@pytest.mark.parametrize("args, match", [
    ((np.ones((4, 2, 2)), "furlongs"), "reading='furlongs'"),
    ((np.ones((3, 2, 2)), "radians"), "shape"),
    (({"proposed": ((1, 1), (1, 1))}, "radians"), "missing controller 'controller2'"),
])
def test_score_bad_input(args, match):
    with pytest.raises(ConfigError, match=match):
        pf.score(args[0], pf.paper_table1(), args[1])


def test_grid_validation():
    with pytest.raises(ConfigError, match=r"grid\.arms"):
        pf.Grid(arms=("granite",))
    with pytest.raises(ConfigError, match=r"grid\.horizons"):
        pf.Grid(horizons=())
    assert pf.QUICK_GRID.n_settings == 8


@pytest.mark.parametrize("grid", [pf.DEFAULT_GRID, pf.QUICK_GRID], ids=["default", "quick"])
def test_grids_hold_the_table1_radians_setting(grid):
    ref = pf.reference_setting()
    assert ref == {"arm": "unit", "mass_scale": 1.0, "e0_1": pytest.approx(1.5), "e0_2": pytest.approx(-1.5),
                   "rate": "rest", "sigma_q": 1e-3, "sigma_dq": 1e-2, "horizon_s": 4.0, "window": "whole"}
    assert ref["arm"] in grid.arms and ref["mass_scale"] in grid.mass_scales and ref["rate"] in grid.rates
    assert any(np.isclose(ref["e0_1"], v) for v in grid.e0_1) and any(np.isclose(ref["e0_2"], v) for v in grid.e0_2)
    assert (ref["sigma_q"], ref["sigma_dq"]) in grid.noise and ref["horizon_s"] in grid.horizons
    assert ref["window"] in grid.windows


# --- the closed loop ---------------------------------------------------------------------------------
def test_closed_loop_streaming_sums_equal_the_metrics_module():
    """closed_loop's per-step sums against smc_gym.metrics on a stored trace (single env, 0.3 s)."""
    sc = load_scenario("table1-radians", horizon=0.3)
    got = pf.closed_loop(sc, seeds=[3])[0]  # (4, 2, 2)
    env = gym.make("TwoLinkTracking-v0", scenario=sc)
    for i, c in enumerate(pf.CONTROLLERS):
        policy = smc_gym.make_policy(c, env)
        obs, _ = env.reset(seed=3)
        state, E = None, []
        for _ in range(sc.max_steps):
            action, state = policy.predict(obs, state)
            obs, _, _, _, info = env.step(action)
            E.append(info["tracking_error"])
        np.testing.assert_allclose(got[i, 0], rmse_deg(np.array(E)), rtol=1e-9)
        np.testing.assert_allclose(got[i, 1], aae_deg(np.array(E)), rtol=1e-9)


def test_noise_scale_equals_the_envs_own_noise():
    """A row with noise scale v on case2 sees what an env with sigma v x case2 sees (same seed)."""
    base = load_scenario("case2", arm="unit")
    windows = [(0, 150), (75, 150)]
    q0, dq0, seeds = np.array([[1.0, 0.0], [0.3, 1.2]]), np.zeros((2, 2)), np.array([4, 7])
    m, _ = fit_grid._run(base, q0, dq0, seeds, np.array([3.0, 0.0]), windows)
    loud = base.with_overrides(noise={"sigma_q": [3e-3, 3e-3], "sigma_dq": [3e-2, 3e-2]})
    quiet = base.with_overrides(noise={"sigma_q": [0.0, 0.0], "sigma_dq": [0.0, 0.0]})
    for row, sc in enumerate((loud, quiet)):
        want, _ = fit_grid._run(sc, q0[row:row + 1], dq0[row:row + 1], seeds[row:row + 1], None, windows)
        np.testing.assert_allclose(m[:, :, :, row], want[:, :, :, 0], rtol=1e-9)
    assert not np.allclose(m[1, :, 0, 0], m[1, :, 0, 1])  # the noise level matters at all


def test_a_noise_level_the_env_cannot_scale_to_is_refused():
    with pytest.raises(ConfigError, match=r"grid\.noise \(0\.001, 0\.5\): allowed: multiples of"):
        fit_grid._rows(pf.Grid(noise=((1e-3, 0.5),)), np.zeros(2), load_scenario("case2").noise.scale())


def test_the_paper_table_is_zhang2022s_and_the_scoring_the_paper_checks():
    """The preferred import works (it was PAPER_TABLE1, absent from zhang2022, behind a fallback), and the
    search scores a table exactly as the paper check's Table 1 reading does."""
    assert pf.paper_table1() is zhang2022.TABLE1 and pf.CONTROLLERS == tuple(zhang2022.CONTROLLERS)
    m = np.random.default_rng(1).uniform(5, 30, (4, 2, 2))
    s = pf.score(m, pf.paper_table1(), "radians")
    value, ratio = claims.table1_deviations(m, claims.table1_array() * zhang2022.RADIANS_TO_DEG)
    np.testing.assert_array_equal(s.value_dev, value)
    np.testing.assert_array_equal(s.ratio_dev, ratio)
    assert paper_fit.main is pf.main  # python -m smc_gym.paper_fit: the documented command


def test_failed_rows_mark_the_setting_and_rank_it_last(tmp_path, monkeypatch):
    # from rest the joints stay below 2 rad/s in 0.3 s; "matched" starts at dq_d(0) = [3, 0] rad/s, beyond
    # the limit: the env refuses that start, and the setting fails at step 0
    (tmp_path / "slow.yaml").write_text("extends: case2\nmax_joint_speed: 2.5\n")
    monkeypatch.setattr(fit_grid, "BASE_SCENARIO", str(tmp_path / "slow.yaml"))
    grid = pf.Grid(arms=("unit",), mass_scales=(1.0,), e0_1=(1.5,), e0_2=(0.0,), rates=("matched", "rest"),
                   noise=((0.0, 0.0),), seeds=1, horizons=(0.3,), windows=("whole",))
    df = pf.fit(grid, jobs=1)
    rad = df[df["reading"] == "radians"]
    assert rad["rate"].tolist() == ["rest", "matched"] and rad["failed"].tolist() == [False, True]
    assert np.isfinite(rad["score"].iloc[0]) and np.isinf(rad["score"].iloc[1])


@pytest.fixture(scope="module")
def table1_radians_seed0():
    return pf.closed_loop("table1-radians", seeds=[0])[0]


def test_table1_radians_closed_loop_numbers(table1_radians_seed0):
    """The shipped scenario reproduces Table 1 read as radians (seed 0, the whole 4 s episode)."""
    m = table1_radians_seed0
    # proposed, to the printed precision (deg)
    assert np.round(m[0], 2).tolist() == [[19.07, 21.45], [7.75, 10.52]]
    s = pf.score(m, pf.paper_table1(), "radians")
    assert s.worst_value <= 0.20 and s.worst_ratio <= 0.10  # issue 13, "Done means"
    assert pf.score(m, pf.paper_table1(), "degrees").worst_value > 10  # as labelled: off by far


# --- the CLI -----------------------------------------------------------------------------------------
def test_cli_quick_ranks_table1_radians_first(tmp_path, capsys, table1_radians_seed0):
    out = tmp_path / "fit"
    assert pf.main(["--quick", "--out", str(out), "--top", "3", "--jobs", "1"]) == 0
    df = pd.read_csv(out / "paper_fit.csv")
    assert (out / "paper_fit.csv").read_text().splitlines()[0].startswith("reading,rank,score,")
    assert len(df) == 2 * pf.QUICK_GRID.n_settings and set(df["reading"]) == set(pf.READINGS)
    rad = df[df["reading"] == "radians"].sort_values("rank")
    best = rad.iloc[0]
    assert (best["arm"], best["e0_1"], best["e0_2"], best["rate"], best["horizon_s"], best["window"]) == \
        ("unit", 1.5, -1.5, "rest", 4.0, "whole")
    # the grid's setting is the shipped scenario: the same closed loop, to the CSV's 8 digits
    got = best[list(pf.MEASURED_COLUMNS)].to_numpy(float).reshape(4, 2, 2)
    np.testing.assert_allclose(got, table1_radians_seed0, rtol=1e-7)
    assert best["q0_1"] == pytest.approx(1.5) and best["q0_2"] == pytest.approx(-0.5)
    assert not list(out.glob(".*tmp"))  # no temp files left
    md = (out / "paper_fit.md").read_text()
    assert "Scenario `table1-radians`" in md and "rank 1 of 8" in md
    assert "## Reading: degrees" in md and "wall time" not in md  # byte-identical reruns: timing goes to stderr


@pytest.mark.parametrize("argv, match", [
    (["--top", "0"], "--top 0"),
    (["--jobs", "0"], "--jobs 0"),
    (["--bogus"], "unrecognized arguments: --bogus"),
    (["--top", "x"], "invalid int value"),
])
def test_cli_bad_input_exits_2_with_one_line(argv, match, capsys, tmp_path):
    assert pf.main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err and err.startswith("error: ")


def test_cli_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("")
    assert pf.main(["--quick", "--out", str(f)]) == 2
    assert "is not a folder" in capsys.readouterr().err
