"""rl-zoo3 with the shipped hyperparameter files (configs/rl_zoo3/<algo>.yml): the files hold the project's
settings, and a very short rl-zoo3 training (then enjoy) runs with them. Skipped without rl_zoo3."""
import sys

import numpy as np
import pytest
import yaml

from smc_gym.config_io import CONFIG_DIR
from smc_gym.rl.algorithms import ALGOS
from smc_gym.rl.config import load_agent_config

ZOO = CONFIG_DIR / "rl_zoo3"
ENV = "TwoLinkTracking-v0"


ZOO_FILES = sorted(p.stem for p in ZOO.glob("*.yml"))


def test_zoo_files_are_named_by_algorithms_of_the_table():
    assert ZOO_FILES and set(ZOO_FILES) <= set(ALGOS)


@pytest.mark.parametrize("algo", ZOO_FILES)
def test_zoo_file_holds_the_project_settings(algo):
    hp = yaml.safe_load((ZOO / f"{algo}.yml").read_text())[ENV]
    # the zoo file reproduces the campaign's settings (configs/agents/<algo>.yaml): its train episodes, its
    # track's limit on both joints, its budget; only the checkpoint selection is rl-zoo3's own
    cfg = load_agent_config(algo)
    assert cfg.train_split == "train" and cfg.tau_max is not None
    assert hp["env_kwargs"] == {"scenario": cfg.scenario, "horizon": cfg.train_horizon, "tau_max": [cfg.tau_max] * 2}
    assert next(iter(hp["env_wrapper"][0])) == "smc_gym.rl.episodes.TrainEpisodes"  # innermost
    wrap = {next(iter(w)): next(iter(w.values())) for w in hp["env_wrapper"]}
    assert wrap["smc_gym.rl.residual.ResidualWrapper"] == {"beta": cfg.beta, "action_repeat": cfg.action_repeat}
    assert wrap["gymnasium.wrappers.ClipReward"] == {"min_reward": -cfg.reward_clip}
    assert eval(hp["normalize"]) == {"norm_obs": cfg.normalize, "norm_reward": cfg.normalize_reward}
    assert hp["n_envs"] == cfg.n_envs and hp["n_timesteps"] == cfg.n_timesteps / cfg.action_repeat
    for key, value in cfg.hyperparams.to_sb3(2).items():
        if key == "action_noise":
            assert hp["noise_type"] == "normal" and hp["noise_std"] == cfg.hyperparams.action_noise_sigma
        elif key in hp:
            assert hp[key] == value, key
    assert f"net_arch={list(cfg.policy_kwargs.net_arch)}" in hp["policy_kwargs"]


def _run(module, monkeypatch, argv):
    monkeypatch.setattr(sys, "argv", [module.__name__, *argv])
    getattr(module, module.__name__.rsplit(".", 1)[1])()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_short_rl_zoo3_training_and_enjoy(tmp_path, monkeypatch, algo):
    zoo_train = pytest.importorskip("rl_zoo3.train")
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as smc_gym.train does: two threads on a busy 2-core machine crawl
    tiny = {"ppo": ["n_envs:2", "n_steps:16", "batch_size:16", "n_epochs:1"],
            "sac": ["n_envs:1", "learning_starts:20", "batch_size:16", "gradient_steps:1"]}[algo]
    common = ["--algo", algo, "--env", ENV, "--gym-packages", "smc_gym", "-f", str(tmp_path),
              "--env-kwargs", "horizon:0.05", "tau_max:[200.0,200.0]"]  # replaces the file's env_kwargs: keep its limit
    try:
        # --eval-freq below the run's length (as the README's command): rl-zoo3 then writes best_model.zip,
        # which `enjoy --load-best` needs (its default interval, 25,000 steps, is longer than a short run)
        _run(zoo_train, monkeypatch, [*common, "--conf-file", str(ZOO / f"{algo}.yml"), "-n", "64",
                                      "--eval-freq", "32", "--eval-episodes", "1", "--seed", "3", "--hyperparams", *tiny])
        run = tmp_path / algo / f"{ENV}_1"
        saved = (run / ENV / "config.yml").read_text()  # an OrderedDict tag: not for yaml.safe_load
        assert "smc_gym.rl.residual.ResidualWrapper" in saved and "norm_obs" in saved
        assert (run / f"{ENV}.zip").is_file() and (run / ENV / "vecnormalize.pkl").is_file()
        assert (run / "best_model.zip").is_file()
        pytest.importorskip("requests")  # rl_zoo3.enjoy imports it
        import rl_zoo3.enjoy as zoo_enjoy

        _run(zoo_enjoy, monkeypatch, [*common, "--no-render", "-n", "20", "--deterministic", "--load-best"])
        # the zoo run -> an agent the leaderboard can rank, acting as the zoo's model does
        from smc_gym.rl.export import main as export

        for flags, model in (([], f"{ENV}.zip"), (["--best"], "best_model.zip")):
            dest = tmp_path / "agents" / f"zoo-{algo}{'-best' if flags else ''}"
            assert export([*flags, str(run), str(dest)]) == 0
            _same_actions(run / model, run / ENV / "vecnormalize.pkl", dest, algo, seed=3, beta=0.2)
    finally:
        torch.set_num_threads(threads)
    lengths = np.loadtxt(run / "0.monitor.csv", delimiter=",", skiprows=2, usecols=1, ndmin=1)
    assert lengths.size >= 1 and np.all(lengths == 50)  # episodes of horizon 0.05 s = 50 control periods


