"""SB3's SubprocVecEnv under start methods that do not fork the parent (forkserver, spawn).

Gymnasium 1.x loads no ``gymnasium.envs`` entry points, so a worker knows the bare id only if it imports
smc_gym: it does when the main module imports smc_gym (forkserver and spawn import ``__main__`` in the
worker); from ``python -c`` or a notebook, use the id ``"smc_gym:TwoLinkTracking-v0"`` (gymnasium imports
smc_gym itself). Both are documented in the README.
"""
import subprocess
import sys

import pytest

SCRIPT = """
import sys
import smc_gym  # noqa: F401
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

if __name__ == "__main__":
    venv = make_vec_env(sys.argv[2], n_envs=2, vec_env_cls=SubprocVecEnv,
                        vec_env_kwargs={"start_method": sys.argv[1]}, env_kwargs={"horizon": 0.01})
    obs = venv.reset()
    venv.close()
    print("ok", obs.shape)
"""

INLINE = """
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv
venv = make_vec_env("smc_gym:TwoLinkTracking-v0", n_envs=2, vec_env_cls=SubprocVecEnv,
                    vec_env_kwargs={"start_method": "spawn"}, env_kwargs={"horizon": 0.01})
print("ok", venv.reset().shape)
venv.close()
"""


@pytest.mark.slow
@pytest.mark.parametrize("start_method", ["forkserver"])
def test_bare_id_from_a_script_that_imports_smc_gym(tmp_path, start_method):
    (tmp_path / "main.py").write_text(SCRIPT)
    proc = subprocess.run([sys.executable, str(tmp_path / "main.py"), start_method, "TwoLinkTracking-v0"],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok (2, 14)", proc.stderr[-2000:]


@pytest.mark.slow
def test_module_prefixed_id_from_inline_code():
    proc = subprocess.run([sys.executable, "-c", INLINE], capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok (2, 14)", proc.stderr[-2000:]
