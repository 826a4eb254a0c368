"""The study core (smc_gym.tuning.study) with a toy space: several objectives and a constraint reach
trials.csv, front.csv holds exactly the non-dominated feasible trials (an independent brute-force
check), the best trial is the feasible one lowest in the first objective, a resume adds trials and
refuses other objectives; and the gain study's ``--objectives`` writes the front of a real study."""
from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest

from smc_gym.tuning.report import write_outputs
from smc_gym.tuning.study import Objective, Outcome, TuneError, best_trial, run, seeded_study

X_MAX = 1.5  #: the toy constraint: x <= X_MAX


class Toy:
    """f1 = x^2, f2 = (x - 2)^2 + y^2 (both minimized), feasible when x <= X_MAX; x, y in [-1, 3]."""

    objectives = (Objective("f1", "f1"), Objective("f2", "f2"))
    columns = ("feasible", "x", "y")

    def __init__(self):
        self.evaluated = 0

    def start_params(self):
        return {"x": 0.0, "y": 0.0}

    def suggest(self, cands):
        for c in cands:
            c.values = {k: c.trial.suggest_float(k, -1.0, 3.0) for k in ("x", "y")}
            c.config = dict(c.values)

    def evaluate(self, cands):
        self.evaluated += len(cands)
        return [(c.config["x"] ** 2, (c.config["x"] - 2.0) ** 2 + c.config["y"] ** 2) for c in cands]

    def feasible(self, cand, result):
        f1, f2 = result
        return Outcome("COMPLETE", [f1, f2], {"x_max": cand.values["x"] - X_MAX}, {"f1": f1, "f2": f2, **cand.values})

    def row(self, t):
        ua = t.user_attrs
        return [str(ua.get("feasible")).lower(), repr(ua["x"]), repr(ua["y"])]

    def best_yaml(self, study):
        best = best_trial(study)
        return None if best is None else f"x: {best.user_attrs['x']!r}\n"


def _rows(text: str) -> list[dict]:
    return list(csv.DictReader(io.StringIO(text)))


def _front(rows: list[dict]) -> list[str]:
    """The numbers of the non-dominated feasible rows, by brute force over trials.csv."""
    ok = [r for r in rows if r["state"] == "COMPLETE" and r["feasible"] == "true"]
    f = {r["number"]: (float(r["f1"]), float(r["f2"])) for r in ok}

    def dominates(a, b):
        return all(x <= y for x, y in zip(a, b, strict=True)) and any(x < y for x, y in zip(a, b, strict=True))

    return [n for n in f if not any(dominates(f[m], f[n]) for m in f if m != n)]


@pytest.mark.parametrize(("sampler", "memory"), [("nsga2", True), ("tpe", False)])
def test_two_objectives_and_a_constraint_give_the_front(tmp_path, sampler, memory):
    space = Toy()
    study = seeded_study(tmp_path, "toy", 0, sampler=sampler, population=8, directions=("minimize", "minimize"))
    run(study, space, 33, tmp_path, batch=8, memory=memory)
    assert space.evaluated == 33  # the start alone, then 4 batches of 8
    assert write_outputs(study, space, tmp_path, tool="test", figures=False) == ["trials.csv", "front.csv", "best.yaml"]
    rows = _rows((tmp_path / "trials.csv").read_text())
    assert list(rows[0]) == ["number", "state", "f1", "f2", "feasible", "x", "y"] and len(rows) == 33
    assert {r["feasible"] for r in rows} == {"true", "false"}  # the constraint bites
    for r in rows:  # every objective, as the space computed it
        x, y = float(r["x"]), float(r["y"])
        assert float(r["f1"]) == x**2 and float(r["f2"]) == (x - 2.0) ** 2 + y**2
        assert (r["feasible"] == "true") == (x <= X_MAX)
    front = _rows((tmp_path / "front.csv").read_text())
    assert [r["number"] for r in front] == _front(rows) and len(front) >= 2
    assert all(r == rows[int(r["number"])] for r in front)  # the same cells as in trials.csv
    feasible = [r for r in rows if r["feasible"] == "true"]
    best = min(feasible, key=lambda r: (float(r["f1"]), int(r["number"])))
    assert (tmp_path / "best.yaml").read_text() == f"x: {float(best['x'])!r}\n"


def test_a_resume_adds_trials_and_keeps_the_objectives(tmp_path):
    space = Toy()
    run(seeded_study(tmp_path, "toy", 0, sampler="nsga2", population=4, directions=("minimize", "minimize")),
        space, 5, tmp_path, batch=4, memory=True)
    study = seeded_study(tmp_path, "toy", 0, sampler="nsga2", population=4, directions=("minimize", "minimize"))
    run(study, space, 4, tmp_path, batch=4, memory=True)
    assert [t.number for t in study.trials] == list(range(9)) and space.evaluated == 9  # no second start
    with pytest.raises(TuneError, match="objectives minimize, minimize; this run asks for minimize"):
        seeded_study(tmp_path, "toy", 0, directions=("minimize",))


def test_the_gain_study_writes_its_front(tmp_path):
    from smc_gym.tune import main

    short = tmp_path / "short-light.yaml"
    short.write_text("extends: light-arm\nname: short-light\nhorizon: 0.15\n")
    out = tmp_path / "out"
    argv = ["--controller", "proposed", "--scenarios", str(short), "--trials", "9", "--batch", "4", "--jobs", "1",
            "--sampler", "nsga2", "--objectives", "rmse_deg,peak_torque", "--out", str(out), "--no-progress",
            "--no-figures"]
    assert main(argv) in (0, 1)
    rows = _rows((out / "trials.csv").read_text())
    assert list(rows[0])[:6] == ["number", "state", "rmse_deg", "peak_torque_Nm", "chattering_Nm", "feasible"]
    front = _rows((out / "front.csv").read_text())
    ok = [r for r in rows if r["state"] == "COMPLETE" and r["feasible"] == "true"]
    f = {r["number"]: (float(r["rmse_deg"]), float(r["peak_torque_Nm"])) for r in ok}
    expect = [n for n in f if not any(all(a <= b for a, b in zip(f[m], f[n], strict=True)) and f[m] != f[n] for m in f)]
    assert [r["number"] for r in front] == expect and expect
    assert main([*argv[:-6], "--objectives", "rmse_deg", *argv[-4:]]) == 2  # a resume with other objectives


def test_an_unknown_objective_is_one_line(tmp_path, capsys):
    from smc_gym.tune import main

    assert main(["--controller", "proposed", "--scenarios", "light-arm", "--trials", "1", "--objectives", "rmse,effort",
                 "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --objectives rmse,effort: allowed")
    assert not Path(tmp_path / "x").exists()
