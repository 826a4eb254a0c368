"""The value gate: hostile numbers and names refused with one line, the same by both envs."""
import gymnasium as gym
import numpy as np
import pytest

import smc_gym  # noqa: F401
from smc_gym.config_io import ConfigError
from smc_gym.envs import TwoLinkTrackingEnv, TwoLinkTrackingVectorEnv

INF, NAN = float("inf"), float("nan")

HOSTILE = [  # (overrides, what the message names)
    ({"dt": 5e-324}, "dt="), ({"dt": INF}, "dt="), ({"horizon": 1e308}, "horizon="),
    ({"horizon": 1e5, "dt": 1e-6}, "horizon="), ({"nominal_scale": 1e308}, "nominal_scale="),
    ({"tau_max": [INF, 1.0]}, "tau_max="), ({"tau_max": [5e-324, 1.0]}, "tau_max="),
    ({"q0": [1e308, 0.0]}, "q0="), ({"q0": [-INF, 0.0]}, "q0="), ({"dq0": [INF, 0.0]}, "dq0="),
    ({"max_joint_speed": INF}, "max_joint_speed="),
    ({"noise": {"sigma_q": [INF, 0.0]}}, "noise.sigma_q="), ({"noise": {"sigma_dq": [0.0, 1e308]}}, "noise.sigma_dq="),
    ({"disturbance": {"amplitude": [INF, 1.0]}}, "disturbance.amplitude="),
    ({"disturbance": {"frequency": [1e308, 1.0]}}, "disturbance.frequency="),
    ({"disturbance": {"bias": [-INF, 0.0]}}, "disturbance.bias="),
    ({"disturbance": {"kind": "step", "t_off": INF}}, "disturbance.t_off="),
    ({"disturbance": {"kind": "random", "max_frequency": INF}}, "disturbance.max_frequency="),
    ({"reference": {"amplitude": [INF, 1.0]}}, "reference.amplitude="),
    ({"reference": {"omega": [1e308, 1.0]}}, "reference.omega="),
    ({"reference": {"kind": "point-to-point", "duration": 1e-300}}, "reference.duration="),
    ({"reference": {"kind": "point-to-point", "goal": [1e308, 0.0]}}, "reference.goal="),
    ({"reward": {"error_weight": INF}}, "reward.error_weight="),
    ({"reward": {"torque_weight": 1e308}}, "reward.torque_weight="),
    ({"arm": [INF, 1.0, 0.0, 1.0, 1.0]}, "arm="), ({"arm": [1e308, 1e308, 0.0, 1.0, 1.0]}, "arm="),
    ({"arm": [5e-324, 5e-324, 0.0, 1.0, 1.0]}, "arm="),
    ({"friction": {"viscous": [INF, 0.0]}}, "friction.viscous="),
    ({"friction": {"coulomb": [-1.0, 0.0]}}, "friction.coulomb="),
    ({"friction": {"velocity_eps": 5e-324}}, "friction.velocity_eps="),
    ({"torque_rate_limit": [INF, 1.0]}, "torque_rate_limit="), ({"encoder_resolution": [1e308, 0.0]}, "encoder_resolution="),
    ({"delay_steps": 10**9}, "delay_steps="), ({"delay_steps": -1}, "delay_steps="),
    ({"evaluation": {"initial_conditions": [[1e308, 0.0]]}}, "evaluation.initial_conditions="),
    ({"randomize": {"plant": {"dist": "uniform", "low": 0.5, "high": INF}}}, "randomize.plant"),
    ({"randomize": {"plant": {"dist": "loguniform", "low": 0.0, "high": 2.0}}}, "randomize.plant"),
    ({"randomize": {"plant": {"dist": "normal", "low": 0.5, "high": 2.0, "mean": 5.0, "std": 0.1}}}, "randomize.plant"),
    ({"randomize": {"delay_steps": {"dist": "uniform", "low": 0.0, "high": 1e9}}}, "randomize.delay_steps"),
    ({"randomize": {"noise": {"dist": "uniform", "low": 0.0, "high": 2.0}}}, "randomize.noise"),  # noise off
    ({"randomize": {"plant": {"low": 0.1, "high": 10.0, "per_parameter": True}}}, "randomize.plant"),
    ({"name": "bad\nname"}, "scenario name"), ({"name": "a|b"}, "scenario name"),
    ({"name": "<script>alert(1)</script>"}, "scenario name"), ({"name": ""}, "scenario name"),
    ({"name": "x" * 65}, "scenario name"), ({"description": "two\nlines"}, "description"),
    ({"description": "bell\x07"}, "description"), ({"description": "x" * 301}, "description"),
]


