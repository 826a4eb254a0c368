"""The held-out splits on the leaderboard (smc_gym.leaderboard.splits, heldout; issue 21 item 3): the rows
of results.csv equal single-env runs of the same episodes, every policy and training seed runs every
split's episodes, the section's figures follow from the rows, and provenance.json follows the protocol."""
import csv
import io
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import yaml

import smc_gym.envs  # registers the env
from smc_gym import evaluate as ev
from smc_gym import policies
from smc_gym.config_io import CONFIG_DIR
from smc_gym.leaderboard import plan as lb_plan
from smc_gym.leaderboard import splits
from smc_gym.leaderboard.heldout import without_splits
from smc_gym.protocol import load_protocol

H = 0.05  # [s] horizon override: 50 steps
QUICK = ["--horizon", str(H), "--quiet", "--no-figures", "--tracks", "none", "--scenarios", "case1"]


def rows_of(folder: Path) -> list[dict]:
    return list(csv.DictReader(io.StringIO((folder / "results.csv").read_text())))


def heldout_table(md: str) -> list[list[str]]:
    """The body rows of leaderboard.md's held-out ranking table, cells stripped."""
    section = md[md.index("## Held-out test split"):md.index("\n## case1")]
    lines = [ln for ln in section.splitlines() if ln.startswith("| ")]
    head, body = lines[0], lines[2:]
    assert "test: mean RMSE, whole episode (ranking) [deg]" in head
    out = []
    for ln in body:
        if ln.startswith("| policy") or ln.startswith("| ---"):
            break
        out.append([c.strip() for c in ln.strip("|").split(" | ")])
    return out


class NaNPolicy:
    """Returns a non-finite action: every episode ends by the env's limit at the first step."""

    def __init__(self, env):
        pass

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        return np.full((obs.shape[0], 2), np.nan, dtype=np.float32), None


@pytest.fixture
def with_nan(monkeypatch):
    def names():
        return sorted([*policies.policy_names(), "nan"])

    def make(name, env, **kw):
        return NaNPolicy(env) if name == "nan" else policies.make_policy(name, env, **kw)

    monkeypatch.setattr(lb_plan, "policy_api", lambda: (names, make, policies.PolicyUnavailable))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """pid, computed-torque and ppo (every training seed) on every split, 50 steps."""
    out = tmp_path_factory.mktemp("heldout") / "lb"
    assert ev.main(["--controllers", "pid,computed-torque,ppo", "--splits", "test,validation,train", *QUICK,
                    "--out", str(out)]) == 0
    return out


def test_test_rows_equal_single_env_runs_of_the_same_episodes(run):
    proto = load_protocol()
    eps = splits.split_episodes(proto, "test")
    rows = {(int(r["seed"]), int(r["joint"])): r for r in rows_of(run)
            if r["scenario"] == "test" and r["controller"] == "computed-torque"}
    assert len(rows) == 2 * len(eps) == 72
    for i, ep in enumerate(eps):
        sc = proto.scenario(ep).with_overrides(horizon=H)  # the episode as a scenario of its own
        env = gym.make("TwoLinkTracking-v0", scenario=sc, max_episode_steps=None)
        policy = policies.make_policy("computed-torque", env)
        obs, _ = env.reset(seed=i)
        errors = []
        for _ in range(sc.max_steps):
            action, _ = policy.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(np.asarray(action).reshape(2))
            errors.append(np.asarray(info["tracking_error"], dtype=np.float64))
            if terminated or truncated:
                break
        env.close()
        rmse = np.degrees(np.sqrt(np.mean(np.square(errors), axis=0)))  # Eq. (58), per joint [deg]
        for j in (1, 2):
            r = rows[(i, j)]
            assert (int(r["ref_seed"]), int(r["start"]), r["family"]) == (ep.seed, ep.start, ep.reference.kind)
            assert float(r["rmse_deg"]) == pytest.approx(rmse[j - 1], rel=1e-7), (ep.name, j)
            assert float(r["q0_1_rad"]) == pytest.approx(ep.q0[0], rel=1e-7)


