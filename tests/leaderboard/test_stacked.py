"""An agent's training seeds share one batch (plan._stacked, policies.agents.StackedAgentPolicy): each
seed's block of rows equals that seed's own run, and the leaderboard's rows equal the per-seed jobs'."""
import numpy as np
import pytest

from smc_gym.envs import make_env
from smc_gym.leaderboard import plan as P
from smc_gym.leaderboard.plan import PlanRequest, build_plan
from smc_gym.leaderboard.run import run_all
from smc_gym.policies import make_policy
from smc_gym.policies.agents import AGENTS_DIR, StackedAgentPolicy, agent_seeds


@pytest.mark.parametrize("name", ["residual-sac", "ppo"])
def test_each_block_acts_as_its_seed_alone(name):
    seeds = agent_seeds(AGENTS_DIR / name)[:2]
    assert len(seeds) == 2
    env = make_env("case1", 6)
    obs, _ = env.reset(seed=0)
    stack = StackedAgentPolicy([make_policy(name, env, seed=k) for k in seeds], [4, 2])
    alone = [make_policy(name, make_env("case1", n), seed=k) for k, n in zip(seeds, (4, 2), strict=True)]
    state, states = None, [None, None]
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs = obs + rng.normal(scale=0.01, size=obs.shape)
        a, state = stack.predict(obs, state, None, True)
        parts = []
        for j, (lo, hi) in enumerate(((0, 4), (4, 6))):
            b, states[j] = alone[j].predict(obs[lo:hi], states[j], None, True)
            parts.append(b)
        np.testing.assert_array_equal(a, np.concatenate(parts))
        if state is not None:
            np.testing.assert_array_equal(state, np.concatenate(states))
    with pytest.raises(ValueError, match="exactly 6 rows"):
        stack.predict(obs[:5], None, None, True)
    with pytest.raises(ValueError, match="expected one block each"):
        StackedAgentPolicy(alone, [4])


def _runs(req, stacked: bool, monkeypatch):
    if not stacked:
        monkeypatch.setattr(P, "_stackable", lambda policies: False)
    plan = build_plan(req, notice=lambda m: None)
    monkeypatch.undo()
    return plan, run_all(plan, 1, progress=False)


def test_the_plan_stacks_an_agents_seeds_and_its_rows_equal_the_per_seed_jobs(monkeypatch):
    req = PlanRequest(scenarios=("case2", "initial-conditions"), controllers=("residual-sac",), splits=("test",),
                      horizon=0.3)
    plan, stacked = _runs(req, True, monkeypatch)
    seeds = agent_seeds(AGENTS_DIR / "residual-sac")
    assert len(plan.jobs) == 3 and all(j.stack == tuple(seeds) for j in plan.jobs)  # one job per scenario, split
    plan1, single = _runs(req, False, monkeypatch)
    assert len(plan1.jobs) == 3 * len(seeds)
    for x, y in zip(stacked, single, strict=True):
        assert (x.scenario, x.controller) == (y.scenario, y.controller)
        ox, oy = np.lexsort((x.seeds, x.train_seed)), np.lexsort((y.seeds, y.train_seed))
        np.testing.assert_array_equal(x.train_seed[ox], y.train_seed[oy])
        np.testing.assert_array_equal(x.seeds[ox], y.seeds[oy])
        np.testing.assert_array_equal(x.ic[ox], y.ic[oy])
        np.testing.assert_array_equal(x.trace_rows, y.trace_rows)  # the default seed's traces, same rows
        np.testing.assert_array_equal(x.trace["q"], y.trace["q"])
        for c in x.metrics:
            if x.scenario == "initial-conditions":  # its other seeds' blocks hold fewer rows (no sweep rows):
                # the actor's float32 products over another number of rows round differently in the last bits
                np.testing.assert_allclose(x.metrics[c][ox], y.metrics[c][oy], rtol=1e-6, atol=1e-9)
            else:
                np.testing.assert_array_equal(x.metrics[c][ox], y.metrics[c][oy])
        if x.episodes is not None:
            for c in x.episodes:
                np.testing.assert_array_equal(np.asarray(x.episodes[c])[ox], np.asarray(y.episodes[c])[oy])
