"""The README's "Your own SB3 script" runs as written, shrunk to a tiny budget, with every warning an
error (no Monitor warning from evaluate_policy). Also the command behind the README's thread timing:

    PYTHONPATH=tests python tests/project/test_readme_sb3.py --threads N --steps 4096    # prints the snippet's training time
"""
import re
import subprocess
import sys

import pytest

from conftest import ROOT

README = ROOT / "README.md"

#: the literals the test shrinks (each must occur exactly once in the snippet)
TINY = {"total_timesteps=400_000": "total_timesteps=64", "n_steps=128": "n_steps=8", "batch_size=256": "batch_size=32",
        'make_vec_env("TwoLinkTracking-v0", wrapper_class=':  # the test episode: 50 steps instead of 10 s
        'make_vec_env("TwoLinkTracking-v0", env_kwargs=dict(horizon=0.05), wrapper_class='}


def readme_snippet() -> str:
    section = re.search(r"(?ms)^### Your own SB3 script\n(.*?)(?=^#)", README.read_text()).group(1)
    (code,) = re.findall(r"```python\n(.*?)```", section, re.S)
    return code


def substitute(code: str, subs: dict[str, str]) -> str:
    for old, new in subs.items():
        assert code.count(old) == 1, f"the README snippet no longer has exactly one {old!r}"
        code = code.replace(old, new)
    return code


def test_the_snippet_is_about_ten_lines_with_the_aids_and_one_thread():
    code = readme_snippet()
    lines = [ln for ln in code.splitlines() if ln.strip() and not ln.startswith(("import ", "from "))]
    assert len(lines) <= 12, lines
    assert "torch.set_num_threads(1)" in code and "smc_gym.TrainingWrapper" in code
    for aid in ("beta=0.2", "action_repeat=20", "reward_clip=1000.0", "horizon=1.0"):
        assert aid in code, aid


@pytest.mark.slow
def test_the_readme_snippet_runs_without_a_warning(tmp_path):
    code = substitute(readme_snippet(), TINY)
    run = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "Monitor" not in run.stderr and "Warning" not in run.stderr, run.stderr
    mean, std = (float(x) for x in re.findall(r"np\.float64\(([^)]*)\)", run.stdout))
    assert mean < 0 and std == 0.0  # one episode of the env's (negative) reward


@pytest.mark.slow
def test_the_using_it_example_runs_without_a_warning(tmp_path):
    """The first Python block of "Using it": a controller on the env, then SB3's evaluate_policy on it."""
    section = re.search(r"(?ms)^## Using it\n(.*?)(?=^#)", README.read_text()).group(1)
    code = re.findall(r"```python\n(.*?)```", section, re.S)[0]
    assert "evaluate_policy" in code and "Monitor(env)" in code
    run = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         timeout=600)
    assert run.returncode == 0 and not run.stderr, run.stderr[-3000:]
    assert "np.float64(" in run.stdout.splitlines()[-1]


if __name__ == "__main__":
    import argparse
    import time

    p = argparse.ArgumentParser(description="time the training part of the README's SB3 snippet")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--steps", type=int, default=4096)
    args = p.parse_args()
    train = substitute(readme_snippet().split("\ntest = ")[0], {
        "torch.set_num_threads(1)": f"torch.set_num_threads({args.threads})",
        "total_timesteps=400_000": f"total_timesteps={args.steps}"})
    start = time.perf_counter()
    exec(compile(train, "README snippet", "exec"))
    print(f"threads={args.threads} steps={args.steps}: {time.perf_counter() - start:.1f} s")
