"""The compiled SMC step (smc_gym.control.fused) equals the numpy parts bit for bit: every surface and
reaching law, Remark 6's boundary layer, per-row gains, both branches of Eq. (5) and s = 0 in one batch,
and a closed loop on the vector env; parts it does not implement fall back to numpy."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import smc_gym
from smc_gym.control import fused
from smc_gym.control.controller import ControllerConfig
from smc_gym.control.reaching import REACHING_LAWS, DoublePowerReachingLaw
from smc_gym.control.surfaces import SURFACES
from smc_gym.dynamics import KERNEL_CACHE_DIR, TwoLinkArm
from smc_gym.envs import OBS_E, OBS_EDOT
from smc_gym.policies import SMCPolicy, make_policy

from conftest import random_observations


ENV_ARGS = {"scenario": "light-arm", "horizon": 0.2}  #: the conftest ``env`` fixture


def observations(n, seed=0):
    """n observations with errors inside and outside mu = 0.01 rad, a few rows exactly on |e| = mu and
    a few with e = e_dot = 0 (s = 0, sign(s) = 0)."""
    obs = random_observations(n, seed)
    obs[::2, OBS_E] *= 1e-3  # inside mu
    obs[1::5, OBS_E] = [0.01, -0.01]  # on the branch edge
    obs[3::7, OBS_E] = obs[3::7, OBS_EDOT] = 0.0
    return obs


def numpy_step(policy, obs, v_hat):
    """(tau / tau_max, v_hat_next) of the numpy parts (SMCPolicy._torque)."""
    tau, v_next = policy._torque(obs, v_hat)
    return tau * policy._inv_tau_max, v_next


POLICIES = [("proposed", {}), ("controller2", {}), ("controller3", {}), ("controller4", {}),
            ("proposed", {"boundary_layer": [0.05, 0.0]}), ("controller3", {"boundary_layer": 0.2}),
            ("proposed-tuned", {})]


@pytest.mark.parametrize("name, overrides", POLICIES)
@pytest.mark.parametrize("n", [1, 7, 512])
def test_fused_step_equals_the_numpy_parts_bit_for_bit(env, name, overrides, n):
    policy = make_policy(name, env, **overrides)
    obs = observations(n, seed=n)
    v_hat = np.random.default_rng(1).uniform(0.0, 0.3, (n, 3, 2))
    step = fused.fused_step(policy.controller, policy.tau_max)
    assert step is not None
    action, v_next = step.action(obs, v_hat)
    ref_action, ref_v = numpy_step(policy, obs, v_hat)
    np.testing.assert_array_equal(action, ref_action)
    np.testing.assert_array_equal(v_next, ref_v)
    a, s = policy.predict(obs, v_hat)  # predict runs the fused step
    np.testing.assert_array_equal(a, np.clip(ref_action, -1, 1).astype(np.float32))
    np.testing.assert_array_equal(s, ref_v)
    assert n == 1 or len(np.unique(action[:, 0])) > n // 2  # the rows differ


def test_fused_step_with_per_row_gains_equals_the_numpy_parts(env):
    rows = [{"k1": 2.0}, {"k1": 5.0, "k3": 10.0}, {"mu": [0.01, 0.05], "w1": 0.1}, {"p1": 0.5, "boundary_layer": 0.05}]
    policy = SMCPolicy.with_row_gains(smc_gym.control.load_controller_config("proposed"), env, rows)
    obs = observations(4, seed=3)
    v_hat = np.random.default_rng(2).uniform(0.0, 0.2, (4, 3, 2))
    action, v_next = policy._predict(obs, v_hat, True)
    assert policy._fused is not None and policy._fused.SG.shape[1] == 4  # one gain row per batch row
    ref_action, ref_v = numpy_step(policy, obs, v_hat)
    np.testing.assert_array_equal(action, ref_action)
    np.testing.assert_array_equal(v_next, ref_v)


def test_policies_that_have_run_still_stack_and_their_stack_runs_its_own_step(env):
    from smc_gym.control._util import stack_rows

    a, b = make_policy("proposed", env), make_policy("proposed", env, k1=5.0)
    obs = observations(2, seed=5)
    for p in (a, b):
        p.predict(obs)
        assert p._fused is not None
    stacked = stack_rows([a, b])
    stacked.n_rows = 2
    assert "_fused" not in vars(stacked)  # a cache of row 0's gains would be wrong for row 1
    action, v_next = stacked._predict(obs, np.zeros((2, 3, 2)), True)
    ref_action, ref_v = numpy_step(stacked, obs, np.zeros((2, 3, 2)))
    np.testing.assert_array_equal(action, ref_action)
    np.testing.assert_array_equal(v_next, ref_v)
    assert action[0, 0] != action[1, 0]


def test_closed_loop_on_the_vector_env_equals_the_numpy_parts():
    from smc_gym.closed_loop import closed_loop

    venv = gym.make_vec("TwoLinkTracking-v0", num_envs=16, vectorization_mode="vector_entry_point", horizon=0.3,
                        scenario="case2")
    plants = venv.unwrapped.arm.params.as_array() * np.random.default_rng(0).uniform(0.6, 1.6, (16, 1))
    stats = []
    for compiled in (True, False):
        policy = make_policy("proposed", venv)
        if not compiled:
            policy._fused = None  # the numpy parts
        stats.append(closed_loop(venv, policy, seeds=range(16), options={"p": plants}).metrics)
    for name in stats[0]:
        np.testing.assert_array_equal(stats[0][name], stats[1][name], err_msg=name)
    assert np.ptp(stats[0]["rmse_deg"][:, 0]) > 0


def test_other_models_fall_back_to_the_numpy_parts(env):
    class OtherArm(TwoLinkArm):
        pass

    policy = SMCPolicy(smc_gym.control.load_controller_config("proposed"), OtherArm(env.unwrapped.arm.params),
                       env.unwrapped.tau_max, env.unwrapped.dt)
    assert fused.fused_step(policy.controller, policy.tau_max) is None
    obs = observations(3)
    action, state = policy.predict(obs)
    assert policy._fused is None
    ref_action, ref_v = numpy_step(policy, obs, np.zeros((3, 3, 2)))
    np.testing.assert_array_equal(action, np.clip(ref_action, -1, 1).astype(np.float32))
    np.testing.assert_array_equal(state, ref_v)


def test_kernels_cache_outside_the_package():
    package = Path(fused.__file__).resolve().parent.parent
    for k in (fused._surface_bases, fused._surface_rows, fused._torque_rows):
        if k._cache is None or not hasattr(k._cache, "_cache_path"):
            continue  # numba without the cache machinery: nothing is written
        path = Path(k._cache._cache_path).resolve()
        assert package not in (path, *path.parents)
        assert KERNEL_CACHE_DIR.resolve() in path.parents or "NUMBA_CACHE_DIR" in __import__("os").environ


# --- the registries: every surface x reaching law is on the compiled path, or on the list below -------------

#: (surface kind, reaching kind) pairs that run on the numpy parts only (a pair the kernels do not implement
#: must be listed here, and is then checked to fall back, rather than pass every other test off the compiled path)
NUMPY_ONLY: frozenset[tuple[str, str]] = frozenset()
PAIRS = [(s, r) for s in SURFACES for r in REACHING_LAWS]


def test_numpy_only_pairs_are_registered():
    assert set(NUMPY_ONLY) <= set(PAIRS)


@pytest.mark.parametrize("surface, reaching", PAIRS)
def test_every_surface_and_reaching_law_runs_on_the_compiled_path_or_falls_back(env, surface, reaching):
    """Each registered pair with its default gains: predict equals the numpy parts bit for bit, through the
    compiled step unless the pair is listed in NUMPY_ONLY (then through the numpy parts, fused_step None)."""
    config = ControllerConfig(surface=SURFACES[surface](), reaching=REACHING_LAWS[reaching]())
    policy = SMCPolicy.from_env(config, env)
    n = 64
    obs = observations(n, seed=11)
    v_hat = np.random.default_rng(4).uniform(0.0, 0.3, (n, 3, 2))
    ref_action, ref_v = numpy_step(policy, obs, v_hat)
    a, s = policy.predict(obs, v_hat)
    if (surface, reaching) in NUMPY_ONLY:
        assert fused.fused_step(policy.controller, policy.tau_max) is None and policy._fused is None
    else:
        assert policy._fused is not None, f"{surface} x {reaching} is off the compiled path (fused_step None)"
        action, v_next = policy._fused.action(obs, v_hat)
        np.testing.assert_array_equal(action, ref_action)
        np.testing.assert_array_equal(v_next, ref_v)
    np.testing.assert_array_equal(a, np.clip(ref_action, -1, 1).astype(np.float32))
    np.testing.assert_array_equal(s, ref_v)
    assert len(np.unique(ref_action[:, 0])) > n // 2  # the rows differ: the step did compute something


def test_a_reaching_law_the_kernels_do_not_know_falls_back_to_the_numpy_parts(env, monkeypatch):
    """The fallback NUMPY_ONLY relies on: a registered law without a kernel runs the numpy parts, unchanged."""

    @dataclass(frozen=True)
    class Unknown(DoublePowerReachingLaw):
        kind = "unknown-test"

    monkeypatch.setitem(REACHING_LAWS, Unknown.kind, Unknown)
    policy = SMCPolicy.from_env(ControllerConfig(reaching=Unknown()), env)
    assert fused.fused_step(policy.controller, policy.tau_max) is None
    obs, v_hat = observations(16, seed=2), np.random.default_rng(3).uniform(0.0, 0.3, (16, 3, 2))
    a, s = policy.predict(obs, v_hat)
    assert policy._fused is None
    ref_action, ref_v = numpy_step(policy, obs, v_hat)
    np.testing.assert_array_equal(a, np.clip(ref_action, -1, 1).astype(np.float32))
    np.testing.assert_array_equal(s, ref_v)
    known = SMCPolicy.from_env(ControllerConfig(reaching=DoublePowerReachingLaw()), env)
    np.testing.assert_array_equal(known.predict(obs, v_hat)[0], a)  # the same law, compiled: the same actions
