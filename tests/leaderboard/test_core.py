"""The generic leaderboard core on synthetic results: summary and rank, cells, escaping, plain CSVs, the
metric registry (one entry adds a column everywhere), the plan's seeds and rows. No simulation."""
import io
import math
import pickle
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from smc_gym import metrics as m
from smc_gym.leaderboard import plan as lp
from smc_gym.leaderboard import report as rp
from smc_gym.leaderboard.run import RunResult
from smc_gym.leaderboard.summary import find, rank, summarize
from smc_gym.scenarios import load_scenario


def result(controller="a", values=None, ic=(0, 0, -1), failure=None, scenario="s"):
    """A RunResult whose every metric is ``values`` (rows x 2; default rows 1, 2, 3 on both joints)."""
    ic = np.asarray(ic)
    n = len(ic)
    v = np.asarray(values if values is not None else [[i + 1.0, i + 1.0] for i in range(n)], dtype=np.float64)
    return RunResult(scenario, controller, 0.001, 10, np.arange(n), ic, np.zeros((n, 2)), np.where(ic < 0, 0.1, np.nan),
                     {mm.column: v.copy() for mm in m.METRICS}, np.full(n, 10), failure or [""] * n, np.array([0]),
                     {"t": np.arange(10) * 1e-3})


# --- summary and rank ---------------------------------------------------------------------------------
def test_summarize_over_leaderboard_rows_only():
    s = summarize(result(values=[[1.0, 3.0], [3.0, 5.0], [100.0, 100.0]]))  # row 3 is a sweep row
    assert s.n == 2
    np.testing.assert_allclose(s.mean["rmse_deg"], [2.0, 4.0])
    np.testing.assert_allclose(s.std["rmse_deg"], [math.sqrt(2), math.sqrt(2)])  # sample std, ddof 1
    assert s.score == pytest.approx(3.0)  # mean over runs of the mean of both joints: (2 + 4) / 2
    assert s.score_std == pytest.approx(math.sqrt(2))
    one = summarize(result(values=[[1.0, 3.0], [9.0, 9.0]], ic=(0, -1)))
    assert one.n == 1 and np.isnan(one.std["rmse_deg"]).all() and math.isnan(one.score_std)  # no fake spread


def test_summarize_counts_non_finite_values_and_terminations():
    s = summarize(result(values=[[1.0, math.inf], [2.0, 3.0]], ic=(0, 0), failure=["", "non-finite action"]))
    assert s.n_inf["settling_time_s"].tolist() == [0, 1]
    assert s.mean["settling_time_s"][1] == math.inf and np.isnan(s.std["settling_time_s"][1])
    assert s.n_terminated == 1 and "terminated early in 1/2 runs (non-finite action" in s.note
    sub = summarize(result(values=[[1.0, 2.0], [5.0, 6.0]], ic=(0, 1)), rows=np.array([1]))
    assert sub.n == 1 and sub.mean["aae_deg"].tolist() == [5.0, 6.0]


def test_rank_terminated_last_then_score_then_name():
    rs = [result("slow", [[5.0, 5.0]], ic=(0,)), result("broken", [[0.1, 0.1]], ic=(0,), failure=["x"]),
          result("b", [[1.0, 1.0]], ic=(0,)), result("a", [[1.0, 1.0]], ic=(0,)),
          result("other", [[1.0, 1.0]], ic=(0,), scenario="t")]
    ranked = rank(rs)
    assert [s.controller for s in ranked["s"]] == ["a", "b", "slow", "broken"]
    assert [s.controller for s in ranked["t"]] == ["other"]
    assert find(ranked, "s", "slow").score == 5.0 and find(ranked, "s", "nope") is None
    assert [s.controller for s in rank(ranked["s"])["s"]] == ["a", "b", "slow", "broken"]  # summaries too


# --- cells, escaping, CSV --------------------------------------------------------------------------------
def test_cells_single_run_has_no_spread():
    assert rp.cell(1.23456, math.nan, 1) == "1.2346"
    assert rp.cell(1.23456, 0.01, 5) == "1.2346 ± 0.0100"
    assert rp.cell(2.0, 1e-15, 5) == "2.0000 ± 0.0000"  # identical runs: rounding noise shown as 0
    assert rp.cell(math.inf, math.nan, 5, n_inf=2, inf_text="n.s.") == "n.s. (2/5)"
    assert rp.cell(math.inf, math.nan, 1) == "inf" and rp.fmt(math.nan) == "nan" and rp.fmt(-math.inf) == "-inf"


