"""Deploying agents without unpickling: every shipped seed acts with pickle disabled, equals its SB3 model,
ignores a malicious pickle in its folder, and a corrupt or mismatched file is a one-line AgentUnavailable."""
import json
import pickle
import shutil
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import smc_gym  # noqa: F401
from smc_gym.config_io import ConfigError
from smc_gym.policies import PolicyUnavailable, make_policy
from smc_gym.policies import agents as deploy
from smc_gym.policies.actor import AgentUnavailable
from smc_gym.rl.algorithms import ALGORITHMS
from smc_gym.policies.agents import AGENTS_DIR, agent_seeds, load_agent, seed_dir
from smc_gym.rl.residual import rl_observation

SHIPPED = [(name, seed) for name in ("ppo", "sac", "residual-sac") for seed in agent_seeds(AGENTS_DIR / name)]
SCENARIO = {"ppo": "case1", "sac": "case1", "residual-sac": "light-arm"}


def _obs(n=256, seed=0):
    return np.random.default_rng(seed).normal(size=(n, 14)) * np.array([1, 1, 3, 3, 1, 1, 3, 3, 10, 10, .2, .2, 1, 1])


def test_every_shipped_agent_has_seed_0():
    assert {name for name, seed in SHIPPED if seed == 0} == {"ppo", "sac", "residual-sac"}


@pytest.mark.parametrize("name,seed", SHIPPED)
def test_shipped_agent_deploys_and_acts_with_pickle_disabled(monkeypatch, name, seed):
    def refuse(*args, **kwargs):
        raise AssertionError("pickle used while deploying")

    env = gym.make("TwoLinkTracking-v0", scenario=SCENARIO[name], horizon=0.05)
    # numba loads its compiled kernels' cache index with pickle (a residual's base): load them first, so that
    # what is refused below is any unpickling by the deploy itself
    make_policy(name, env, seed=seed).predict(env.reset(seed=0)[0], None, None, True)
    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(pickle, "Unpickler", refuse)
    policy = make_policy(name, env, seed=seed)
    assert policy.train_seed == seed and isinstance(policy.train_seed, int)
    obs, _ = env.reset(seed=0)
    state = None
    for _ in range(50):
        action, state = policy.predict(obs, state, None, True)
        assert action.dtype == np.float32 and env.action_space.contains(action)
        obs, reward, _, _, info = env.step(action)
        assert np.isfinite(reward) and info["failure"] is None
    a, _ = policy.predict(_obs(8), None, None, deterministic=False)  # sampling path, numpy only
    assert a.shape == (8, 2) and np.all(np.abs(a) <= 1)


@pytest.mark.parametrize("name,seed", SHIPPED)
def test_deployed_actions_equal_the_sb3_model(name, seed):
    folder = seed_dir(AGENTS_DIR / name, seed)
    env = gym.make("TwoLinkTracking-v0", scenario=SCENARIO[name])
    policy = load_agent(folder, env)
    cfg = policy.config
    model = ALGORITHMS[cfg.algo].model_class().load(folder / "model.zip", device="cpu")
    with open(folder / "vecnormalize.pkl", "rb") as fh:  # our own file, in a test: the old SB3 path
        vn = pickle.load(fh)
    obs = _obs()
    a_base = policy.base.predict(obs)[0] if policy.base is not None else np.zeros((len(obs), 2), np.float32)
    x = vn.normalize_obs(rl_observation(obs, a_base if cfg.include_base_action else None, cfg.observation))
    a_sb3, _ = model.predict(x, deterministic=True)
    # the action scale on this env (beta x the training limit / the env's: DeploySpec.beta_on)
    assert policy.beta == pytest.approx(cfg.beta_on(env.unwrapped.tau_max))
    expected = np.clip(a_base + np.float32(policy.beta) * a_sb3, -1, 1)
    np.testing.assert_allclose(policy.predict(obs, deterministic=True)[0], expected, rtol=0, atol=1e-6)


