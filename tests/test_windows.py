"""Transient and steady state, both, everywhere: the window metrics stream like the direct definitions; every
generated Markdown table that reports RMSE reports both windows and names its ranking column; every generated
conclusion names both windows' figures; the intervals the reports write are recomputed from results.csv
(a small run in a temp folder, and the committed leaderboard)."""
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from smc_gym import metrics as m
from smc_gym import readme
from smc_gym.leaderboard import plan as lb_plan
from smc_gym.leaderboard import stats as st
from conftest import ROOT

LABELS = [text for _k, text, _p in m.WINDOWS]  # "first 1 s", "after 1 s"
PHRASES = [phrase for _k, _t, phrase in m.WINDOWS]


# --- the metrics ------------------------------------------------------------------------------------------
def test_window_rmse_streams_like_the_direct_definition_also_for_rows_that_end_early():
    rng = np.random.default_rng(0)
    T, N, dt = 1700, 4, 0.001  # window 1 s = 1000 steps; horizon 1.7 s
    e = rng.normal(size=(T, N, 2)) * np.linspace(1.0, 0.01, T)[:, None, None]
    tau, a = rng.normal(size=(T, N, 2)), np.zeros((T, N, 2))
    n = np.array([T, 1200, 700, 1000])  # row 2 ends inside the transient, row 3 at its end: empty steady window
    out = m.episode_metrics(e, tau, a, dt, n_steps=n)
    for i, k in enumerate(n):
        np.testing.assert_allclose(out["rmse_transient_deg"][i], m.window_rmse_deg(e[:k, i], dt, "transient"), rtol=1e-12)
        np.testing.assert_allclose(out["rmse_steady_deg"][i], m.window_rmse_deg(e[:k, i], dt, "steady"), rtol=1e-12)
    assert np.isnan(out["rmse_steady_deg"][2:]).all()
    np.testing.assert_allclose(out["rmse_transient_deg"][0], m.rmse_deg(e[:1000, 0]), rtol=1e-12)
    np.testing.assert_allclose(out["rmse_steady_deg"][0], m.rmse_deg(e[1000:, 0]), rtol=1e-12)
    # lengths not known in advance (the evaluator's stream): the same values
    s = m.MetricStream(N, T, dt)
    for k in range(T):
        s.push(e[k], tau[k], a[k], ended=(k + 1) == n)
    got = s.result()
    for col in ("rmse_transient_deg", "rmse_steady_deg", "rmse_deg"):
        np.testing.assert_allclose(got[col], out[col], rtol=1e-12)
    with pytest.raises(ValueError, match="transient window"):
        m.MetricStream(1, 10, dt, transient_s=0.0)


def test_the_windows_are_declared_once_in_the_registry():
    assert m.TRANSIENT_WINDOW_S == 1.0 and LABELS == ["first 1 s", "after 1 s"]
    win = [x for x in m.METRICS if x.table == "window"]
    assert [x.column for x in win] == ["rmse_transient_deg", "rmse_steady_deg"]
    assert [x.stat.window for x in win] == ["transient", "steady"]
    assert {"rmse_deg", "rmse_2nd_half_deg"} <= {x.column for x in m.METRICS}  # the existing columns stay


# --- the checks on generated Markdown ---------------------------------------------------------------------
def tables(md: str) -> list[tuple[str, str, list[str]]]:
    """(paragraph before, header line, body lines) of every Markdown table."""
    lines, out, i = md.splitlines(), [], 0
    while i < len(lines):
        if lines[i].startswith("|") and i + 1 < len(lines) and re.match(r"^\|[ :|-]+\|$", lines[i + 1]):
            j = i + 2
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            before = next((lines[k] for k in range(i - 1, -1, -1) if lines[k].strip()), "")
            out.append((before, lines[i], lines[i + 2:j]))
            i = j
        else:
            i += 1
    return out


def window_problems(md: str) -> list[str]:
    """Tables that report RMSE (or one window) without both windows in the header or the line before it, and
    ranked tables whose header does not name the ranking column."""
    bad = []
    for before, head, _body in tables(md):
        context = head + " " + before
        if ("RMSE" in head or any(w in head for w in LABELS)) and not all(w in context for w in LABELS):
            bad.append(head)
        if head.startswith("| rank |") and "RMSE" in head and "(ranking)" not in head:
            bad.append(head)
    return bad


def conclusion_problems(md: str) -> list[str]:
    """Generated conclusions ('beats it on k of n ...') that do not give both windows' figures beside."""
    bad = []
    for sentence in re.split(r"(?<=[.;])\s", md):
        if "beats it on" in sentence and not all(p in sentence for p in PHRASES):
            bad.append(sentence)
    return bad


