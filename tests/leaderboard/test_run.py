"""The evaluator's streamed metrics (issue 14, bounded work) on a real batch: a row that fails late, with
the second half of its episode starting in a chunk already reduced, is rerun with known lengths, and
every value equals the batch reduced in one chunk."""
import numpy as np
import pytest

from smc_gym import closed_loop as cl
from smc_gym import metrics as m
from smc_gym import policies
from smc_gym.leaderboard import plan as lp
from smc_gym.leaderboard import run as lr

KICK_STEP = 300  #: from this step on, row 1 gets the full torque and leaves the joint speed limit


class _Kick:
    """computed-torque, except that row 1 is driven at +tau_max from :data:`KICK_STEP` on."""

    def __init__(self, env):
        self.base = policies.make_policy("computed-torque", env)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        k = np.zeros(len(observation), np.int64) if state is None else state[1]
        if episode_start is not None:
            k = np.where(episode_start, 0, k)
        base_state = None if state is None else state[0]
        action, base_state = self.base.predict(observation, base_state, episode_start, deterministic)
        action = action.copy()
        action[1] = np.where(k[1] >= KICK_STEP, 1.0, action[1])
        return action, (base_state, k + 1)


@pytest.fixture
def kick_job():
    before = dict(policies._REGISTRY)
    policies.register_policy("kick-test", lambda env, **kw: _Kick(env), overwrite=True)
    plan = lp.build_plan(lp.PlanRequest(("case1",), ("kick-test",), 3, 0, 0.8), notice=lambda msg: None)
    lp._BUILT.clear()
    yield plan.jobs[0]
    lp._BUILT.clear()
    policies._REGISTRY.clear()
    policies._REGISTRY.update(before)


def _run(job, monkeypatch, chunk):
    monkeypatch.setattr(m, "CHUNK_STEPS", chunk)
    calls = []
    run = cl._run
    monkeypatch.setattr(cl, "_run", lambda *a, **k: calls.append(a[4:]) or run(*a, **k))
    return lr.run_batch(job), calls


def test_a_late_failure_is_rerun_and_equals_the_one_chunk_reduction(kick_job, monkeypatch):
    whole, calls_whole = _run(kick_job, monkeypatch, 100_000)  # one chunk: every row exact in one run
    assert len(calls_whole) == 1
    n = whole.n_steps
    assert whole.failure[1] and KICK_STEP < n[1] < whole.max_steps and (n[[0, 2]] == whole.max_steps).all()
    streamed, calls = _run(kick_job, monkeypatch, 16)  # row 1's second half starts chunks before its end
    assert len(calls) == 2 and calls[1][0] == n[1]  # the rerun goes as far as the failed row's end
    assert streamed.n_steps.tolist() == n.tolist() and streamed.failure == whole.failure
    for col, v in whole.metrics.items():
        np.testing.assert_allclose(streamed.metrics[col], v, rtol=1e-12, atol=0, err_msg=col)
    np.testing.assert_array_equal(streamed.trace["e"], whole.trace["e"])


def test_without_the_rerun_the_failed_rows_second_half_would_be_wrong(kick_job, monkeypatch):
    whole, _ = _run(kick_job, monkeypatch, 100_000)
    monkeypatch.setattr(m, "CHUNK_STEPS", 16)
    _, env, policy = kick_job.build()
    rec = cl._run(env, policy, list(kick_job.seeds), {"q0": kick_job.q0, "dq0": kick_job.dq0}, env.max_steps,
                  kick_job.settle_threshold_deg)
    assert rec.metrics.exact.tolist() == [True, False, True]
    once = rec.metrics.result()
    assert not np.allclose(once["rmse_2nd_half_deg"][1], whole.metrics["rmse_2nd_half_deg"][1], rtol=1e-6)
    np.testing.assert_allclose(once["rmse_deg"], whole.metrics["rmse_deg"], rtol=1e-12)


def test_without_the_rerun_the_inexact_values_are_nan_not_wrong(kick_job, monkeypatch):
    whole, _ = _run(kick_job, monkeypatch, 100_000)
    monkeypatch.setattr(m, "CHUNK_STEPS", 16)
    _, env, policy = kick_job.build()
    res = cl.closed_loop(env, policy, seeds=kick_job.seeds, options={"q0": kick_job.q0, "dq0": kick_job.dq0},
                         rerun=False)
    assert np.isnan(res.metrics["rmse_2nd_half_deg"][1]).all() and np.isfinite(res.metrics["rmse_2nd_half_deg"][[0, 2]]).all()
    np.testing.assert_allclose(res.metrics["rmse_deg"], whole.metrics["rmse_deg"], rtol=1e-12)