def test_every_policy_and_training_seed_runs_each_split_once(run):
    rows = rows_of(run)
    by = {}
    for r in rows:
        if r["scenario"] in splits.SPLIT_NAMES:
            key = (r["scenario"], r["controller"], r["train_seed"])
            by.setdefault(key, set()).add((r["ref_seed"], r["start"], r["joint"]))
    ppo_seeds = {ts for (_, c, ts) in by if c == "ppo"}
    assert ppo_seeds == {str(k) for k in lb_plan.trained_seeds("ppo", 0)} and len(ppo_seeds) == 5  # every seed of agents/ppo
    keys = {(s, c, ts) for s in splits.SPLIT_NAMES for c, ts in
            [("pid", ""), ("computed-torque", ""), *[("ppo", k) for k in ppo_seeds]]}
    assert set(by) == keys
    proto = load_protocol()
    for (split, _, _), seen in by.items():
        want = {(str(e.seed), str(e.start), str(j)) for e in splits.split_episodes(proto, split) for j in (1, 2)}
        assert seen == want and len(want) == 72  # 36 episodes x 2 joints, each once
    assert {r["scenario"] for r in rows} == {"case1", *splits.SPLIT_NAMES}
    # the paper scenario's rows are the ones a run without splits writes
    assert ev.main(["--controllers", "pid,computed-torque,ppo", "--splits", "none", *QUICK,
                    "--out", str(run.parent / "nosplit")]) == 0
    plain = (run.parent / "nosplit" / "results.csv").read_text()
    assert without_splits((run / "results.csv").read_text()) == plain


def _score(df: pd.DataFrame, split: str, name: str) -> float:
    d = df[(df.scenario == split) & (df.controller == name)]
    per_run = d.groupby(["train_seed", "seed"], dropna=False)["rmse_deg"].mean()
    return float(per_run.groupby(level=0, dropna=False).mean().mean())


def test_ranking_and_gap_columns_follow_from_the_rows(run):
    df = pd.read_csv(run / "results.csv", keep_default_na=False, na_values=[])
    df["rmse_deg"] = df["rmse_deg"].astype(float)
    table = heldout_table((run / "leaderboard.md").read_text())
    names = [r[1] for r in table]
    assert sorted(names) == ["computed-torque", "pid", "ppo"]
    test = {n: _score(df, "test", n) for n in names}
    assert names == sorted(names, key=test.get)  # ranked by the test split's whole-episode RMSE
    for r in table:
        n = r[1]
        train, val = _score(df, "train", n), _score(df, "validation", n)
        assert float(r[2]) == pytest.approx(test[n], abs=6e-5)
        assert (float(r[5]), float(r[6])) == pytest.approx((train, val), abs=6e-5)
        assert r[7] == f"{test[n] / train:.2f}" and r[8] == f"{test[n] / val:.2f}"
    prov = json.loads((run / "provenance.json").read_text())
    assert prov["heldout"]["splits"] == ["test", "validation", "train"]
    assert prov["heldout"]["train_sample"]["references"] == 18
    assert len(prov["heldout"]["episodes"]["train"]) == 36


def test_an_episode_ended_by_a_limit_is_counted_flagged_and_ranked_last(tmp_path, with_nan):
    out = tmp_path / "o"
    assert ev.main(["--controllers", "nan,pid", "--splits", "test", *QUICK, "--out", str(out)]) == 0
    table = heldout_table((out / "leaderboard.md").read_text())
    assert [r[1] for r in table] == ["pid", "nan"]
    assert table[1][9] == "test 36/36" and "ended by a limit" in table[1][10]
    assert table[0][9] == "test 0/36"
    assert {r["terminated"] for r in rows_of(out) if r["controller"] == "nan" and r["scenario"] == "test"} == {"1"}