def test_the_checks_fire_on_a_table_or_a_sentence_with_one_window():
    head = "| rank | controller | mean RMSE, whole episode (ranking) [deg] | mean RMSE first 1 s [deg] |"
    assert window_problems(head + "\n| ---: | --- | ---: | ---: |\n")  # the steady state missing
    both = head + " mean RMSE after 1 s [deg] |\n| ---: | --- | ---: | ---: | ---: |\n"
    assert not window_problems(both)
    assert window_problems("| controller | RMSE [deg] |\n| --- | ---: |\n| a | 1 |\n")  # whole episode alone
    unnamed = ("| rank | controller | mean RMSE [deg] | RMSE first 1 s | RMSE after 1 s |\n"
               "| ---: | --- | ---: | ---: | ---: |\n")
    assert window_problems(unnamed)  # the ranking column not named
    assert conclusion_problems("pid beats it on 5 of 7 over the whole episode (3 of 7 in the first 1 s).")
    both = "pid beats it on 5 of 7 over the whole episode (3 of 7 in the first 1 s, 2 of 7 after 1 s)."
    assert not conclusion_problems(both)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A small leaderboard (two scenarios, four controllers and every training seed of ppo, 1.5 s) in a temp folder."""
    from smc_gym import evaluate

    out = tmp_path_factory.mktemp("lb") / "leaderboard"
    argv = ["--scenarios", "case1,case2", "--controllers", "computed-torque,proposed,pid,super-twisting,ppo",
            "--horizon", "1.5", "--seeds", "2", "--out", str(out), "--quiet", "--jobs", "1"]
    assert evaluate.main(argv) == 0
    return out


def test_every_generated_table_reports_both_windows_and_names_the_ranking_column(small_run):
    for name in ("leaderboard.md", "paper_check.md"):
        md = (small_run / name).read_text()
        assert tables(md), name
        assert window_problems(md) == [], name
    md = (small_run / "leaderboard.md").read_text()
    assert "## Normalized aggregate" in md and "RMSE / computed-torque's, whole episode (ranking)" in md


def test_the_readme_block_built_from_it_reports_both_windows(small_run, tmp_path):
    root = tmp_path / "checkout"
    (root / "leaderboard").mkdir(parents=True)
    shutil.copy(small_run / "leaderboard.md", root / "leaderboard" / "leaderboard.md")
    shutil.copy(small_run / "paper_check.md", root / "leaderboard" / "paper_check.md")
    shutil.copy(ROOT / "leaderboard" / "bench.md", root / "leaderboard" / "bench.md")
    (root / "leaderboard" / "robustness").mkdir()
    shutil.copy(ROOT / "leaderboard" / "robustness" / "robustness.md", root / "leaderboard" / "robustness" / "robustness.md")
    shutil.copy(ROOT / "README.md", root / "README.md")
    _old, new = readme.update(root)
    block = new.split("<!-- leaderboard-table:begin -->")[1].split("<!-- leaderboard-table:end -->")[0]
    assert window_problems(block) == [] and "(the ranking column; rank)" in block
    verdict = new.split("<!-- baselines:begin -->")[1].split("<!-- baselines:end -->")[0]
    assert verdict.count("beats it on") == 3 and conclusion_problems(verdict) == []
    row = next(line for line in block.splitlines() if line.startswith("| computed-torque |"))
    assert re.fullmatch(r"\| computed-torque \| [0-9.]+ \(1\); [0-9.]+ / [0-9.]+ \| [0-9.]+ \(1\); [0-9.]+ / [0-9.]+ \|", row)
    # the committed leaderboard.md predates the windows: its block keeps the whole-episode cells only
    committed = readme.leaderboard_table((ROOT / "leaderboard" / "leaderboard.md").read_text())
    assert "first 1 s" not in committed or window_problems(committed) == []


def test_the_generated_conclusions_give_both_windows(small_run):
    pc = (small_run / "paper_check.md").read_text()
    assert pc.count("beats it on") == 3 and conclusion_problems(pc) == []
    lb = (small_run / "leaderboard.md").read_text()
    assert all(w in lb.split("## case1")[0] for w in LABELS)  # the ranking rule, stated with both windows


def test_the_figures_of_the_statistics_are_written(small_run):
    md = (small_run / "leaderboard.md").read_text()
    for name in (st.PROFILE_FIGURE, st.POI_FIGURE):
        assert (small_run / "figures" / name).read_bytes().startswith(b"\x89PNG") and f"figures/{name}" in md


# --- the intervals the reports write, recomputed from results.csv ---------------------------------------------
CELL = re.compile(r"^([0-9.]+) \[([0-9.]+), ([0-9.]+)\] \((.+?)\)$")


def written_intervals(md: str, section: str | None = None) -> dict[tuple[str, str], tuple[float, float, float, str]]:
    """{(section, controller): (value, lo, hi, label)} of the ranked tables' interval cells (the scenarios'
    sections, or the one named ``section``)."""
    out = {}
    for sec in re.split(r"^## ", md, flags=re.M)[1:]:
        scenario = sec.splitlines()[0].strip()
        if (scenario != section) if section else scenario in ("Normalized aggregate", "Tuned at equal effort"):
            continue
        for line in sec.splitlines():
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if line.startswith("| ") and len(cells) > 3 and cells[0].isdigit() and (hit := CELL.match(cells[2])):
                out[scenario, cells[1]] = (float(hit[1]), float(hit[2]), float(hit[3]), hit[4])
    return out


def recomputed(results: Path, scenario: str, controller: str) -> tuple[st.Interval, pd.DataFrame]:
    runs = st.run_scores(results)
    g = runs[(runs.scenario == scenario) & (runs.controller == controller)]
    return st.interval([x["score"].to_numpy() for _, x in g.groupby("train_seed")]), g


def _label_and_iqm(cell_label: str) -> tuple[str, float]:
    """('95% bootstrap interval, n = 5 seeds', 40.5191) of a cell's '(label, IQM x)', nan without an IQM."""
    label, _, iqm = cell_label.partition(", IQM ")
    return label, float(iqm) if iqm else math.nan


