"""python -m smc_gym.tune --sampler: the values, TPE as the unchanged default, NSGA-II's seeded reruns and
resumes, its in-memory mirror written to study.db after every batch, and its faults. Every study is a few
trials on a 0.15 s scenario."""
from __future__ import annotations

import csv
from pathlib import Path

import optuna
import pytest


import smc_gym.tuning.space as space_mod
from smc_gym.tune import main
from smc_gym.tuning.gains import TuneSettings, open_study, run_study
from smc_gym.tuning.study import SAMPLERS, Interrupted

from conftest import tune_argv



def _argv(short, out, *extra, trials=7, batch=3, seed="3", sampler="nsga2"):
    return tune_argv(short, out, "--sampler", sampler, *extra, trials=trials, batch=batch, seed=seed)


def _study(out):
    return optuna.load_study(study_name="proposed@short-light", storage=f"sqlite:///{Path(out) / 'study.db'}")


def _rows(out) -> list[dict]:
    with open(Path(out) / "trials.csv") as fh:
        return list(csv.DictReader(fh))


def test_the_values():
    assert SAMPLERS == ("tpe", "nsga2")


def test_the_default_is_the_seeded_constant_liar_tpe(short, tmp_path):
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
    settings = TuneSettings("proposed", (str(short),), 1, tmp_path / "a", seed=5)
    assert settings.sampler == "tpe"
    sampler = open_study(settings).sampler
    assert type(sampler) is optuna.samplers.TPESampler
    assert sampler._multivariate and sampler._constant_liar
    same_seed = optuna.samplers.TPESampler(seed=5)._rng.rng.get_state()[1]  # seed + 0 trials in the study
    assert (sampler._rng.rng.get_state()[1] == same_seed).all()
    nsga = open_study(TuneSettings("proposed", (str(short),), 1, tmp_path / "b", seed=5, sampler="nsga2", batch=4))
    assert type(nsga.sampler) is optuna.samplers.NSGAIISampler and nsga.sampler._population_size == 4


def test_a_tpe_run_records_no_sampler(short, tmp_path):
    assert main(_argv(short, tmp_path / "t", trials=4, sampler="tpe")) == 0
    assert "sampler" not in _study(tmp_path / "t").user_attrs["runs"][0]
    text = (tmp_path / "t" / "best.yaml").read_text()
    assert "(Optuna TPE with" in text and "sampler" not in text.split("command:")[1].split("\n")[0].split("(+")[1]


def test_a_seeded_nsga2_rerun_is_byte_identical(short, tmp_path):
    for d in ("a", "b"):
        assert main(_argv(short, tmp_path / d)) == 0
    assert (tmp_path / "a" / "trials.csv").read_bytes() == (tmp_path / "b" / "trials.csv").read_bytes()
    assert (tmp_path / "a" / "best.yaml").read_bytes() == (tmp_path / "b" / "best.yaml").read_bytes()
    study = _study(tmp_path / "a")
    assert len(study.trials) == 7 and all(t.state.is_finished() for t in study.trials)
    assert study.user_attrs["runs"][0]["sampler"] == "nsga2"
    assert set(study.user_attrs["time_s"]) == {"ask", "evaluate", "tell"}
    assert "(Optuna NSGA-II with" in (tmp_path / "a" / "best.yaml").read_text()
    # the generations NSGA-II keeps in the trials' system attrs reached study.db
    assert any(t.system_attrs for t in study.trials[1:])
    other = _rows(tmp_path / "a")
    assert main(_argv(short, tmp_path / "c", seed="4")) == 0
    assert _rows(tmp_path / "c") != other  # the seed is used


def test_a_resumed_nsga2_study_continues(short, tmp_path):
    out = tmp_path / "r"
    assert main(_argv(short, out, trials=4)) == 0
    first = _rows(out)
    assert main(_argv(short, out, trials=6)) == 0
    rows = _rows(out)
    assert len(rows) == 10 and rows[:4] == first
    assert [r["number"] for r in rows] == [str(i) for i in range(10)]
    assert len(_study(out).user_attrs["runs"]) == 2
    fresh = {tuple(r.items()) for r in rows[4:]}
    assert not fresh & {tuple(r.items()) for r in first}  # new draws, not a replay


def test_interrupted_nsga2_batch_is_failed_in_study_db(short, tmp_path, monkeypatch):
    calls = {"n": 0}
    real = space_mod.evaluate_candidates

    def interrupt_second_batch(*a, **kw):
        calls["n"] += 1
        if calls["n"] == 3:  # the start, one batch, then Ctrl-C
            raise KeyboardInterrupt
        return real(*a, **kw)

    monkeypatch.setattr(space_mod, "evaluate_candidates", interrupt_second_batch)
    (tmp_path / "i").mkdir()
    settings = TuneSettings("proposed", (str(short),), 7, tmp_path / "i", seed=3, batch=3, jobs=1,
                            sampler="nsga2", progress=False)
    with pytest.raises(Interrupted):
        run_study(settings)
    study = _study(tmp_path / "i")
    states = [t.state.name for t in study.trials]
    assert states[:4] == ["COMPLETE"] * 4 and states[4:] == ["FAIL"] * 3, states
    assert {t.user_attrs["reason"] for t in study.trials[4:]} == {"interrupted"}


@pytest.mark.parametrize(("kw", "needle"), [
    (dict(sampler="cmaes"), "--sampler 'cmaes': allowed: tpe, nsga2"),
    (dict(batch=1), "--batch 1: --sampler nsga2 needs a population of at least 2"),
])
def test_bad_values_are_one_line_exit_2(short, tmp_path, capsys, kw, needle):
    assert main(_argv(short, tmp_path / "x", **kw)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and needle in err[0], err
    assert not (tmp_path / "x").exists()
