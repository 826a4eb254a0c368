"""Effort tracks (smc_gym.tracks, configs/tracks.yaml): the loader, the deployment under a track's limit, and
the leaderboard's promise: no entry ranked in a track exceeds that track's limit or budgets on any scenario
where it is ranked (checked from results.csv against the ranked rows of leaderboard.md's track tables)."""
import csv
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from smc_gym import tracks as T
from smc_gym.config_io import ConfigError
from smc_gym.leaderboard import report
from conftest import ROOT

COMMITTED = ROOT / "leaderboard"

SMALL_TRACKS = """\
tracks:
  - name: tight
    description: "a 150 N m limit, tight budgets (a test file)"
    tau_max: 150.0
    budgets: {max_torque_Nm: 150.0, chattering_rate_Nm_s: 5000.0, control_effort_N2m2s: 6500.0}
    scenarios: [case2, light-arm]
  - name: wide
    description: "the env's 1000 N m (a test file)"
    tau_max: 1000.0
    budgets: {max_torque_Nm: 1000.0, chattering_rate_Nm_s: 1000000.0, control_effort_N2m2s: 1000000.0}
    scenarios: [case2]
"""


# --- the check: what the leaderboard ranks, against the numbers ------------------------------------------
def ranked_entries(md: str) -> dict[tuple[str, str], list[str]]:
    """(track, scenario) -> the controllers leaderboard.md ranks there (rows whose rank cell is a number)."""
    out, key = {}, None
    for line in md.splitlines():
        head = re.fullmatch(r"#### (\S+) / (\S+)(?: \(.*\))?", line)  # "(the held-out test split: ...)"
        if head:
            key = head.groups()
            out[key] = []
        elif line.startswith("#"):
            key = None
        elif key and line.startswith("| "):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            if cells[0].isdigit():
                out[key].append(cells[1].replace("\\", ""))
    return out


def violations(results_csv: str, md: str, tracks) -> list[str]:
    """Every (track, scenario, entry) ranked in ``md`` whose rows of that track in ``results_csv`` exceed the
    track's limit or a budget in some run and joint (or that has no such rows)."""
    rows = list(csv.DictReader(io.StringIO(results_csv)))
    by_name = {t.name: t for t in tracks}
    bad = []
    for (track, scenario), names in ranked_entries(md).items():
        t = by_name[track]
        assert scenario in (*t.scenarios, "test"), f"{track} ranks {scenario}, not one of its scenarios nor the test split"
        caps = {"max_torque_Nm": min(t.tau_max, t.budgets.max_torque_Nm),
                "chattering_rate_Nm_s": t.budgets.chattering_rate_Nm_s,
                "control_effort_N2m2s": t.budgets.control_effort_N2m2s}
        for name in names:
            mine = [r for r in rows if r["track"] == track and r["scenario"] == scenario and r["controller"] == name
                    and int(r["ic"]) >= 0]
            if not mine:
                bad.append(f"{track}/{scenario}/{name}: ranked without rows")
            for r in mine:
                for col, cap in caps.items():
                    v = float(r[col])
                    if not v <= cap * (1 + 1e-7):
                        bad.append(f"{track}/{scenario}/{name} seed {r['seed']} joint {r['joint']}: {col} {v:g} > {cap:g}")
    return bad


def _evaluate(out: Path, tracks_file: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "smc_gym.evaluate", "--scenarios", "case2,light-arm", "--controllers",
                           "pid,proposed-tuned,td3", "--seeds", "2", "--horizon", "0.3", "--tracks", str(tracks_file),
                           "--no-figures", "--quiet", "--jobs", "1", "--out", str(out), *extra],
                          capture_output=True, text=True, cwd=ROOT)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("tracks")
    (d / "tracks.yaml").write_text(SMALL_TRACKS)
    proc = _evaluate(d / "out", d / "tracks.yaml")
    assert proc.returncode == 0, proc.stderr
    return d, (d / "out" / "results.csv").read_text(), (d / "out" / "leaderboard.md").read_text()