def _observations(n: int = 16) -> np.ndarray:
    """Raw observations of case1 under random torques (the states an agent meets early on)."""
    import gymnasium as gym

    env = gym.make(ENV)
    obs, _ = env.reset(seed=0)
    rng, out = np.random.default_rng(0), [obs]
    for _ in range(n - 1):
        obs, *_ = env.step(rng.uniform(-0.1, 0.1, 2).astype(np.float32))
        out.append(obs)
    return np.stack(out)


def _same_actions(model_zip, stats, agent_dir, algo, seed, beta):
    """The exported agent's deterministic action equals clip(beta a) of the zoo model's own prediction on
    the observation normalized by the zoo's VecNormalize (read by SB3 itself)."""
    import gymnasium as gym
    from rl_zoo3 import ALGOS
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from smc_gym.policies.agents import load_agent

    agent = load_agent(agent_dir, gym.make(ENV))
    assert agent.train_seed == seed
    venv = DummyVecEnv([lambda: gym.make(ENV)])
    norm = VecNormalize.load(str(stats), venv)
    model = ALGOS[algo].load(str(model_zip), device="cpu")
    obs = _observations()
    a_rl, _ = model.predict(norm.normalize_obs(obs), deterministic=True)
    expected = np.clip(beta * np.clip(a_rl, -1, 1), -1, 1)
    np.testing.assert_allclose(agent.predict(obs, deterministic=True)[0], expected, rtol=0, atol=1e-5)