@pytest.mark.parametrize("overrides,names", HOSTILE, ids=[str(i) for i in range(len(HOSTILE))])
def test_hostile_values_are_one_line_config_errors_in_both_envs(overrides, names):
    messages = []
    for make in (lambda: TwoLinkTrackingEnv(**overrides), lambda: TwoLinkTrackingVectorEnv(2, **overrides),
                 lambda: gym.make("TwoLinkTracking-v0", **overrides)):
        with pytest.raises(ConfigError) as exc:
            make()
        messages.append(str(exc.value))
    assert len(set(messages)) == 1, messages  # the same gate
    # the field named, as "field=value" (the schema's range checks) or "field: ..." (config_io's finiteness gate)
    assert "\n" not in messages[0] and names.rstrip("=") in messages[0], messages[0]


@pytest.mark.parametrize("overrides", [
    {"dt": 1e-6, "horizon": 1e-3}, {"q0": [100.0, -100.0]}, {"tau_max": [1e6, 1e-6]},
    {"name": "My_scenario-2.v1"}, {"description": "Plain text, with (parentheses) and 1e-3 rad."},
    {"reference": {"kind": "point-to-point", "duration": 1e-3}}, {"disturbance": {"kind": "step", "t_off": 5.0}},
])
def test_boundary_values_are_accepted_by_both(overrides):
    TwoLinkTrackingEnv(**overrides).reset(seed=0)
    TwoLinkTrackingVectorEnv(2, **overrides).reset(seed=0)


@pytest.mark.parametrize("options", [
    {"q0": [1e308, 0.0]}, {"q0": [NAN, 0.0]}, {"dq0": [INF, 0.0]}, {"dq0": [60.0, 0.0]},
    {"p": [NAN, 1.0, 0.0, 1.0, 1.0]}, {"p": [1.0, 1.0, 2.0, 1.0, 1.0]}, {"q0": "ab"},
    {"delay_steps": 1e308}, {"delay_steps": -1}, {"disturbance_scale": INF}, {"disturbance_scale": [[1.0]]},
    {"friction_scale": NAN}, {"noise_scale": 1.0},
])
def test_hostile_reset_options_are_refused_by_both(options):
    for env in (TwoLinkTrackingEnv(), TwoLinkTrackingVectorEnv(2)):
        with pytest.raises(ValueError, match="reset option") as exc:
            env.reset(seed=0, options=options)
        assert "\n" not in str(exc.value)


def test_observations_and_rewards_stay_finite_at_the_edges_of_the_gate():
    kw = dict(q0=[100.0, -100.0], tau_max=[1e6, 1e6], reward={"error_weight": 1e6, "torque_weight": 1e6},
              disturbance={"amplitude": [1e6, 1e6], "frequency": [1e3, 1e3]}, noise={"sigma_q": [10.0, 10.0]})
    env = TwoLinkTrackingEnv(horizon=0.01, **kw)
    env.reset(seed=0)
    obs, r, *_ = env.step(np.ones(2))
    assert np.isfinite(obs).all() and np.isfinite(r)
    venv = TwoLinkTrackingVectorEnv(2, horizon=0.01, **kw)
    venv.reset(seed=0)
    obs_v, r_v, *_ = venv.step(np.ones((2, 2)))
    assert np.isfinite(obs_v).all() and np.isfinite(r_v).all()