def test_small_run_ranks_each_track_within_its_budgets(small_run):
    d, text, md = small_run
    tracks = T.load_tracks(d / "tracks.yaml")
    ranked = ranked_entries(md)
    assert set(ranked) == {("tight", "case2"), ("tight", "light-arm"), ("wide", "case2")}
    assert all(ranked.values()), ranked  # each table ranks someone
    assert violations(text, md, tracks) == []
    rows = list(csv.DictReader(io.StringIO(text)))
    assert {r["track"] for r in rows} == {"", "tight", "wide"}
    # the env clipped at the track's limit: no torque above it, and the 150 N m track binds (pid asks for more)
    tight = [float(r["max_torque_Nm"]) for r in rows if r["track"] == "tight"]
    assert max(tight) <= 150.0 + 1e-9
    assert max(float(r["max_torque_Nm"]) for r in rows if r["track"] == "" and r["controller"] == "pid") > 150.0
    # some entry is over a budget somewhere, and it is shown with its figure, marked and not ranked
    assert report.OVER_MARK in md and "not ranked" in md
    # td3 (trained at 0.2 x 1000 N m) is flagged in the 1000 N m track, not in the 150 N m one
    wide = md.split("#### wide / case2")[1].split("####")[0]
    assert re.search(r"\| td3 \|.*trained at cap 200 N m", wide)
    prov = json.loads((d / "out" / "provenance.json").read_text())
    assert [(t["name"], t["tau_max"]) for t in prov["tracks"]] == [("tight", 150.0), ("wide", 1000.0)]


