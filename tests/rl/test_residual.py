"""Residual wrapper: beta = 0 reproduces the base exactly, the env checkers pass, shapes and layout."""
import warnings
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import smc_gym  # registers the env
from smc_gym.envs import OBS_DIM, TwoLinkTrackingEnv
from smc_gym.policies import make_policy
from smc_gym.rl.residual import ResidualWrapper, combine

#: The only warnings allowed: the observation Box is unbounded on purpose (angles, rates, errors).
INFINITE_BOUNDS = r".*Box observation space (minimum|maximum) value is (-)?infinity.*"
#: Gymnasium notes for *every* wrapper that check_env should rather see env.unwrapped; allowed only where
#: the object checked is the gym.Wrapper itself (ResidualTrackingEnv is checked without it).
WRAPPER_NOTICE = r".*is different from the unwrapped version.*"


class ResidualTrackingEnv(gym.Env):
    """(Test-only) the residual task as an env of its own: ``TwoLinkTrackingEnv(scenario, **overrides)`` under a
    :class:`ResidualWrapper` with ``make_policy(base, env)`` as the base.

    Same spaces, reset, step and info as the wrapper; it is its own ``unwrapped`` (the plant env is
    ``self.wrapper.env``), so Gymnasium's checker sees no wrapper. The plant's attributes (``arm``,
    ``nominal_arm``, ``tau_max``, ``dt``, ``scenario``, ``max_steps``) are forwarded.

    Args:
        scenario: scenario name, path or Scenario; ``overrides`` replace its fields (``horizon=3.0``).
        base: base policy name for make_policy, or None for pure RL (zero base).
        beta, include_base_action, action_repeat, observation: as :class:`ResidualWrapper`.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 1000}  #: per instance: the wrapper's

    def __init__(self, scenario: Any = "case1", base: str | None = "proposed", beta: float = 0.05,
                 include_base_action: bool = True, action_repeat: int = 1, observation: str = "full",
                 render_mode: str | None = None, **overrides: Any):
        plant = TwoLinkTrackingEnv(scenario, render_mode=render_mode, **overrides)
        policy = None
        if base is not None:
            policy = make_policy(base, plant)
        self.wrapper = ResidualWrapper(plant, policy, beta=beta, include_base_action=include_base_action,
                                       action_repeat=action_repeat, observation=observation)
        self.observation_space = self.wrapper.observation_space
        self.action_space = self.wrapper.action_space
        self.render_mode = render_mode
        self.metadata = self.wrapper.metadata

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return self.wrapper.reset(seed=seed, options=options)

    def step(self, action):
        return self.wrapper.step(action)

    def render(self):
        return self.wrapper.render()

    def close(self):
        self.wrapper.close()

    def __getattr__(self, name: str):
        if name in ("arm", "nominal_arm", "tau_max", "dt", "scenario", "max_steps"):
            return getattr(self.wrapper.env, name)
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")


def _rollout(env, policy_actions, n_steps, seed):
    """Torques, observations and base actions of ``n_steps`` steps (reset on episode end)."""
    obs, _ = env.reset(seed=seed)
    torques, observations = [], []
    for k in range(n_steps):
        obs, _, term, trunc, info = env.step(policy_actions(obs, k))
        torques.append(info["torque"])
        observations.append(obs)
        if term or trunc:
            obs, _ = env.reset()
    return np.array(torques), np.array(observations)


@pytest.mark.parametrize("scenario,base", [("light-arm", "proposed"), ("case2", "controller3")])
def test_beta_zero_reproduces_base_torques_exactly(scenario, base):
    # horizon 0.1 s: 250 steps cover two resets, so the base state must be reset inside the wrapper
    plain = gym.make("TwoLinkTracking-v0", scenario=scenario, horizon=0.1)
    policy = make_policy(base, plain)
    state = {"v": None}

    def base_actions(obs, k):
        a, state["v"] = policy.predict(obs, state["v"])
        return a

    # the reference run resets the SMC state at each episode start as the contract says
    obs, _ = plain.reset(seed=3)
    ref = []
    for _ in range(250):
        a, state["v"] = policy.predict(obs, state["v"])
        obs, _, term, trunc, info = plain.step(a)
        ref.append(info["torque"])
        if term or trunc:
            obs, _ = plain.reset()
            state["v"] = None
    ref = np.array(ref)

    env = gym.make("TwoLinkTracking-v0", scenario=scenario, horizon=0.1)
    wrapped = ResidualWrapper(env, make_policy(base, env), beta=0.0)
    rng = np.random.default_rng(0)
    torques, obs = _rollout(wrapped, lambda o, k: rng.uniform(-1, 1, 2).astype(np.float32), 250, seed=3)
    np.testing.assert_array_equal(torques, ref)
    assert obs.shape == (250, OBS_DIM + 2)


def test_residual_adds_beta_tau_max_a_rl():
    env = gym.make("TwoLinkTracking-v0", scenario="light-arm", horizon=0.05)
    wrapped = ResidualWrapper(env, make_policy("proposed", env), beta=0.01)
    obs, _ = wrapped.reset(seed=0)
    a_base = obs[OBS_DIM:].astype(np.float32)
    np.testing.assert_array_equal(a_base, wrapped.base_action)
    a_rl = np.array([0.5, -1.0], np.float32)
    _, _, _, _, info = wrapped.step(a_rl)
    tau_max = env.unwrapped.tau_max
    np.testing.assert_allclose(info["torque"], (a_base + np.float32(0.01) * a_rl) * tau_max, rtol=1e-6)
    np.testing.assert_array_equal(info["base_action"], a_base)


def test_zero_base_scales_the_action_and_action_repeat_holds_it():
    env = gym.make("TwoLinkTracking-v0", scenario="case1", horizon=0.05)
    wrapped = ResidualWrapper(env, None, beta=0.02, action_repeat=5)
    obs, _ = wrapped.reset(seed=0)
    assert obs.shape == (OBS_DIM,)  # no base action without a base
    _, r, _, _, info = wrapped.step(np.array([1.0, -0.5], np.float32))
    np.testing.assert_allclose(info["torque"], np.array([0.02, -0.01]) * env.unwrapped.tau_max, rtol=1e-6)
    assert info["t"] == pytest.approx(5e-3)
    assert isinstance(r, float)
    with pytest.raises(ValueError):
        ResidualWrapper(env, None, beta=2.0)


def test_combine_clips_and_is_exact_at_beta_zero():
    a_base = np.array([0.999, -0.3], np.float32)
    np.testing.assert_array_equal(combine(a_base, np.array([1.0, 1.0]), 0.0), a_base)
    np.testing.assert_array_equal(combine(a_base, np.array([1.0, -1.0]), 0.5), np.array([1.0, -0.8], np.float32))


def _check_both(env, allowed):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for pattern in allowed:
            warnings.filterwarnings("ignore", message=pattern)
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)


@pytest.mark.parametrize("base", ["proposed", None])
def test_residual_env_passes_both_checkers(base):
    _check_both(ResidualTrackingEnv("case2", base=base, horizon=0.05), [INFINITE_BOUNDS])


def test_wrapper_itself_passes_both_checkers():
    env = gym.make("TwoLinkTracking-v0", scenario="case2", horizon=0.05)
    _check_both(ResidualWrapper(env, make_policy("proposed", env), beta=0.05), [INFINITE_BOUNDS, WRAPPER_NOTICE])


def test_residual_env_forwards_plant_attributes():
    env = ResidualTrackingEnv("light-arm", base="proposed", horizon=0.05)
    assert env.unwrapped is env
    np.testing.assert_array_equal(env.tau_max, [1000.0, 1000.0])
    assert env.dt == 1e-3 and env.max_steps == 50
    with pytest.raises(AttributeError):
        env.no_such_attribute  # noqa: B018


def test_training_wrapper_is_the_residual_wrapper_of_the_shipped_ppo_with_the_reward_clipped():
    """smc_gym.TrainingWrapper = ResidualWrapper(base=None, beta=0.2, action_repeat=20) + ClipReward(-1000): on the
    default env's 1000 N m, the shipped ppo's cap (beta x its training limit), action repeat and reward clip."""
    assert smc_gym.TrainingWrapper is smc_gym.rl.TrainingWrapper
    from smc_gym.rl.config import load_agent_config

    from smc_gym.policies.agents import AGENTS_DIR, DeploySpec

    cfg = load_agent_config(AGENTS_DIR / "ppo" / "seed-0" / "config.yaml")  # the shipped ppo's own config
    mine = smc_gym.TrainingWrapper(gym.make("TwoLinkTracking-v0", horizon=1.0))
    cap = DeploySpec.from_config(cfg).beta_on(gym.make("TwoLinkTracking-v0").unwrapped.tau_max)
    assert (mine.beta, mine.action_repeat, mine.reward_clip, mine.base) == (pytest.approx(cap), cfg.action_repeat,
                                                                           cfg.reward_clip, None)
    # full scale (beta 1: up to 1000 N m), so that full torque spins the arm into the speed limit
    mine = smc_gym.TrainingWrapper(gym.make("TwoLinkTracking-v0", horizon=1.0), beta=1.0)
    theirs = gym.wrappers.ClipReward(ResidualWrapper(gym.make("TwoLinkTracking-v0", horizon=1.0), None, beta=1.0,
                                                     action_repeat=20), min_reward=-1000.0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (60, 2)).astype(np.float32)
    actions[10:] = 1.0  # full torque: a failure, rewarded far below -1000
    for env in (mine, theirs):
        env.reset(seed=0)
    clipped = False
    for a in actions:
        o1, r1, t1, tr1, _ = mine.step(a)
        o2, r2, t2, tr2, _ = theirs.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, t1, tr1) == (float(r2), t2, tr2)
        clipped |= r1 == -1000.0
        if t1 or tr1:
            mine.reset(seed=1)
            theirs.reset(seed=1)
    assert clipped


def test_training_wrapper_takes_a_base_by_name_and_checks_reward_clip():
    env = gym.make("TwoLinkTracking-v0", scenario="light-arm")
    w = smc_gym.TrainingWrapper(env, base="proposed", beta=0.01, action_repeat=1, observation="errors")
    obs, _ = w.reset(seed=0)
    np.testing.assert_array_equal(w.base_action, make_policy("proposed", env).predict(env.unwrapped._obs, None, None, True)[0])
    assert obs.shape == (6,) and w.spec.additional_wrappers[-1].kwargs["base"] == "proposed"  # recreatable
    for bad in (0, -1.0, float("inf"), True, "1"):
        with pytest.raises(ValueError, match="reward_clip"):
            smc_gym.TrainingWrapper(env, reward_clip=bad)


def test_render_fps_makes_a_video_of_one_frame_per_step_real_time(tmp_path):
    """Before: render_fps 50 at dt = 1 ms, a 10 s episode a 200 s video."""
    env = gym.make("TwoLinkTracking-v0", render_mode="rgb_array", horizon=0.2)
    assert env.metadata["render_fps"] == 1000 == round(1 / env.unwrapped.dt)
    assert gym.make("TwoLinkTracking-v0", dt=0.002).metadata["render_fps"] == 500
    venv = gym.make_vec("TwoLinkTracking-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert venv.metadata["render_fps"] == 1000
    held = smc_gym.TrainingWrapper(gym.make("TwoLinkTracking-v0", render_mode="rgb_array"), action_repeat=20)
    assert held.metadata["render_fps"] == 50  # one frame per 20 ms decision
    assert ResidualTrackingEnv(base=None, action_repeat=4, render_mode="rgb_array").metadata["render_fps"] == 250
    pytest.importorskip("moviepy")
    video = gym.wrappers.RecordVideo(env, str(tmp_path / "video"), episode_trigger=lambda i: i == 0, disable_logger=True)
    video.reset(seed=0)
    for _ in range(100):
        video.step(np.zeros(2, np.float32))
    frames = len(video.recorded_frames)  # one per step, plus the reset's
    assert frames == 101 and video.frames_per_sec == 1000
    assert (frames - 1) / video.frames_per_sec == pytest.approx(100 * env.unwrapped.dt)  # plays in real time
    video.close()
