"""predict's ``deterministic`` defaults to False, as in stable-baselines3: a trained agent then samples,
the controllers do not care; every caller inside the package passes the flag explicitly, so the
leaderboard (deterministic=True) does not depend on the default."""
import ast
from pathlib import Path

import gymnasium as gym
import numpy as np

import smc_gym
from smc_gym.control.base import BasePolicy

PACKAGE = Path(smc_gym.__file__).resolve().parent


def test_the_default_is_sb3s_false():
    import inspect

    assert inspect.signature(BasePolicy.predict).parameters["deterministic"].default is False


def test_an_agent_samples_by_default_and_not_with_deterministic_true():
    env = gym.make(smc_gym.ENV_ID)
    obs, _ = env.reset(seed=0)
    agent = smc_gym.make_policy("sac", env)  # (ppo saturates at the first observation: beta a_rl = 0.2 either way)
    sampled = np.stack([agent.predict(obs)[0] for _ in range(8)])
    fixed = np.stack([agent.predict(obs, deterministic=True)[0] for _ in range(8)])
    assert len({tuple(a) for a in sampled.tolist()}) > 1
    assert len({tuple(a) for a in fixed.tolist()}) == 1
    controller = smc_gym.make_policy("proposed", env)
    np.testing.assert_array_equal(controller.predict(obs)[0], controller.predict(obs, deterministic=True)[0])


def test_every_call_of_predict_in_the_package_passes_deterministic():
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "predict"
                    and len(node.args) < 4 and not any(k.arg == "deterministic" for k in node.keywords)):
                missing.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert not missing, missing