def test_export_refuses_a_zoo_run_without_best_model_and_a_foreign_wrapper(tmp_path, capsys):
    from smc_gym.rl.export import main as export

    run = tmp_path / "ppo" / f"{ENV}_1"
    (run / ENV).mkdir(parents=True)
    (run / f"{ENV}.zip").write_bytes(b"not read before the config")
    (run / ENV / "args.yml").write_text(  # as rl-zoo3 writes it
        "!!python/object/apply:collections.OrderedDict\n- - - algo\n    - ppo\n  - - seed\n    - 0\n")
    (run / ENV / "config.yml").write_text("env_wrapper:\n- mypackage.ObsFilter: {}\nnormalize: false\n")
    assert export([str(run), str(tmp_path / "out")]) == 2
    assert "env_wrapper 'mypackage.ObsFilter': cannot be exported" in capsys.readouterr().err
    (run / ENV / "config.yml").write_text("env_wrapper:\n- smc_gym.TrainingWrapper: {beta: 0.2}\nnormalize: false\n")
    assert export(["--best", str(run), str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "best_model.zip: not found" in err and "--eval-freq" in err
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()
    # an actuator limit that is no effort track's: refused (the agent's cap would be unknown to the tracks)
    (run / ENV / "config.yml").write_text("env_kwargs: {tau_max: [300.0, 300.0]}\nnormalize: false\n")
    assert export([str(run), str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "env_kwargs tau_max=[300.0, 300.0]: an agent exports only under an effort track's limit" in err
    assert "allowed: [200, 200], [1000, 1000]" in err and not (tmp_path / "out").exists()


def test_a_zoo_run_on_train_episodes_under_a_track_imports_as_such(tmp_path):
    from smc_gym.rl.zoo import zoo_agent_config

    run = tmp_path / "sac" / f"{ENV}_1"
    (run / ENV).mkdir(parents=True)
    (run / ENV / "args.yml").write_text("!!python/object/apply:collections.OrderedDict\n- - - algo\n    - sac\n"
                                        "  - - seed\n    - 2\n")
    (run / ENV / "config.yml").write_text(
        "env_kwargs: {scenario: case1, horizon: 1.0, tau_max: [200.0, 200.0]}\nenv_wrapper:\n"
        "- smc_gym.rl.episodes.TrainEpisodes: {seed: 0}\n"
        "- smc_gym.rl.residual.ResidualWrapper: {beta: 1.0, action_repeat: 10}\n"
        "normalize: false\nn_timesteps: 100\n")
    cfg = zoo_agent_config(run)
    assert (cfg["track"], cfg["train_split"], cfg["beta"], cfg["action_repeat"]) == ("cap-200", "train", 1.0, 10)
    (run / ENV / "config.yml").write_text("env_kwargs: {scenario: case1}\nnormalize: false\n")
    assert (zoo_agent_config(run)["track"], zoo_agent_config(run)["train_split"]) == (None, None)


@pytest.mark.parametrize("agent", ["ppo", "residual-sac"])
def test_shipped_agent_to_zoo_and_rl_zoo3_enjoy(tmp_path, monkeypatch, agent):
    """`python -m smc_gym.rl.export --to-zoo agents/<agent>/seed-<k> LOGS` writes a zoo run that
    rl_zoo3's own loaders (get_saved_hyperparams, create_test_env) and enjoy run, acting as the agent."""
    pytest.importorskip("rl_zoo3")
    pytest.importorskip("requests")
    import torch
    from rl_zoo3 import ALGOS, create_test_env, get_saved_hyperparams

    from smc_gym.config_io import AGENTS_DIR
    from smc_gym.policies.agents import default_seed, load_agent, seed_dir
    from smc_gym.rl.export import main as export

    import gymnasium as gym

    folder = seed_dir(AGENTS_DIR / agent, default_seed(AGENTS_DIR / agent))
    logs = tmp_path / "logs"
    assert export(["--to-zoo", str(folder), str(logs)]) == 0
    spec = load_agent_config(folder / "config.yaml")
    run = logs / spec.algo / f"{ENV}_1"
    assert (run / f"{ENV}.zip").is_file()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        hyper, stats = get_saved_hyperparams(str(run / ENV), test_mode=True)
        kwargs = hyper.pop("env_kwargs")
        env = create_test_env(ENV, n_envs=1, stats_path=stats, seed=0, hyperparams=hyper, env_kwargs=kwargs,
                              should_render=False)
        model = ALGOS[spec.algo].load(str(run / f"{ENV}.zip"), device="cpu")
        zoo_obs = env.reset()
        a_rl, _ = model.predict(zoo_obs, deterministic=True)
        plant = gym.make(ENV, **kwargs)  # the zoo run's env: the scenario (and a track's limit) the agent trained at
        assert kwargs.get("tau_max") == ([spec.tau_max] * 2 if spec.tau_max is not None else None)
        obs, _ = plant.reset(seed=0)
        policy = load_agent(folder, plant)
        a_base = policy.base.predict(obs, None, None, True)[0] if policy.base is not None else np.zeros(2)
        expected = np.clip(a_base + policy.beta * np.clip(a_rl[0], -1, 1), -1, 1)
        np.testing.assert_allclose(policy.predict(obs, deterministic=True)[0], expected, rtol=0, atol=1e-5)
        import rl_zoo3.enjoy as zoo_enjoy

        _run(zoo_enjoy, monkeypatch, ["--algo", spec.algo, "--env", ENV, "--gym-packages", "smc_gym", "-f", str(logs),
                                      "--exp-id", "1", "--no-render", "-n", "20", "--deterministic"])
    finally:
        torch.set_num_threads(threads)
