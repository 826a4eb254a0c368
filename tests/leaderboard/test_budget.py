"""Bounded work (issue 14 item 6): the memory budget refuses a run that would not fit, before any work,
and Fig. 7 stays a few dozen lines and a band however many initial conditions a study has.

The figure tests build RunResult objects directly (no simulation); the CLI tests run the evaluator
in-process on plans that are only built, never run, except for one tiny run that passes the check.
"""
import matplotlib
import numpy as np
import pytest

from smc_gym import evaluate as ev
from smc_gym import metrics as m
from smc_gym import plots
from smc_gym.config_io import ConfigError
from smc_gym.leaderboard import budget
from smc_gym.leaderboard.plan import PlanRequest, build_plan
from smc_gym.leaderboard.run import RunResult


def _synthetic(n_ic: int, controller: str = "proposed", T: int = 400, dt: float = 0.01) -> RunResult:
    """A RunResult of ``n_ic`` initial conditions (one seed each) with smooth, distinct q(t); row 3 ends
    early (a failure), so the band must leave its later samples out."""
    rng = np.random.default_rng(0)
    q0 = rng.uniform(-2, 2, (n_ic, 2))
    t = (np.arange(T) + 1) * dt
    decay = np.exp(-t / 0.5)[None, :, None]
    qd = np.stack([np.sin(t), np.cos(t)], axis=1)[None]  # (1, T, 2)
    q = qd + (q0[:, None, :] - qd[:, :1]) * decay
    e = q - qd
    n_steps = np.full(n_ic, T)
    n_steps[3] = T // 4
    trace = {"t": t, "q": q, "e": e, "tau": np.zeros_like(q), "q_init": q0, "e_init": q0 - qd[0, 0],
             "v": None, "n_steps": n_steps}
    metrics = {"rmse_rad": np.zeros((n_ic, 2))}
    return RunResult("ic-study", controller, dt, T, np.arange(n_ic), np.arange(n_ic), q0, np.full(n_ic, np.nan),
                     metrics, n_steps, [""] * n_ic, np.arange(n_ic), trace)


@pytest.fixture
def captured(monkeypatch):
    """The figures that plots would save, kept open for inspection instead of written."""
    figs = []
    monkeypatch.setattr(plots, "_save", lambda fig, folder, name, written: (figs.append(fig), written.append(name)))
    yield figs
    import matplotlib.pyplot as plt

    for f in figs:
        plt.close(f)


def _draw_fig7(results, captured):
    colors = plots.prepare(sorted({r.controller for r in results}))
    written = []
    plots.initial_conditions(results, colors, "ic-study", None, "fig7_initial_conditions.png", "cf. Fig. 7", written)
    assert written == ["fig7_initial_conditions.png"]
    (fig,) = captured
    return fig


def test_fig7_of_500_initial_conditions_is_at_most_24_lines_and_a_band(captured):
    fig = _draw_fig7([_synthetic(500), _synthetic(500, "baseline")], captured)
    for ax in fig.axes:
        lines = [ln for ln in ax.get_lines() if ln.get_label() not in ("median", "desired $q_d$")]
        assert 2 <= len(lines) <= plots.MAX_LINES  # the sampled runs only
        assert any(ln.get_label() == "median" for ln in ax.get_lines())
        bands = [c for c in ax.collections if isinstance(c, matplotlib.collections.PolyCollection)]
        assert len(bands) == 1
    (legend,) = fig.legends  # one legend, outside the panels
    assert len(legend.get_texts()) <= 4
    assert "24 of 500" in fig._suptitle.get_text()


def test_fig7_band_is_the_median_and_quantiles_of_every_row_and_skips_ended_rows():
    res = _synthetic(500)
    n_t = 101
    med, p10, p90 = plots._band(res, n_t, 1)
    series = np.concatenate([res.trace["q_init"][:, None, 1], res.trace["q"][:, :n_t - 1, 1]], axis=1)  # (R, n_t)
    series[3, res.trace["n_steps"][3] + 1:] = np.nan
    np.testing.assert_allclose(med, np.nanmedian(series, axis=0))
    np.testing.assert_allclose(p10, np.nanpercentile(series, 10, axis=0))
    np.testing.assert_allclose(p90, np.nanpercentile(series, 90, axis=0))


def test_fig7_band_in_blocks_equals_band_in_one_block(monkeypatch):
    res = _synthetic(300)
    whole = plots._band(res, 250, 0)
    monkeypatch.setattr(plots, "_CHUNK", 300 * 7)  # 7 samples per block: many blocks, a ragged last one
    np.testing.assert_array_equal(plots._band(res, 250, 0), whole)


def test_fig7_of_few_initial_conditions_keeps_one_labelled_line_each(captured):
    fig = _draw_fig7([_synthetic(5)], captured)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert sum(lbl.startswith("C") for lbl in labels) == 5 and "median" not in labels
    assert not [c for c in fig.axes[0].collections if isinstance(c, matplotlib.collections.PolyCollection)]


def test_sample_rows_is_deterministic_evenly_spaced_and_bounded():
    np.testing.assert_array_equal(plots.sample_rows(7), np.arange(7))
    rows = plots.sample_rows(200_000)
    assert len(rows) == plots.MAX_LINES and rows[0] == 0 and rows[-1] == 199_999
    np.testing.assert_array_equal(rows, plots.sample_rows(200_000))
    assert np.ptp(np.diff(rows)) <= 1