def test_default_seed_and_unknown_seed():
    env = gym.make("TwoLinkTracking-v0", scenario="light-arm")
    policy = make_policy("residual-sac", env)
    assert policy.train_seed == int((AGENTS_DIR / "residual-sac" / "default_seed.txt").read_text())
    with pytest.raises(ConfigError, match="seed=99 not trained; available seeds: 0"):
        make_policy("residual-sac", env, seed=99)


def test_default_seed_file_is_followed_and_falls_back_to_the_lowest(tmp_path):
    agent = tmp_path / "sac"
    for k in (3, 5):
        shutil.copytree(seed_dir(AGENTS_DIR / "sac", 0), seed_dir(agent, k))
    assert deploy.default_seed(agent) == 3
    (agent / "default_seed.txt").write_text("5\n")
    assert deploy.default_seed(agent) == 5
    (agent / "default_seed.txt").write_text("7\n")  # not trained: the lowest
    assert deploy.default_seed(agent) == 3


@pytest.mark.slow
def test_deploying_imports_neither_torch_nor_sb3():
    code = ("import sys, gymnasium as gym, smc_gym\nfrom smc_gym.policies import make_policy\n"
            "env = gym.make('TwoLinkTracking-v0', scenario='light-arm')\n"
            "p = make_policy('residual-sac', env); p.predict(env.reset(seed=0)[0])\n"
            "print(sorted(m for m in ('torch', 'stable_baselines3') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


# --- hostile and broken folders ------------------------------------------------------------------
class _Payload:
    """Unpickling this creates the marker file (what a malicious agent folder would do)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.fixture
def sac_copy(tmp_path):
    dst = tmp_path / "agents" / "sac"
    shutil.copytree(seed_dir(AGENTS_DIR / "sac", 0), seed_dir(dst, 0))
    return dst


def test_malicious_pickles_in_the_folder_do_not_run(sac_copy, tmp_path):
    marker = tmp_path / "pwned"
    for f in ("vecnormalize.pkl", "model.zip"):
        (seed_dir(sac_copy, 0) / f).write_bytes(pickle.dumps(_Payload(marker)))
    assert not marker.exists()
    policy = load_agent(sac_copy, gym.make("TwoLinkTracking-v0"))
    policy.predict(_obs(4))
    assert not marker.exists()
    pickle.loads((seed_dir(sac_copy, 0) / "vecnormalize.pkl").read_bytes())  # the payload is real
    assert marker.exists()


def _truncate(path, keep=0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.mark.parametrize("damage,match", [
    (lambda d: _truncate(d / "actor.safetensors"), "actor.safetensors is not a readable safetensors file"),
    (lambda d: (d / "actor.safetensors").write_bytes(b"\x00" * 7), "actor.safetensors is not a readable"),
    (lambda d: _truncate(d / "normalization.json"), "normalization.json is not valid JSON"),
    (lambda d: (d / "normalization.json").write_bytes(b"\xff\xfe{"), "normalization.json is not valid JSON"),
    (lambda d: _truncate(d / "agent.json"), "agent.json is not valid JSON"),
    (lambda d: (d / "normalization.json").write_text(json.dumps(
        {**json.loads((d / "normalization.json").read_text()), "var": [-1.0] * 14})), "out-of-range statistics"),
    (lambda d: (d / "normalization.json").unlink(), "normalization.json is missing"),
    (lambda d: (d / "actor.safetensors").unlink(), "actor.safetensors is missing"),
    # a model of another algorithm dropped into the folder
    (lambda d: shutil.copy(seed_dir(AGENTS_DIR / "ppo", 0) / "actor.safetensors", d), "does not match its architecture"),
    (lambda d: (d / "agent.json").write_text((seed_dir(AGENTS_DIR / "ppo", 0) / "agent.json").read_text()
                                             .replace('"activation": "tanh"', '"activation": "relu"')
                                             .replace('"name": "ppo"', '"name": "sac"')), "does not match"),
    # the card's algorithm disagrees with its actor's (deploying needs no algorithm table: the actor describes itself)
    (lambda d: (d / "agent.json").write_text((d / "agent.json").read_text().replace('"algo": "sac"', '"algo": "dqn"', 1)),
     "actor of algo 'sac', agent of algo 'dqn'"),
    (lambda d: (d / "agent.json").write_text((d / "agent.json").read_text().replace('"output": "tanh"', '"output": "relu"')),
     "output 'relu': allowed tanh, clip"),
    (lambda d: (d / "agent.json").write_text((d / "agent.json").read_text().replace('"algo": "sac"', '"algo": 3', 1)),
     "bad agent section"),
])
def test_broken_files_are_one_line_agent_unavailable(sac_copy, damage, match):
    damage(seed_dir(sac_copy, 0))
    with pytest.raises(AgentUnavailable, match=match) as info:
        load_agent(sac_copy, gym.make("TwoLinkTracking-v0"), name="sac")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("agent 'sac': ")
    assert isinstance(info.value, PolicyUnavailable)  # the evaluator skips it with a notice


def test_old_layout_folder_names_the_export_command(tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    shutil.copy(seed_dir(AGENTS_DIR / "sac", 0) / "model.zip", old)
    with pytest.raises(AgentUnavailable, match=r"python -m smc_gym.rl.export"):
        load_agent(old, gym.make("TwoLinkTracking-v0"))


def test_beta_override_and_unknown_override():
    env = gym.make("TwoLinkTracking-v0", scenario="light-arm")
    bare = make_policy("residual-sac", env, beta=0.0)
    base = make_policy("proposed", env)
    obs = _obs(16)
    np.testing.assert_array_equal(bare.predict(obs)[0], base.predict(obs)[0])
    with pytest.raises(ConfigError, match="unknown override 'gamma'"):
        make_policy("residual-sac", env, gamma=0.3)
    with pytest.raises(ConfigError, match="beta=2"):
        make_policy("residual-sac", env, beta=2)


def test_an_agent_commands_the_torques_it_was_trained_with_on_an_env_of_another_limit(tmp_path):
    """agent.json's tau_max (the training env's limit T_0): on an env of limit L the action scale is
    beta T_0 / L, so the torque tau = a L is the same on every env (until the env clips it)."""
    folder = tmp_path / "capped" / "seed-0"
    shutil.copytree(seed_dir(AGENTS_DIR / "sac", 0), folder)
    card = json.loads((folder / "agent.json").read_text())
    card["agent"].update(beta=1.0, tau_max=200.0)  # trained under the cap-200 track with full scale
    (folder / "agent.json").write_text(json.dumps(card))
    obs = _obs(16)
    torques = {}
    for limit in (200.0, 1000.0):
        env = gym.make("TwoLinkTracking-v0", tau_max=[limit, limit])
        policy = load_agent(folder, env)
        assert policy.beta == pytest.approx(200.0 / limit)
        torques[limit] = policy.predict(obs, deterministic=True)[0].astype(np.float64) * limit
    np.testing.assert_allclose(torques[1000.0], torques[200.0], rtol=1e-6, atol=1e-3)
    assert np.abs(torques[1000.0]).max() <= 200.0 + 1e-3  # the cap it was trained with, not 1000 N m
    del card["agent"]["tau_max"]  # a card from before tau_max was recorded: beta as written
    (folder / "agent.json").write_text(json.dumps(card))
    assert load_agent(folder, gym.make("TwoLinkTracking-v0")).beta == 1.0
    for bad in (0.0, -5.0, "200", True, float("inf")):
        card["agent"]["tau_max"] = bad
        (folder / "agent.json").write_text(json.dumps(card))
        with pytest.raises(AgentUnavailable):
            load_agent(folder, gym.make("TwoLinkTracking-v0"))