def test_md_escape_pipes_newlines_and_html():
    assert rp.md_escape("a|b") == "a\\|b"
    assert rp.md_escape("x\ny\r\nz").split(" ") == ["x", "y", "", "z"] and "\r" not in rp.md_escape("a\rb")
    assert rp.md_escape("<b>&</b>") == "&lt;b&gt;&amp;&lt;/b&gt;"
    table = rp.md_table(["h|1", "h2"], [["a|b", "<i>"]])
    assert table[0] == "| h\\|1 | h2 |" and table[2] == "| a\\|b | &lt;i&gt; |"


def test_csv_text_is_plain_and_quoted():
    text = rp.csv_text(["name", "v"], [['a,b "c"\nd', 1], ["plain", 2]])
    assert text.splitlines()[0] == "name,v"
    df = pd.read_csv(io.StringIO(text))
    assert df["name"].tolist() == ['a,b "c"\nd', "plain"] and df["v"].tolist() == [1, 2]


def test_portable_command_drops_machine_folders(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    home = str(Path.home())
    cmd = rp.portable_command("prog", ["--scenarios", f"{tmp_path}/a.yaml,case1", f"--config={home}/x", "--seed", "3"])
    assert cmd == "prog --scenarios a.yaml,case1 --config=~/x --seed 3"
    # the output folder is neutral: the same run into another folder records the same command
    assert rp.portable_command("prog", ["--out", str(tmp_path)]) == "prog --out DIR"
    assert rp.portable_command("prog", [f"--out={home}/x", "--quiet"]) == "prog --out=DIR --quiet"


# --- the metric registry: one entry adds a metric everywhere ------------------------------------------------------
def test_one_registry_entry_adds_a_metric_everywhere(monkeypatch):
    extra = m.Metric("peak_tau_Nm", "N m", "peak torque", "max |tau|", m.Peak(lambda c: np.abs(c.tau)), fmt="{:.1f}")
    monkeypatch.setattr(m, "METRICS", (*[x for x in m.METRICS if x.column != "max_torque_Nm"], extra))
    e = np.zeros((4, 1, 2))
    tau = np.array([1.0, -7.0, 2.0, 0.0])[:, None, None] * np.ones((4, 1, 2))
    out = m.episode_metrics(e, tau, np.zeros_like(e), 0.001)
    assert out["peak_tau_Nm"].tolist() == [[7.0, 7.0]] and "max_torque_Nm" not in out
    res = result(ic=(0, 0))
    assert "peak_tau_Nm" in rp.results_columns() and "peak_tau_Nm" in summarize(res).mean
    plan = lp.Plan(lp.PlanRequest(), [], ["a"], [], [], {"s": 2}, "0" * 64)
    header = rp.results_csv(plan, [res]).splitlines()[0].split(",")
    assert header.index("peak_tau_Nm") == len(m.METRICS) + 3
    tables = "\n".join(rp.scenario_tables([summarize(res)]))
    assert "peak torque j1 [N m]" in tables and "peak torque j2 [N m]" in tables
    assert m.metric("peak_tau_Nm") is extra


def test_metric_lookup_names_the_known_ones():
    with pytest.raises(KeyError, match="unknown metric 'nope'; known: rmse_deg"):
        m.metric("nope")


def test_registry_tables_and_formats():
    assert [x.column for x in m.METRICS if x.table == "main"] == ["rmse_deg", "aae_deg"]
    assert m.metric("settling_time_s").inf_text == "n.s."
    assert len({x.column for x in m.METRICS}) == len(m.METRICS)


# --- the plan's seeds and rows, the job spec -------------------------------------------------------------------
def test_seeds_for_command_line_then_scenario_then_default():
    case1, case2 = load_scenario("case1"), load_scenario("case2")
    assert lp.seeds_for(case1, None) == 1 and lp.seeds_for(case2, None) == lp.DEFAULT_SEEDS
    assert lp.seeds_for(case1, 3) == 3 and lp.seeds_for(case2, 3) == 3


def test_batch_rows_initial_condition_major_and_sweep_only_where_asked():
    ic = load_scenario("initial-conditions")
    ref0 = (np.array([0.0, 1.0]), np.array([3.0, 0.0]))
    seeds, icx, q0, dq0, sweep, trace = lp.batch_rows(ic, 2, 10, reference0=ref0)
    n_ic, n_sw = len(ic.evaluation.initial_conditions), len(lp.SWEEP_ERRORS)
    assert seeds.tolist() == list(range(10, 10 + 2 * n_ic + n_sw))
    assert icx[: 2 * n_ic].tolist() == [0, 0, 1, 1, 2, 2, 3, 3] and (icx[2 * n_ic:] == -1).all()
    np.testing.assert_allclose(q0[2 * n_ic:], ref0[0] + np.array(lp.SWEEP_ERRORS)[:, None])
    np.testing.assert_allclose(dq0[2 * n_ic:], np.tile(ref0[1], (n_sw, 1)))
    assert trace.tolist() == [0, 2, 4, 6] and np.isnan(sweep[: 2 * n_ic]).all()
    no_sweep = ic.with_overrides(evaluation={"settling_sweep": False})
    assert (lp.batch_rows(no_sweep, 2, 0, reference0=ref0)[1] >= 0).all()


def test_job_is_a_picklable_plain_spec():
    sc = load_scenario("case1", horizon=0.5)
    job = lp.Job(sc.to_dict(), "proposed", *lp.batch_rows(sc, 3, 0), 0.5)
    back = pickle.loads(pickle.dumps(job))
    assert back.key == ("case1", "proposed") and back.cost == 3 * 500
    assert back.scenario == sc.to_dict() and type(back.scenario) is dict


# --- training seeds: bootstrap, IQM, the plan's one job per seed, merged results ----------------------
from types import SimpleNamespace  # noqa: E402

from smc_gym.leaderboard.run import merge_seeds  # noqa: E402
from smc_gym.leaderboard.summary import bootstrap_ci, iqm  # noqa: E402


def test_bootstrap_ci_known_answers_and_determinism():
    assert bootstrap_ci([1.5, 1.5, 1.5]) == (1.5, 1.5)  # all equal: zero width
    x = [1.0, 2.0, 4.0, 8.0]
    lo, hi = bootstrap_ci(x)
    assert lo < np.mean(x) < hi and lo >= 1.0 and hi <= 8.0 and hi - lo > 1.0
    assert bootstrap_ci(x) == (lo, hi)  # seeded: the same interval every time
    assert bootstrap_ci([1.0, math.inf]) == (math.inf, math.inf)
    with pytest.raises(ValueError, match="no values"):
        bootstrap_ci([])


def test_iqm_drops_a_quarter_at_each_end():
    assert iqm([1.0, 2.0, 3.0, 4.0, 100.0]) == 3.0  # floor(5/4) = 1 dropped at each end
    assert iqm([0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 50.0, 90.0]) == 2.5  # 2 dropped at each end
    assert iqm([7.0, 1.0, 4.0]) == 4.0  # fewer than 4 values: the plain mean


def seeded(controller, train_seed, values, scenario="s"):
    r = result(controller, [*values, [99.0, 99.0]], ic=(0,) * len(values) + (-1,), scenario=scenario)
    r.train_seed = np.full(len(r.seeds), train_seed)
    r.metrics["max_torque_Nm"] = np.full((len(r.seeds), 2), 10.0 + train_seed)
    return r


def test_merged_agent_is_one_entry_scored_over_its_training_seeds():
    parts = [seeded("ag", 0, [[1.0, 1.0], [3.0, 3.0]]), seeded("ag", 1, [[5.0, 5.0], [5.0, 5.0]]),
             seeded("ag", 2, [[6.0, 6.0], [8.0, 8.0]]), result("fixed", [[4.0, 4.0]], ic=(0,))]
    merged = merge_seeds(parts, {"ag": 1})
    assert [r.controller for r in merged] == ["ag", "fixed"] and merged[1] is parts[3]
    ag = merged[0]
    assert ag.train_seed.tolist() == [0, 0, 1, 1, 1, 2, 2] and ag.sweep_rows.tolist() == [4]  # default's sweep row only
    assert ag.trace_rows.tolist() == [2]  # the default seed's first row, shifted past seed 0's two rows
    s = summarize(ag)
    assert s.n == 6 and s.runs_per_seed == 2 and s.train_seeds == (0, 1, 2) and s.seed_scores == (2.0, 5.0, 7.0)
    assert s.score == pytest.approx(14 / 3) and s.score_ci == (2.0, 7.0) and math.isnan(s.score_iqm)
    assert s.score_ci_label == "range of 3 seeds"
    assert s.peak_torque == 12.0
    text = rp.score_cell(s)
    assert text == "4.6667 [2.0000, 7.0000] (range of 3 seeds)"  # 3 seeds: [min, max] of the seeds, no 95% claimed
    assert [x.controller for x in rank(merged)["s"]] == ["fixed", "ag"]  # 4.0 < 4.67
    table = "\n".join(rp.scenario_tables(rank(merged)["s"]))
    assert "95%" not in table.split("Further metrics")[0].split("An agent trained")[0]
    assert "(range of 3 seeds)" in table and "no confidence level is claimed" in table


def test_csv_rows_carry_each_rows_train_seed():
    merged = merge_seeds([seeded("ag", 0, [[1.0, 1.0]]), seeded("ag", 4, [[2.0, 2.0]])], {"ag": 0})
    plan = SimpleNamespace(train_seeds={"ag": 0})
    df = pd.read_csv(io.StringIO(rp.results_csv(plan, merged)))
    assert df["train_seed"].tolist() == [0, 0, 4, 4] and df["rmse_deg"].tolist() == [1.0, 1.0, 2.0, 2.0]


def test_plan_has_one_job_per_trained_seed(monkeypatch, tmp_path):
    from smc_gym.policies import agents as deploy

    for k in (0, 3, 7):
        (tmp_path / "ag" / f"seed-{k}").mkdir(parents=True)
        (tmp_path / "ag" / f"seed-{k}" / "agent.json").write_text("{}")
    monkeypatch.setattr(deploy, "AGENTS_DIR", tmp_path)
    calls = []

    class Unavailable(Exception):
        pass

    def make_policy(name, env, seed=None):
        calls.append((name, seed))
        return SimpleNamespace(train_seed=3 if seed is None else seed) if name == "ag" else SimpleNamespace()

    monkeypatch.setattr(lp, "policy_api", lambda: (lambda: ["ag", "fixed"], make_policy, Unavailable))
    plan = lp.build_plan(lp.PlanRequest(("case1",), ("ag", "fixed"), seeds=1, horizon=0.01), notice=lambda m: None)
    assert [(j.controller, j.train_seed) for j in plan.jobs] == [("ag", 0), ("ag", 3), ("ag", 7), ("fixed", None)]
    assert plan.train_seeds == {"ag": 3} and plan.agent_seeds == {"ag": (0, 3, 7)}
    assert ("ag", 0) in calls and ("ag", 7) in calls and ("fixed", None) in calls
    assert all(j.cache_key in lp._BUILT for j in plan.jobs)  # every seed's policy built once while planning
    lp._BUILT.clear()


def test_tuned_section_pairs_names_and_is_absent_without_tuned_policies():
    plan = SimpleNamespace(scenarios=[SimpleNamespace(name="s")])
    rs = [result("p", [[3.0, 3.0]], ic=(0,)), result("p-tuned", [[1.0, 1.0]], ic=(0,)),
          result("q-tuned", [[2.0, 2.0]], ic=(0,)), result("q2", [[0.5, 0.5]], ic=(0,))]
    lines = rp.tuned_section(plan, rank(rs))
    text = "\n".join(lines)
    assert lines[0] == "## Tuned at equal effort" and "within its own starting config" in text
    # default then tuned: whole-episode RMSE, first 1 s, after 1 s, peak torque, chattering
    assert "| p | 3.0000 | 3.0000 | 3.0000 | 3.0 |" in text and "| q | - | - | - | - | - | 2.0000 |" in text  # q: no default
    ranking = text.split("Ranking of the tuned controllers:")[1]
    assert ranking.index("p-tuned") < ranking.index("q-tuned") and "q2" not in ranking
    assert rp.tuned_section(plan, rank([result("p", [[3.0, 3.0]], ic=(0,))])) == []


def test_the_plan_asks_the_policy_for_its_fixed_time_bound():
    class Bounded:
        def fixed_time_bound(self):
            return [1.0, 2.0], [3.0, 4.0]

    class Unbounded:
        config = load_scenario("case1")  # a config the theory would not know: nothing is guessed from it

        def fixed_time_bound(self):
            return None

    T1, T2 = lp._bound(Bounded())
    assert T1.tolist() == [1.0, 2.0] and T2.tolist() == [3.0, 4.0]
    assert lp._bound(Unbounded()) is None and lp._bound(object()) is None


def test_the_sweep_starts_from_the_scenarios_reference_without_an_env(monkeypatch):
    ic = load_scenario("initial-conditions")
    monkeypatch.setattr(lp, "make_env", lambda *a, **k: pytest.fail("batch_rows built an env"))
    from smc_gym.references import make_reference, reference_columns

    qd = reference_columns(make_reference(ic.reference), 0.0)
    q0 = lp.batch_rows(ic, 1, 0)[2]
    np.testing.assert_array_equal(q0[-len(lp.SWEEP_ERRORS):], np.array(qd[0:2]) + np.array(lp.SWEEP_ERRORS)[:, None])