def test_each_track_ranks_the_held_out_test_split_at_its_limit(tmp_path):
    """With the held-out splits (--splits test), every track runs them again under its limit: a table per track
    on 'test', no torque above the limit; where the limit is the protocol base's own (1000 N m), a fixed
    controller's test rows are its main-run rows, while an agent runs again scaled to the limit."""
    (tmp_path / "tracks.yaml").write_text(SMALL_TRACKS)
    proc = subprocess.run([sys.executable, "-m", "smc_gym.evaluate", "--scenarios", "case2", "--controllers", "pid,td3",
                           "--splits", "test", "--seeds", "1", "--horizon", "0.2", "--tracks", str(tmp_path / "tracks.yaml"),
                           "--no-figures", "--quiet", "--jobs", "1", "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    text, md = (tmp_path / "out" / "results.csv").read_text(), (tmp_path / "out" / "leaderboard.md").read_text()
    rows = list(csv.DictReader(io.StringIO(text)))
    ranked = ranked_entries(md)
    assert {("tight", "test"), ("wide", "test")} <= set(ranked)
    assert "#### tight / test (the held-out test split" in md
    assert violations(text, md, T.load_tracks(tmp_path / "tracks.yaml")) == []

    def test_rows(track, name):
        return {(r["train_seed"], r["seed"], r["joint"]): r for r in rows
                if (r["track"], r["scenario"], r["controller"]) == (track, "test", name)}

    n_test = len({r["seed"] for r in test_rows("", "pid").values()})
    assert n_test >= 24
    for track in ("tight", "wide"):
        for name in ("pid", "td3"):
            assert {k[1] for k in test_rows(track, name)} == {k[1] for k in test_rows("", name)}  # every test episode
    assert max(float(r["max_torque_Nm"]) for r in rows if (r["track"], r["scenario"]) == ("tight", "test")) <= 150.0 + 1e-9
    main, wide = test_rows("", "pid"), test_rows("wide", "pid")
    assert all(wide[k]["rmse_deg"] == main[k]["rmse_deg"] for k in main)  # reused: the limit is the base's own
    main, wide = test_rows("", "td3"), test_rows("wide", "td3")
    assert any(wide[k]["rmse_deg"] != main[k]["rmse_deg"] for k in main)  # the agent scaled to 1000 N m


def test_the_check_fails_on_a_planted_violation(small_run):
    d, text, md = small_run
    tracks = T.load_tracks(d / "tracks.yaml")
    track, scenario = "tight", "case2"
    name = ranked_entries(md)[(track, scenario)][0]
    rows = list(csv.DictReader(io.StringIO(text)))
    i = next(k for k, r in enumerate(rows) if (r["track"], r["scenario"], r["controller"]) == (track, scenario, name))
    for col, value in (("chattering_rate_Nm_s", "5000.5"), ("max_torque_Nm", "150.01"), ("control_effort_N2m2s", "inf")):
        planted = [dict(r) for r in rows]
        planted[i][col] = value
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(planted)
        found = violations(buf.getvalue(), md, tracks)
        assert len(found) == 1 and col in found[0] and name in found[0], found
        # and the report, regenerated from the planted rows, no longer ranks it there
        table = "\n".join(report.track_table(report.read_results(buf.getvalue()), tracks[0], scenario))
        assert re.search(rf"\| {report.OVER_MARK} \| {re.escape(name)} \|", table), table
        assert violations(buf.getvalue(), "#### tight / case2\n" + table, tracks) == []


def test_committed_leaderboard_ranks_within_budgets():
    text = (COMMITTED / "results.csv").read_text()
    header = next(csv.reader(io.StringIO(text)))
    if "track" not in header:
        pytest.skip("leaderboard/results.csv has no track column yet: the lead regenerates leaderboard/ after merging "
                    "(python -m smc_gym.evaluate)")
    md = (COMMITTED / "leaderboard.md").read_text()
    tracks = T.load_tracks()
    assert set(t for t, _ in ranked_entries(md)) == {t.name for t in tracks}
    assert violations(text, md, tracks) == []


# --- the declaration ----------------------------------------------------------------------------------
def test_shipped_tracks_load():
    tracks = T.load_tracks()
    assert 2 <= len(tracks) <= 3
    for t in tracks:
        assert t.budgets.max_torque_Nm <= t.tau_max
        assert {"case2", "randomized"} <= set(t.scenarios)  # noise and randomized plants are checked


@pytest.mark.parametrize("edit, message", [
    (("150.0\n    budgets: {max_torque_Nm: 150.0", "150.0\n    budgets: {max_torque_Nm: 151.0"), "above the track's limit"),
    (("scenarios: [case2]", "scenarios: [case9]"), "unknown scenario 'case9'"),
    (("name: wide", "name: tight"), "distinct track names"),
    (("tau_max: 1000.0", "tau_max: -1.0"), "out of range"),
    (("tau_max: 1000.0", "tau_max: 1000.0\n    limit: 3"), "unknown key"),
    (("chattering_rate_Nm_s: 5000.0, ", ""), "chattering_rate_Nm_s"),
])
def test_bad_tracks_file_is_one_line_exit_2(tmp_path, edit, message):
    bad = tmp_path / "tracks.yaml"
    bad.write_text(SMALL_TRACKS.replace(*edit))
    with pytest.raises(ConfigError, match=re.escape(message)):
        T.load_tracks(bad)
    out = tmp_path / "out"
    proc = _evaluate(out, bad)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.startswith("error: ") and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not out.exists()


def test_unknown_track_name_is_refused(tmp_path):
    proc = _evaluate(tmp_path / "out", "nope")
    assert proc.returncode == 2 and "unknown track 'nope'" in proc.stderr


# --- deployment under a track --------------------------------------------------------------------------
def _torques(name: str, limit: float | None, steps: int = 40):
    from smc_gym.leaderboard.plan import _under_limit, make_env, policy_api
    from smc_gym.scenarios import load_scenario

    sc = load_scenario("case1") if limit is None else load_scenario("case1", tau_max=(limit, limit))
    env = make_env(sc, 1)
    policy = _under_limit(policy_api()[1], limit)(name, env)
    obs, _ = env.reset(seed=0)
    state, out = None, []
    for _ in range(steps):
        a, state = policy.predict(obs, state, None, True)
        obs, *_, info = env.step(a)
        out.append(info["torque"][0].copy())
    env.close()
    return policy, np.array(out)


def test_agent_at_its_trained_cap_runs_as_trained_and_is_rescaled_elsewhere():
    cap, t0, residual = T.trained_cap("td3", 0)
    assert (cap, t0, residual) == (200.0, 200.0, False)  # trained under cap-200 with beta 1
    default, tau = _torques("td3", None)
    at_cap, tau_cap = _torques("td3", 200.0)
    wide, tau_wide = _torques("td3", 1000.0)
    # deployed on case1's 1000 N m as trained (beta T_0 / L = 0.2); under a track beta x tau_max = its limit
    assert default.beta == 0.2 and at_cap.beta == 1.0 and wide.beta == 1.0
    np.testing.assert_allclose(tau_cap, tau, atol=1e-3)  # the same torques (float32 actions)
    assert np.abs(tau_wide).max() > 200.0  # under 1000 N m its action reaches 1000 N m: not as trained
    tracks = {t.name: t for t in T.load_tracks()}
    notes = {name: T.cap_note(t, "td3", 0) for name, t in tracks.items()}
    assert all((n == "") == (tracks[k].tau_max == 200.0) for k, n in notes.items()), notes


def test_residual_agent_keeps_its_authority_and_controllers_are_clipped():
    policy, _ = _torques("residual-sac", 200.0, steps=1)
    assert policy.beta == pytest.approx(0.05 * 200.0 / 200.0)  # 10 N m of residual, as trained (beta_0 T_0)
    _, tau = _torques("pid", 200.0)
    _, tau_default = _torques("pid", None)
    assert np.abs(tau_default).max() > 200.0 and np.abs(tau).max() == pytest.approx(200.0)