@pytest.mark.parametrize("which", ["small", "committed"])
def test_the_intervals_in_leaderboard_md_are_recomputed_from_results_csv(which, request):
    folder = request.getfixturevalue("small_run") if which == "small" else ROOT / "leaderboard"
    written = written_intervals((folder / "leaderboard.md").read_text())
    scenarios = {s for s, _c in written}
    assert written and "case1" in scenarios
    for (scenario, controller), (mean, lo, hi, cell_label) in written.items():
        iv, g = recomputed(folder / "results.csv", scenario, controller)
        seed_means = g.groupby("train_seed")["score"].mean()
        assert mean == pytest.approx(seed_means.mean(), abs=1e-4)
        assert (lo, hi) == pytest.approx((iv.lo, iv.hi), abs=1e-4), (scenario, controller)
        label, iqm = _label_and_iqm(cell_label)
        assert label == iv.label, (scenario, controller)
        n = len(seed_means)
        assert label == (f"95% bootstrap interval, n = {n} seeds" if n >= st.MIN_SEEDS_95 else f"range of {n} seeds")
        if n >= st.MIN_SEEDS_95:  # the IQM over seeds is shown from 5 seeds on, and is the seeds' trimmed mean
            assert iqm == pytest.approx(st.iqm(seed_means.to_numpy()), abs=1e-4), (scenario, controller)
        else:
            assert math.isnan(iqm)
    if which == "small":  # every training seed of agents/ppo
        seeds = pd.read_csv(folder / "results.csv")["train_seed"].dropna().nunique()
        assert seeds == len(lb_plan.trained_seeds("ppo", 0)) == 5


def test_the_normalized_aggregate_in_leaderboard_md_is_recomputed_from_results_csv(small_run):
    written = written_intervals((small_run / "leaderboard.md").read_text(), "Normalized aggregate")
    agg = st.normalized_aggregate(st.run_scores(small_run / "results.csv"), st.REFERENCE).set_index("controller")
    assert set(c for _s, c in written) == set(agg.index) and len(agg) == 5
    for (_s, controller), (value, lo, hi, cell_label) in written.items():
        r = agg.loc[controller]
        label, iqm = _label_and_iqm(cell_label)
        assert (value, lo, hi) == pytest.approx((r["value"], r["lo"], r["hi"]), abs=1e-3) and label == r["label"]
        assert (math.isnan(iqm) and math.isnan(r["iqm"])) or iqm == pytest.approx(r["iqm"], abs=1e-3)
    ppo_label, ppo_iqm = _label_and_iqm(written["Normalized aggregate", "ppo"][3])
    assert ppo_label == "95% bootstrap interval, n = 5 seeds" and math.isfinite(ppo_iqm)
    assert written["Normalized aggregate", st.REFERENCE][:3] == (1.0, 1.0, 1.0)


def test_the_case1_ranking_claim_gives_both_windows_beside_the_whole_episode():
    from smc_gym.leaderboard.summary import Summary
    from smc_gym.paper import claims
    from smc_gym.paper.evidence import Evidence

    def summ(c, score, tr, sd):
        mean = {x.column: np.array([score, score]) for x in m.METRICS}
        mean.update(rmse_transient_deg=np.array([tr, tr]), rmse_steady_deg=np.array([sd, sd]))
        return Summary("case1", c, 1, mean, {k: np.full(2, np.nan) for k in mean}, {k: np.zeros(2, int) for k in mean},
                       score, float("nan"), 0)

    ss = [summ("proposed", 1.0, 3.0, 0.25), summ("controller2", 2.0, 5.0, 0.125), summ("controller3", 3.0, 6.0, 0.5),
          summ("controller4", 4.0, 7.0, 0.75)]
    v = claims.case1_ranking(Evidence(0.5, {"case1": ss}))
    assert "first 1 s / after 1 s: proposed 3.0000 / 0.2500, controller2 5.0000 / 0.1250" in v.measured
    assert v.measured.startswith("whole-episode mean RMSE proposed 1.0000 < controller2 2.0000")