def test_a_planted_change_of_the_protocol_changes_provenance(tmp_path, monkeypatch):
    import smc_gym.protocol as protocol

    out_a, out_b = tmp_path / "a", tmp_path / "b"
    args = ["--controllers", "pid", "--splits", "test", *QUICK]
    assert ev.main([*args, "--out", str(out_a)]) == 0
    planted = tmp_path / "configs"
    planted.mkdir()
    data = yaml.safe_load((CONFIG_DIR / "protocol.yaml").read_text())
    data["start"]["q_error"] = [-0.25, 0.25]  # the start states of every episode
    (planted / "protocol.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    monkeypatch.setattr(protocol, "CONFIG_DIR", planted)
    assert ev.main([*args, "--out", str(out_b)]) == 0
    pa, pb = (json.loads((o / "provenance.json").read_text()) for o in (out_a, out_b))
    assert pa["protocol"]["sha256"] != pb["protocol"]["sha256"]
    assert pa["config_sha256"] != pb["config_sha256"]
    assert pb["protocol"]["content"]["start"]["q_error"] == [-0.25, 0.25]
    q0 = [{(r["seed"], r["joint"]): r["q0_1_rad"] for r in rows_of(o) if r["scenario"] == "test"} for o in (out_a, out_b)]
    assert q0[0].keys() == q0[1].keys() and all(q0[0][k] != q0[1][k] for k in q0[0])


def test_grouped_and_single_batches_give_the_same_rows(tmp_path, monkeypatch):
    """The split as the protocol's one batch and as batches of 4 episodes (as while the env took one
    reference per batch) give the same results.csv (row i keeps seed BASE + i)."""
    from smc_gym.protocol import Protocol

    out_a, out_b = tmp_path / "a", tmp_path / "b"
    args = ["--controllers", "pid", "--splits", "validation", *QUICK]
    assert ev.main([*args, "--out", str(out_a)]) == 0
    batches = Protocol.batches

    def fours(self, episodes):  # batches of 4 episodes, in order
        return [b for k in range(0, len(episodes), 4) for b in batches(self, episodes[k:k + 4])]

    assert len(splits.split_batches(load_protocol(), "validation")) == 1
    monkeypatch.setattr(Protocol, "batches", fours)
    assert len(splits.split_batches(load_protocol(), "validation")) == 9
    assert ev.main([*args, "--out", str(out_b)]) == 0
    assert (out_a / "results.csv").read_text() == (out_b / "results.csv").read_text()


def test_bad_splits_and_a_scenario_named_like_a_split(tmp_path, capsys):
    assert ev.main(["--splits", "test,holdout", *QUICK, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --splits: holdout: unknown split; allowed: test")
    y = tmp_path / "test.yaml"
    y.write_text("extends: case1\nname: test\n")
    argv = ["--scenarios", str(y), "--splits", "test", "--horizon", "0.01", "--quiet", "--no-figures",
            "--tracks", "none", "--controllers", "pid", "--out", str(tmp_path / "o")]
    assert ev.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has the name of a held-out split" in err[0]
    assert not (tmp_path / "o").exists()


def test_splits_default_on_for_the_default_leaderboard_only():
    args = ev._parser().parse_args([])
    assert ev._splits(args) == ("test", "validation", "train")
    assert ev._splits(ev._parser().parse_args(["--scenarios", "case1"])) == ()
    assert ev._splits(ev._parser().parse_args(["--scenarios", "case1", "--splits", "test"])) == ("test",)
    assert ev._splits(ev._parser().parse_args(["--splits", "none"])) == ()


def test_train_sample_is_the_declared_one_and_disjoint_from_test():
    proto = load_protocol()
    train = splits.split_episodes(proto, "train")
    test = splits.split_episodes(proto, "test")
    lo = proto.splits["train"].seeds[0]
    assert [(e.seed, e.start) for e in train] == [(s, j) for s in range(lo, lo + 18) for j in range(2)]
    assert len(train) == len(test) == 36
    assert not {e.reference for e in train} & {e.reference for e in test}
    assert math.isfinite(sum(e.plant_factor for e in train))


def test_a_batch_runs_on_one_blas_thread_whatever_the_process_had(monkeypatch):
    """run_batch sets OpenBLAS to one thread for the run and restores it after: an agent's 36-row batch (where
    OpenBLAS would use its threads, and its float32 sums then depend on how many) gives the bits of one thread
    in a process set to two."""
    from smc_gym import closed_loop as cl
    from smc_gym.leaderboard import run as lb_run

    before = lb_run.blas_threads(None)
    if before is None:
        pytest.skip("numpy is not linked to OpenBLAS here")
    lb_run.blas_threads(2)
    seen = []
    real = lb_run.closed_loop

    def spy(*a, **kw):
        seen.append(lb_run.blas_threads(None))
        return real(*a, **kw)

    monkeypatch.setattr(lb_run, "closed_loop", spy)
    proto = load_protocol()
    b = splits.split_batches(proto, "test", horizon=0.02)[0]
    n = 36
    job = lb_plan.Job(b.scenario.to_dict(), "ppo", np.arange(n), np.arange(n), np.repeat(b.q0[:1], n, 0),
                      np.repeat(b.dq0[:1], n, 0), np.full(n, np.nan), np.zeros(0, dtype=np.int64), 0.5,
                      options={"p": np.repeat(b.options["p"][:1], n, 0)}, episodes={k: np.repeat(v[:1], n) for k, v in
                                                                                 b.episodes.items()})
    one = lb_run.run_batch(job)
    assert seen == [1] and lb_run.blas_threads(None) == 2  # restored
    sc = b.scenario
    env = smc_gym.envs.make_env(sc, n)
    lb_run.blas_threads(1)
    single = cl.closed_loop(env, policies.make_policy("ppo", env), seeds=range(n),
                         options={"q0": job.q0, "dq0": job.dq0, **job.options})
    lb_run.blas_threads(before)
    for c, v in one.metrics.items():
        np.testing.assert_array_equal(v, single.metrics[c], err_msg=c)


def test_tracks_are_opt_in_and_all_selects_every_track():
    from smc_gym.tracks import track_names

    assert lb_plan.select_tracks(None) == () and lb_plan.select_tracks("none") == ()
    assert [t.name for t in lb_plan.select_tracks("all")] == track_names()
