"""Per-row gains: one policy, a gain set per row of the vector env; the tunable-gain schema."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from smc_gym.config_io import ConfigError
from smc_gym.control import load_controller_config
from smc_gym.control.schema import check, tunable_gains
from smc_gym.envs import OBS_E
from smc_gym.policies import SMCPolicy, make_policy

from conftest import random_observations


ENV_ARGS = {"scenario": "light-arm", "horizon": 0.2}  #: the conftest ``env`` fixture


def _observations(n, seed=0):
    obs = random_observations(n, seed)
    obs[::2, OBS_E] *= 1e-3  # some rows inside |e| < mu
    return obs


ROWS = [{"k1": 2.0}, {"k1": 5.0, "k3": 10.0}, {"mu": [0.01, 0.05], "w1": 0.1}, {"p1": 0.5, "boundary_layer": 0.05}]


@pytest.mark.parametrize("name", ["proposed", "controller2", "controller3", "controller4"])
def test_row_gains_equal_one_policy_per_row(env, name):
    base = load_controller_config(name)
    rows = [{k: v for k, v in r.items() if k in _names(base)} for r in ROWS]
    policy = SMCPolicy.with_row_gains(base, env, rows)
    assert policy.n_rows == 4 and policy.config is None and len(policy.configs) == 4
    obs = _observations(4)
    state = np.random.default_rng(1).uniform(0, 0.2, (4, 3, 2))
    actions, new_state = policy.predict(obs, state)
    for i, row in enumerate(rows):
        single = make_policy(name, env, **row)
        a, s = single.predict(obs[i], state[i])
        np.testing.assert_allclose(actions[i], a, rtol=1e-12, atol=0)
        np.testing.assert_allclose(new_state[i], s[0], rtol=1e-12, atol=1e-300)
    # the rows really differ (else the test above proves nothing)
    assert len({tuple(a) for a in actions}) == 4 or name != "proposed"


def _names(cfg):
    return {g.name.split(".")[-1] for g in tunable_gains(cfg)}


def test_make_policy_with_row_arrays_and_row_gains(env):
    k1 = np.array([[2.0, 2.0], [3.0, 4.0], [5.0, 5.0]])
    by_array = make_policy("proposed", env, k1=k1, k3=[1.0, 2.0])
    by_list = make_policy("proposed", env, row_gains=[{"k1": list(r)} for r in k1], k3=[1.0, 2.0])
    assert by_array.configs == by_list.configs
    assert by_array.configs[1].reaching.k1 == (3.0, 4.0) and by_array.configs[1].reaching.k3 == (1.0, 2.0)
    column = make_policy("proposed", env, k2=np.array([[1.0], [2.0], [3.0]]))
    assert [c.reaching.k2 for c in column.configs] == [1.0, 2.0, 3.0]
    obs = _observations(3)
    np.testing.assert_array_equal(by_array.predict(obs)[0], by_list.predict(obs)[0])
    with pytest.raises(ValueError, match="exactly 3 rows"):
        by_array.predict(obs[:2])
    with pytest.raises(ValueError, match="exactly 3 rows"):
        by_array.predict(obs[0])


def test_row_gains_in_the_native_vector_env_equal_separate_runs():
    n, steps = 3, 150
    vec = gym.make_vec("TwoLinkTracking-v0", num_envs=n, vectorization_mode="vector_entry_point", scenario="light-arm")
    rows = [{"k3": 2.0}, {"k3": 10.0}, {"k1": 4.0, "boundary_layer": 0.1}]
    policy = make_policy("proposed", vec, row_gains=rows)
    obs, _ = vec.reset(seed=0)
    state = None
    for _ in range(steps):
        actions, state = policy.predict(obs, state)
        obs, *_ = vec.step(actions)
    for i in range(n):
        single = gym.make("TwoLinkTracking-v0", scenario="light-arm")
        p = make_policy("proposed", single, **rows[i])
        o, _ = single.reset(seed=i)
        s = None
        for _ in range(steps):
            a, s = p.predict(o, s)
            o, *_ = single.step(a)
        np.testing.assert_allclose(o, obs[i], rtol=1e-9, atol=1e-9)


def test_row_errors_name_the_row_the_gain_and_the_range(env):
    with pytest.raises(ConfigError, match=r"^row 2: .*k1: -1.0 in \[-1.0, 2.0\] is out of range; allowed: k1 > 0 \(Eq. 15\)$"):
        make_policy("proposed", env, k1=np.array([[2.0, 2.0], [3.0, 3.0], [-1.0, 2.0]]))
    # coupled constraint w1 < 2 (a3 - 1) / pi: 0.509 at a3 = 1.8 (w1 = 0.5 passes), 0.318 at a3 = 1.5
    with pytest.raises(ConfigError, match=r"^row 1: .*w1=0.4: allowed 0 <= w1 < 2 \(a3 - 1\) / pi = 0.31831"):
        make_policy("proposed", env, row_gains=[{"w1": 0.5}, {"a3": 1.5}])
    with pytest.raises(ConfigError, match=r"row 1: reaching.kind='power_rate' differs from row 0's 'arctan'"):
        make_policy("proposed", env, row_gains=[{}, {"reaching": "power_rate"}])
    with pytest.raises(ConfigError, match="different lengths"):
        make_policy("proposed", env, k1=np.ones((3, 2)), row_gains=[{}, {}])
    with pytest.raises(ConfigError, match="at least one row"):
        make_policy("proposed", env, row_gains=[])


def test_tunable_gains_schema():
    specs = {g.name: g for g in tunable_gains(load_controller_config("proposed"))}
    assert "reaching.h1" not in specs  # fixed to pi/2 by Eq. (16)
    assert {"surface.c1", "surface.mu", "reaching.k1", "reaching.h4", "adaptive.p1", "boundary_layer"} <= set(specs)
    assert specs["reaching.k3"].default == 2.0 and specs["reaching.k3"].log
    assert specs["surface.w1"].coupled and not specs["surface.c1"].coupled
    cfg = load_controller_config("proposed")
    for g in specs.values():
        assert g.lower < g.upper
        for value in (g.lower, g.upper):  # both ends of every range are valid (coupled ones with w1 = 0)
            check(cfg, **{g.name: value, **({"surface.w1": 0.0} if g.coupled else {})})
    with pytest.raises(ConfigError, match=r"w1=0.6: allowed 0 <= w1 < 2 \(a3 - 1\) / pi = 0.31831"):
        check(cfg, **{"surface.w1": 0.6, "surface.a3": 1.5})
    assert {g.name for g in tunable_gains(load_controller_config("controller4"))} == {
        "surface.c1", "reaching.k1", "reaching.k2", "reaching.b1", "reaching.b2", "adaptive.p1", "adaptive.p2",
        "adaptive.p3", "adaptive.m1", "adaptive.m2", "adaptive.m3", "boundary_layer"}