def _plan(seeds, horizon, controllers=("proposed",)):
    return build_plan(PlanRequest(("case1",), controllers, seeds, 0, horizon), notice=lambda m: None)


def test_estimate_scales_with_rows_and_steps_and_concurrent_jobs():
    small, more_seeds, longer = _plan(10, 0.5), _plan(20, 0.5), _plan(10, 1.0)
    base = budget.BASE_BYTES
    one = budget.estimate_bytes(small) - base
    # 10 more rows: 10 more streams and row states, whatever the horizon (the one trace row is unchanged)
    per_row = m.CHUNK_STEPS * 2 * 8 * budget.STREAM_ARRAYS + budget.ROW_STATE_BYTES
    assert budget.estimate_bytes(more_seeds) - budget.estimate_bytes(small) == 10 * per_row
    # twice the steps: only the trace (kept twice, in the batch and in the parent) doubles
    trace = budget._trace_bytes(small.jobs[0])
    assert budget._trace_bytes(longer.jobs[0]) == 2 * trace
    assert budget.estimate_bytes(longer) - budget.estimate_bytes(small) == 2 * trace
    assert budget.STREAM_ARRAYS >= 3  # at least the buffers of e, tau, a
    two = _plan(10, 0.5, ("proposed", "pid"))  # two equal jobs: with 2 workers both working sets at once
    assert budget.estimate_bytes(two, jobs=1) - base == one + trace
    assert budget.estimate_bytes(two, jobs=2) - base == 2 * one


def test_many_rows_of_a_long_horizon_fit_because_the_metrics_stream():
    # 1,000 seeds x 100 s of case1: 1e5 steps per row, one trace row. Keeping (T, N, 2) arrays would be
    # 3 x 1e8 samples x 16 B = 4.8 GB; the stream keeps CHUNK_STEPS per row
    plan = _plan(1000, 100.0)
    need = budget.estimate_bytes(plan) - budget.BASE_BYTES
    assert need < 0.2e9
    assert need > 1000 * m.CHUNK_STEPS * 3 * 16  # the streams are counted


def test_horizon_1e5_with_1000_seeds_is_refused_in_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(budget.ENV_VAR, raising=False)
    ran = []
    monkeypatch.setattr(ev, "run_all", lambda *a, **k: ran.append(1))
    out = tmp_path / "out"
    rc = ev.main(["--scenarios", "case1", "--controllers", "proposed", "--seeds", "1000", "--horizon", "1e5",
                  "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and not ran
    assert len(err) == 1 and "GB" in err[0] and "limit" in err[0] and "--horizon" in err[0] and "--seeds" in err[0]
    assert not (out / "results.csv").exists()


def test_a_normal_run_passes_the_check(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(budget.ENV_VAR, raising=False)
    rc = ev.main(["--scenarios", "case1", "--controllers", "proposed", "--seeds", "1", "--horizon", "0.02",
                  "--quiet", "--no-figures", "--jobs", "1", "--out", str(tmp_path / "out")])
    assert rc == 0, capsys.readouterr().err
    assert (tmp_path / "out" / "results.csv").exists()


def test_the_limit_comes_from_the_environment_variable(monkeypatch):
    plan = _plan(10, 0.5)
    need = budget.estimate_bytes(plan)
    monkeypatch.setenv(budget.ENV_VAR, str(need))
    assert budget.check(plan) == need
    monkeypatch.setenv(budget.ENV_VAR, str(need - 1))
    with pytest.raises(ConfigError, match=budget.ENV_VAR):
        budget.check(plan)


@pytest.mark.parametrize("value", ["abc", "0", "-5", "1.5e9"])
def test_a_bad_limit_is_a_one_line_error(monkeypatch, value):
    monkeypatch.setenv(budget.ENV_VAR, value)
    with pytest.raises(ConfigError, match="positive integer"):
        budget.limit_bytes()


def test_default_limit_is_a_fraction_of_available_memory(monkeypatch):
    monkeypatch.delenv(budget.ENV_VAR, raising=False)
    monkeypatch.setattr(budget, "_available_bytes", lambda: 10_000)
    assert budget.limit_bytes() == int(10_000 * budget.AVAILABLE_FRACTION)
    monkeypatch.setattr(budget, "_available_bytes", lambda: None)
    assert budget.limit_bytes() is None


def test_a_study_too_large_to_build_is_refused_before_any_env_is_built(tmp_path, capsys, monkeypatch):
    from smc_gym.leaderboard import plan as lp

    built = []
    make_env = lp.make_env
    monkeypatch.setattr(lp, "make_env", lambda *a, **k: built.append(a) or make_env(*a, **k))
    monkeypatch.setenv(budget.ENV_VAR, str(budget.BASE_BYTES + 1))  # no room for any batch
    rc = ev.main(["--scenarios", "case1", "--controllers", "proposed,pid", "--seeds", "5", "--quiet",
                  "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and budget.ENV_VAR in err[0]
    assert built == []
    monkeypatch.setenv(budget.ENV_VAR, str(10**12))  # the same study with room: envs are built
    lp.build_plan(PlanRequest(("case1",), ("proposed",), 1, 0, 0.01), notice=lambda m: None)
    assert built
