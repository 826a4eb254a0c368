"""The effort metrics an effort track budgets (smc_gym.tracks): chattering rate [N m/s] and energy [N^2 m^2 s],
against hand computations, through the streamed registry, and the rate's independence of dt."""
import numpy as np
import pytest

from smc_gym import metrics as m


def _batch(tau):
    """(T, 1, 2) e, tau, action for a torque sequence (T, 2)."""
    tau = np.asarray(tau, dtype=np.float64)[:, None, :]
    return np.zeros_like(tau), tau, np.zeros_like(tau)


def test_chattering_rate_and_energy_by_hand():
    # joint 1: 0, 3, -1, -1, 2 N m -> total variation 3 + 4 + 0 + 3 = 10 N m over 5 x 0.01 s = 200 N m/s;
    #          energy (0 + 9 + 1 + 1 + 4) x 0.01 = 0.15 N^2 m^2 s
    # joint 2: 2 N m throughout -> rate 0, energy 5 x 4 x 0.01 = 0.2
    tau = [[0, 2], [3, 2], [-1, 2], [-1, 2], [2, 2]]
    dt = 0.01
    np.testing.assert_allclose(m.chattering_rate(np.asarray(tau, float), dt), [200.0, 0.0], rtol=1e-12)
    out = m.episode_metrics(*_batch(tau), dt)
    np.testing.assert_allclose(out["chattering_rate_Nm_s"], [[200.0, 0.0]], rtol=1e-12)
    np.testing.assert_allclose(out["control_effort_N2m2s"], [[0.15, 0.2]], rtol=1e-12)
    assert m.metric("chattering_rate_Nm_s").unit == "N m/s"


def test_chattering_rate_streamed_across_chunks_and_early_ends():
    # 3 rows, 300 steps (the stream reduces every CHUNK_STEPS = 128): row i's episode is its first n_i steps
    rng = np.random.default_rng(3)
    T, dt = 300, 1e-3
    tau = rng.normal(0.0, 5.0, (T, 3, 2))
    n = np.array([300, 129, 7])
    out = m.episode_metrics(np.zeros_like(tau), tau, np.zeros_like(tau), dt, n_steps=n)
    for i, k in enumerate(n):
        np.testing.assert_allclose(out["chattering_rate_Nm_s"][i], m.chattering_rate(tau[:k, i], dt), rtol=1e-12)
        np.testing.assert_allclose(out["chattering_rate_Nm_s"][i],
                                   np.abs(np.diff(tau[:k, i], axis=0)).sum(axis=0) / (k * dt), rtol=1e-12)


def _signal(t):
    """[N m] a smooth torque with a fast ripple (a continuous signal, sampled below)."""
    return np.stack([50 * np.sin(2 * np.pi * 3 * t) + 20 * np.sin(2 * np.pi * 0.5 * t),
                     5 * np.sin(2 * np.pi * 40 * t)], axis=-1)


@pytest.mark.parametrize("horizon", [2.0, 4.0])
def test_chattering_rate_does_not_depend_on_dt(horizon):
    # the same continuous signal at dt = 1 ms and 0.25 ms: the rate agrees within the discretisation, while
    # the mean jump per step (total variation / steps) scales with dt; over 2 s and 4 s (whole periods) the
    # rate is the same, while the total variation doubles
    rates, per_step = [], []
    for dt in (1e-3, 2.5e-4):
        t = (np.arange(round(horizon / dt)) + 1) * dt
        tau = _signal(t)
        out = m.episode_metrics(*(_batch(tau)), dt)
        rates.append(out["chattering_rate_Nm_s"][0])
        per_step.append(out["chattering_Nm"][0] / len(t))
    # sampling at dt misses each extremum of a sine of frequency f by at most 1 - cos(pi f dt) of its amplitude
    # (0.79 % for 40 Hz at 1 ms, 0.049 % at 0.25 ms): the discretisation bound of the sampled total variation
    bound = 1 - np.cos(np.pi * 40 * 1e-3)
    np.testing.assert_allclose(rates[0], rates[1], rtol=bound)
    np.testing.assert_allclose(per_step[0] / per_step[1], [4.0, 4.0], rtol=5e-3)
    # exact value: the continuous total variation per second, 4 x amplitude x frequency for a pure sine
    np.testing.assert_allclose(rates[1][1], 4 * 5 * 40, rtol=1e-3)


def test_energy_does_not_depend_on_dt():
    out = []
    for dt in (1e-3, 2.5e-4):
        t = (np.arange(round(2.0 / dt)) + 1) * dt
        out.append(m.episode_metrics(*(_batch(_signal(t))), dt)["control_effort_N2m2s"][0])
    # the integral of tau^2: (50^2 + 20^2) / 2 x 2 s and 5^2 / 2 x 2 s
    np.testing.assert_allclose(out[0], out[1], rtol=1e-3)
    np.testing.assert_allclose(out[1], [(50**2 + 20**2) / 2 * 2.0, 5**2 / 2 * 2.0], rtol=1e-3)
