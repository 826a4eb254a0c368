"""Training CLI: tiny runs produce every file, reproducibility, save/load round trip, bad input -> exit 2."""
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import smc_gym  # noqa: F401
from smc_gym.config_io import CONFIG_DIR, ConfigError
from smc_gym.rl.config import AgentConfig, agent_config_names, load_agent_config
from smc_gym.rl.deploy import AgentPolicy, ObsNormalizer, load_agent
from smc_gym.rl.train import OUTPUT_FILES, main

TINY = {
    "ppo": {"algo": "ppo", "scenario": "case1", "train_horizon": 0.1, "n_timesteps": 256, "n_envs": 2,
            "eval_freq": 128, "eval_horizon": 0.03,
            "policy_kwargs": {"net_arch": [8, 8]}, "hyperparams": {"n_steps": 64, "batch_size": 32, "n_epochs": 2}},
    "sac": {"algo": "sac", "scenario": "case1", "train_horizon": 0.1, "n_timesteps": 200, "eval_freq": 100,
            "eval_horizon": 0.03, "policy_kwargs": {"net_arch": [8, 8], "activation_fn": "relu"},
            "hyperparams": {"learning_starts": 50, "batch_size": 16, "buffer_size": 500}},
    "residual-sac": {"algo": "sac", "residual": "proposed", "beta": 0.05, "scenario": "light-arm",
                     "train_horizon": 0.1, "n_timesteps": 200, "eval_freq": 100, "eval_horizon": 0.03,
                     "eval_scenarios": ["light-arm", "case1"], "action_repeat": 2, "best_by": "mean_relative",
                     "observation": "errors", "include_base_action": True, "reward_clip": 100.0,
                     "policy_kwargs": {"net_arch": [8, 8], "activation_fn": "relu"},
                     "hyperparams": {"learning_starts": 20, "batch_size": 16, "buffer_size": 500}},
}


