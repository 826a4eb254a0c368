"""smc_gym.closed_loop: the one closed loop reduces exactly what the full-trace metrics reduce, with one
rule for a failed row, and its optional records (traces, windows)."""
import gymnasium as gym
import numpy as np
import pytest

import smc_gym
from smc_gym.closed_loop import closed_loop
from smc_gym.metrics import METRICS, episode_metrics


def _venv(n, **kw):
    return gym.make_vec("TwoLinkTracking-v0", num_envs=n, vectorization_mode="vector_entry_point", **kw)


def _full_trace(venv, policy, seeds, steps=None):
    """The oracle: every step kept, (T, N, 2) arrays of e, tau, action, and the terminating step per row."""
    obs, _ = venv.reset(seed=list(seeds))
    E, TAU, A, state, start = [], [], [], None, np.ones(venv.num_envs, bool)
    ended = np.full(venv.num_envs, -1)
    for k in range(steps or venv.max_steps):
        a, state = policy.predict(obs, state=state, episode_start=start)
        obs, _, term, trunc, info = venv.step(a)
        E.append(np.broadcast_to(info.get("tracking_error", 0.0), (venv.num_envs, 2)).copy())
        TAU.append(np.broadcast_to(info.get("torque", 0.0), (venv.num_envs, 2)).copy())
        A.append(np.asarray(a, np.float64).copy())
        ended = np.where(term & (ended < 0), k, ended)
        start = term | trunc
    return np.array(E), np.array(TAU), np.array(A), ended


@pytest.mark.parametrize("scenario", ["case1", "case2"])
def test_every_metric_equals_the_full_trace_reduction(scenario):
    venv = _venv(3, scenario=scenario, horizon=0.3)
    policy = smc_gym.make_policy("proposed", venv)
    res = closed_loop(venv, policy, seeds=[0, 1, 2])
    E, TAU, A, _ = _full_trace(venv, policy, [0, 1, 2])
    want = episode_metrics(E, TAU, A, venv.dt)
    assert set(res.metrics) == {m.column for m in METRICS}
    for col, v in want.items():
        np.testing.assert_allclose(res.metrics[col], v, rtol=1e-12, err_msg=col)
    assert (res.n_steps == 300).all() and not res.terminated.any() and res.failure == ["", "", ""]


class _Push:
    """Full torque on rows ``rows`` (they exceed the joint speed limit and terminate), zero on the others."""

    def __init__(self, rows):
        self.rows = list(rows)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        a = np.zeros((len(obs), 2), np.float32)
        a[self.rows] = 1.0
        return a, state


def test_a_failed_row_is_reduced_over_its_own_steps_the_others_over_the_horizon():
    venv = _venv(3, scenario="case1", horizon=2.0, max_joint_speed=5.0)
    res = closed_loop(venv, _Push([0, 2]), seeds=[0, 1, 2])
    assert res.terminated.tolist() == [True, False, True] and res.failure[0] and res.failure[2] and not res.failure[1]
    assert res.n_steps[1] == 2000 and (res.n_steps[[0, 2]] < 2000).all()
    E, TAU, A, ended = _full_trace(venv, _Push([0, 2]), [0, 1, 2])
    assert (ended[[0, 2]] + 1 == res.n_steps[[0, 2]]).all()  # to and including the terminating step
    want = episode_metrics(E, TAU, A, venv.dt, n_steps=res.n_steps)
    for col, v in want.items():  # finite numbers of its own steps: no inf stands in for a failure
        np.testing.assert_allclose(res.metrics[col], v, rtol=1e-12, err_msg=col)
    assert np.isfinite(res.metrics["rmse_deg"]).all()


def test_trace_rows_and_windows():
    venv = _venv(2, scenario="case1", horizon=0.4)
    policy = smc_gym.make_policy("proposed", venv)
    res = closed_loop(venv, policy, seeds=[0, 1], trace_rows=[1], windows=[(0, 200), (200, 400)])
    E, TAU, A, _ = _full_trace(venv, policy, [0, 1])
    np.testing.assert_array_equal(res.trace["e"][:, 0], E[:, 1])
    assert res.trace["v"].shape == (400, 1, 3, 2)  # the SMC says its state is worth a trace
    for (a, b), got in zip([(0, 200), (200, 400)], res.windows, strict=True):
        want = episode_metrics(E[a:b], TAU[a:b], A[a:b], venv.dt)
        np.testing.assert_allclose(got["aae_deg"], want["aae_deg"], rtol=1e-12)
    pid = smc_gym.make_policy("pid", venv)
    assert closed_loop(venv, pid, seeds=[0, 1], trace_rows=[0]).trace["v"] is None  # pid has no state_trace


def test_bad_arguments():
    with pytest.raises(ValueError, match="one per row"):
        closed_loop(_venv(2), _Push([]), seeds=[0])
    with pytest.raises(ValueError, match="steps=0"):
        closed_loop(_venv(2), _Push([]), seeds=[0, 1], steps=0)
    with pytest.raises(ValueError, match="window"):
        closed_loop(_venv(2, horizon=0.1), _Push([]), seeds=[0, 1], windows=[(50, 200)])


class _Shaped:
    """Zero torque with a state shaped like the SMC's v_hat (N, 3, 2), and an opinion on tracing it."""

    def __init__(self, state_trace):
        if state_trace is not None:
            self.state_trace = state_trace

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(obs), 2), np.float32), np.ones((len(obs), 3, 2))


@pytest.mark.parametrize("says, kept", [(None, False), (False, False), (True, True)])
def test_the_state_is_traced_only_when_the_policy_says_so(says, kept):
    venv = _venv(2, scenario="case1", horizon=0.05)
    res = closed_loop(venv, _Shaped(says), seeds=[0, 1], trace_rows=[0])
    assert (res.trace["v"] is not None) == kept  # asked, not sniffed from the shape