def _write(path: Path, data) -> Path:
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def _train(tmp_path: Path, agent: str, out: str = "out", seed: int = 0, extra=()) -> Path:
    cfg = _write(tmp_path / f"{agent}.yaml", TINY[agent])
    algo = TINY[agent]["algo"]
    args = ["--algo", algo, "--config", str(cfg), "--out", str(tmp_path / out), "--seed", str(seed), "--no-progress"]
    if TINY[agent].get("residual"):
        args += ["--residual", TINY[agent]["residual"]]
    assert main(args + list(extra)) == 0
    return tmp_path / out


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One tiny CLI run per agent kind (shared by the tests below)."""
    root = tmp_path_factory.mktemp("rl")
    return {agent: _train(root, agent, out=agent) for agent in TINY}


@pytest.mark.parametrize("agent", list(TINY))
def test_tiny_run_writes_every_file(trained, agent):
    out = trained[agent]
    for name in OUTPUT_FILES + ("vecnormalize.pkl",):
        assert (out / name).is_file(), name
    assert not list(out.parent.glob(f".{agent}.tmp-*"))
    cfg = AgentConfig.from_dict(yaml.safe_load((out / "config.yaml").read_text()))
    assert cfg.algo == TINY[agent]["algo"] and cfg.residual == TINY[agent].get("residual")
    assert (out / "seed.txt").read_text().strip() == "0"
    assert (out / "command.txt").read_text().startswith("python -m smc_gym.train --algo ")
    versions = (out / "versions.txt").read_text()
    assert "stable-baselines3==" in versions and "torch==" in versions
    header, *rows = (out / "learning_curve.csv").read_text().splitlines()
    first = cfg.evaluation_scenarios[0]
    assert f"{first}/rmse_mean" in header.split(",") and f"{first}/aae_q2" in header.split(",")
    assert len(rows) >= 2
    assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    info = json.loads((out / "train_info.json").read_text())
    assert info["control_periods_trained"] >= TINY[agent]["n_timesteps"]
    assert (out / "model.zip").stat().st_size < 500_000


@pytest.mark.parametrize("agent", list(TINY))
def test_trained_agent_acts_inside_the_action_space(trained, agent):
    scenario = TINY[agent]["scenario"]
    env = gym.make("TwoLinkTracking-v0", scenario=scenario, horizon=0.05)
    policy = load_agent(trained[agent], env)
    obs, _ = env.reset(seed=0)
    state = None
    for _ in range(50):
        action, state = policy.predict(obs, state, None, True)
        assert action.dtype == np.float32 and env.action_space.contains(action)
        obs, _, term, trunc, _ = env.step(action)
        assert not term
    batch, bstate = policy.predict(np.stack([obs, obs, obs]), None)
    assert batch.shape == (3, 2)
    if TINY[agent].get("residual"):
        assert bstate.shape == (3, 3, 2)


def _models_equal(a: Path, b: Path) -> bool:
    from stable_baselines3 import PPO, SAC

    algo = yaml.safe_load((a / "config.yaml").read_text())["algo"]
    cls = {"ppo": PPO, "sac": SAC}[algo]
    pa, pb = cls.load(a / "model.zip").policy.state_dict(), cls.load(b / "model.zip").policy.state_dict()
    return pa.keys() == pb.keys() and all(bool((pa[k] == pb[k]).all()) for k in pa)


@pytest.mark.parametrize("agent", ["ppo", "residual-sac"])
def test_same_seed_and_config_give_the_same_model(trained, tmp_path, agent):
    again = _train(tmp_path, agent, out="again")
    assert _models_equal(trained[agent], again)
    assert (trained[agent] / "learning_curve.csv").read_text().split("\n")[1].split(",")[3:] == \
        (again / "learning_curve.csv").read_text().split("\n")[1].split(",")[3:]  # metrics (not wall time)


def test_save_load_round_trip_predicts_the_same(trained, tmp_path):
    from stable_baselines3 import SAC

    src = trained["residual-sac"]
    env = gym.make("TwoLinkTracking-v0", scenario="light-arm", horizon=0.05)
    cfg = load_agent_config(src / "config.yaml")
    model = SAC.load(src / "model.zip")
    before = load_agent(src, env)  # the normalizer and base as saved
    live = AgentPolicy(model, cfg, base=before.base, normalizer=before.normalizer)
    dst = tmp_path / "copy"
    dst.mkdir()
    model.save(dst / "model.zip")
    for name in ("config.yaml", "vecnormalize.pkl"):
        (dst / name).write_bytes((src / name).read_bytes())
    after = load_agent(dst, env)
    obs = np.random.default_rng(0).normal(size=(64, 14)) * 0.5
    a1, s1 = live.predict(obs, None, None, True)
    a2, s2 = after.predict(obs, None, None, True)
    np.testing.assert_allclose(a1, a2, atol=1e-6)
    np.testing.assert_array_equal(s1, s2)
    # the fast path equals SB3's own predict on the normalized observation
    from smc_gym.rl.residual import rl_observation

    x = before.normalizer(rl_observation(obs, before.base.predict(obs)[0], cfg.observation))
    a_sb3, _ = model.predict(x, deterministic=True)
    np.testing.assert_allclose(after.predict(obs)[0], np.clip(before.base.predict(obs)[0] + 0.05 * a_sb3, -1, 1),
                               atol=1e-6)


def test_missing_model_is_policy_unavailable(tmp_path, monkeypatch):
    from smc_gym.policies import PolicyUnavailable, make_policy
    from smc_gym.rl import agents, deploy

    env = gym.make("TwoLinkTracking-v0")
    with pytest.raises(PolicyUnavailable, match="model.zip"):
        load_agent(tmp_path / "nothing-here", env)
    monkeypatch.setattr(deploy, "AGENTS_DIR", tmp_path)
    agents.register_agents()
    for name in agents.AGENT_NAMES:
        with pytest.raises(PolicyUnavailable):
            make_policy(name, env)


def test_obs_normalizer_matches_vecnormalize_formula():
    n = ObsNormalizer(np.array([1.0, -1.0]), np.array([4.0, 0.25]), clip_obs=2.0, epsilon=0.0)
    np.testing.assert_allclose(n(np.array([[3.0, 10.0]])), [[1.0, 2.0]])


# --- bad input ------------------------------------------------------------------------------------
def _bad(tmp_path, capsys, args, match):
    out = tmp_path / "never"
    code = main(list(args) + ["--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and match in err, err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [p for p in tmp_path.iterdir() if p.suffix == ".yaml"]  # no temp folder


def test_unknown_algo_exits_2(tmp_path, capsys):
    _bad(tmp_path, capsys, ["--algo", "dqn"], "dqn")


def test_unknown_base_policy_exits_2(tmp_path, capsys):
    _bad(tmp_path, capsys, ["--algo", "sac", "--residual", "no-such-controller"], "no-such-controller")


def test_malformed_config_exits_2(tmp_path, capsys):
    cfg = _write(tmp_path / "bad.yaml", "algo: sac\nhyperparams: {learning_rate: [1, \n")
    _bad(tmp_path, capsys, ["--algo", "sac", "--config", str(cfg)], "malformed YAML")


@pytest.mark.parametrize("data,match", [
    ({"algo": "sac", "learning_rate": 0.001}, "learning_rate: unknown key"),
    ({"algo": "sac", "hyperparams": {"n_epochs": 3}}, "n_epochs: unknown key"),
    ({"algo": "sac", "beta": 3.0}, "beta=3.0"),
    ({"algo": "sac", "hyperparams": {"gamma": "high"}}, "hyperparams.gamma"),
    ({"algo": "ppo"}, "is for algo 'ppo'"),
    ({"algo": "sac", "scenario": "no-such-scenario"}, "no-such-scenario"),
    ({"algo": "sac", "best_by": "mean_relative"}, "needs a residual base"),
    ({"algo": "sac", "observation": "pixels"}, "observation='pixels'"),
    ({"algo": "sac", "reward_clip": -1.0}, "reward_clip"),
])
def test_invalid_config_exits_2(tmp_path, capsys, data, match):
    cfg = _write(tmp_path / "bad.yaml", data)
    _bad(tmp_path, capsys, ["--algo", "sac", "--config", str(cfg)], match)


def test_bad_flag_value_exits_2(tmp_path, capsys):
    _bad(tmp_path, capsys, ["--algo", "sac", "--seed", "abc"], "--seed")


def test_module_entry_point_exits_2_with_one_line(tmp_path):
    res = subprocess.run([sys.executable, "-m", "smc_gym.train", "--algo", "a2c", "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == ["error: --algo 'a2c': unknown algorithm; allowed: ppo, sac"]
    assert not (tmp_path / "x").exists()


def test_failed_run_leaves_an_existing_output_folder_untouched(tmp_path, capsys):
    out = tmp_path / "keep"
    out.mkdir()
    (out / "model.zip").write_text("old")
    cfg = _write(tmp_path / "bad.yaml", {"algo": "sac", "n_timesteps": 0})
    assert main(["--algo", "sac", "--config", str(cfg), "--out", str(out)]) == 2
    assert (out / "model.zip").read_text() == "old"


# --- shipped configs ------------------------------------------------------------------------------
def test_shipped_agent_configs_load():
    names = agent_config_names()
    assert {"ppo", "sac", "residual-sac"} <= set(names)
    for name in names:
        cfg = load_agent_config(name)
        assert cfg.name == name, f"configs/agents/{name}.yaml trains agent {cfg.name!r}"
    assert load_agent_config("residual-sac").residual == "proposed"
    assert (CONFIG_DIR / "agents").is_dir()


def test_config_round_trip_and_errors():
    cfg = load_agent_config("residual-sac")
    assert AgentConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.replace(seed=5).seed == 5
    with pytest.raises(ConfigError, match="algo"):
        AgentConfig.from_dict({"algo": "td3"})


@pytest.mark.parametrize("agent", list(TINY))
def test_numpy_fast_path_equals_torch(trained, agent):
    env = gym.make("TwoLinkTracking-v0", scenario=TINY[agent]["scenario"], horizon=0.05)
    fast = load_agent(trained[agent], env)
    assert fast._fast is not None
    slow = load_agent(trained[agent], env)
    slow._fast = None
    obs = np.random.default_rng(1).normal(size=(32, 14))
    np.testing.assert_allclose(fast.predict(obs)[0], slow.predict(obs)[0], atol=1e-6)
    np.testing.assert_allclose(fast.predict(obs[0])[0], slow.predict(obs[0])[0], atol=1e-6)


def test_time_shifted_training_envs_keep_the_initial_error():
    from smc_gym.rl.train import shifted_reference_overrides

    cfg = load_agent_config("sac").replace(train_time_shifts=4, train_horizon=0.5)
    errors, refs = [], []
    for rank in range(4):
        env = gym.make("TwoLinkTracking-v0", scenario=cfg.scenario, **shifted_reference_overrides(cfg, rank))
        obs, _ = env.reset(seed=0)
        errors.append(obs[10:12])
        refs.append(obs[4:6])
        assert env.unwrapped.max_steps == 500
    np.testing.assert_allclose(errors, [errors[0]] * 4, atol=1e-12)
    assert len({tuple(np.round(r, 6)) for r in refs}) == 4  # four different points of the cycle
