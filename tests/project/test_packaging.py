"""The sdist and the wheel carry everything (every module, configs/, agents/, py.typed), and a wheel
installed (not editable) into a fresh virtual environment works from a folder outside the checkout.

The fresh environment gets the project's dependencies from the running interpreter's site-packages (a
.pth line: no network, no download, and no smc_gym from the checkout, since .pth files in an added path
are not processed); smc_gym itself comes only from the wheel. SMC_GYM_SKIP_SLOW=1 skips the installed
run (the slow part).
"""
from __future__ import annotations

import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

DATA = {"configs": "smc_gym/_configs", "agents": "smc_gym/_agents"}  #: repository folder -> place in the wheel

pytestmark = pytest.mark.skipif(not (ROOT / "pyproject.toml").is_file(), reason="needs the source checkout")


def _shipped(rel: Path) -> bool:
    """Whether a repository file is meant to ship (pyproject.toml leaves out hidden files and bytecode)."""
    return not any(part.startswith(".") or part == "__pycache__" for part in rel.parts) and rel.suffix != ".pyc"


def repository_files() -> dict[str, str]:
    """Every file that must be in the wheel, as {path in the repository: path in the wheel}."""
    files = {}
    for folder, target in DATA.items():
        for path in sorted((ROOT / folder).rglob("*")):
            rel = path.relative_to(ROOT / folder)
            if path.is_file() and _shipped(rel):
                files[f"{folder}/{rel.as_posix()}"] = f"{target}/{rel.as_posix()}"
    for path in sorted((ROOT / "smc_gym").rglob("*")):
        rel = path.relative_to(ROOT)
        if path.is_file() and (path.suffix == ".py" or path.name == "py.typed" or "assets" in rel.parts) and _shipped(rel):
            files[rel.as_posix()] = rel.as_posix()
    return files


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> dict[str, Path]:
    """sdist and wheel built from the checkout (the wheel from the sdist, as ``python -m build`` does)."""
    out = tmp_path_factory.mktemp("dist")
    # build from a copy: setuptools writes its sdist tree and egg-info into the source folder, so two
    # builds at once (pytest-xdist workers) would collide, and the checkout would collect build files
    src = tmp_path_factory.mktemp("src") / "smc-gym"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".*venv*", "__pycache__", "*.egg-info", "build",
                                                             "dist", ".pytest_cache", ".hypothesis"))
    cmd = [sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(src)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (wheel,) = out.glob("*.whl")
    (sdist,) = out.glob("*.tar.gz")
    return {"wheel": wheel, "sdist": sdist}


@pytest.mark.slow
def test_wheel_carries_every_module_config_and_agent_file(dist):
    names = set(zipfile.ZipFile(dist["wheel"]).namelist())
    expected = repository_files()
    assert any(k.startswith("agents/") for k in expected) and any(k.startswith("configs/") for k in expected)
    missing = sorted(src for src, dst in expected.items() if dst not in names)
    assert not missing, f"not in the wheel: {missing}"


@pytest.mark.slow
def test_sdist_carries_every_module_config_and_agent_file(dist):
    with tarfile.open(dist["sdist"]) as tar:
        names = {name.split("/", 1)[1] for name in tar.getnames() if "/" in name}
    missing = sorted(src for src in repository_files() if src not in names)
    assert not missing, f"not in the sdist: {missing}"
    assert {"pyproject.toml", "README.md", "LICENSE"} <= names


@pytest.mark.slow
def test_wheel_metadata_declares_scripts_entry_points_and_pins(dist):
    with zipfile.ZipFile(dist["wheel"]) as whl:
        info = next(n.split("/")[0] for n in whl.namelist() if n.endswith(".dist-info/METADATA"))
        entry_points = whl.read(f"{info}/entry_points.txt").decode()
        metadata = whl.read(f"{info}/METADATA").decode()
    assert "[console_scripts]\nsmc-gym = smc_gym.cli:main" in entry_points
    assert "[gymnasium.envs]\n__root__ = smc_gym.envs:register_envs" in entry_points
    requires = [line.split(": ", 1)[1] for line in metadata.splitlines() if line.startswith("Requires-Dist: ")]
    assert "torch<3,>=2.8" in requires
    assert any(r.startswith("safetensors") and "extra" not in r for r in requires)
    for extra in ("dev", "ray", "tune"):
        assert f"Provides-Extra: {extra}" in metadata


def test_gymnasium_entry_point_target_registers_the_env():
    """The ``gymnasium.envs`` entry point names a callable that registers TwoLinkTracking-v0."""
    (ep,) = [ep for ep in importlib.metadata.entry_points(group="gymnasium.envs") if ep.name == "__root__"]
    module, _, attr = ep.value.partition(":")
    target = getattr(__import__(module, fromlist=[attr]), attr, None)
    if target is None:
        pytest.skip(f"{ep.value} does not exist yet")
    import gymnasium as gym

    target()  # idempotent: a second registration must not fail or warn
    assert "TwoLinkTracking-v0" in gym.registry


def _fresh_venv(tmp: Path) -> Path:
    """A virtual environment without pip whose dependencies are the running interpreter's (via .pth)."""
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    Path(purelib, "_smc_gym_test_deps.pth").write_text("".join(f"{p}\n" for p in sorted(deps)))
    return python


INSTALLED_CHECK = """
import sys
from pathlib import Path
import gymnasium as gym
import numpy as np
import smc_gym
from smc_gym import config_io
from smc_gym.policies import PolicyUnavailable, policy_names
from smc_gym.scenarios import scenario_names

site = Path(sys.argv[1])
for where in (Path(smc_gym.__file__), config_io.CONFIG_DIR, config_io.AGENTS_DIR):
    assert site in where.resolve().parents, f"{where} is not in the installed package"
assert scenario_names() == sys.argv[2].split(","), scenario_names()
env = gym.make("TwoLinkTracking-v0")
obs, _ = env.reset(seed=0)
names = policy_names()
assert names == sys.argv[3].split(","), names
untrained = []
for name in names:
    try:
        action, _ = smc_gym.make_policy(name, env).predict(obs, deterministic=True)
    except PolicyUnavailable:  # an agent config without a trained seed (the evaluator skips it too)
        untrained.append(name)
        continue
    assert env.action_space.contains(action), (name, action)
assert untrained == sys.argv[4].split(",") if sys.argv[4] else not untrained, untrained
print("ok", len(names))
"""


@pytest.mark.slow
def test_installed_wheel_works_outside_the_checkout(dist, tmp_path):
    from smc_gym.scenarios import scenario_names

    python = _fresh_venv(tmp_path)
    pip = [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", "--no-index"]
    subprocess.run([*pip, str(dist["wheel"])], check=True, capture_output=True)
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("SMC_GYM_") and k != "PYTHONPATH"}
    env["MPLBACKEND"] = "Agg"

    def run(*args):
        proc = subprocess.run(list(args), cwd=work, env=env, capture_output=True, text=True, check=False)
        assert proc.returncode == 0, f"{args}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}"
        return proc.stdout

    # the checkout's names, from a fresh process: other tests may have registered extra policies in this one
    names = subprocess.run([sys.executable, "-c", "from smc_gym.policies import policy_names; "
                            "print(','.join(policy_names()))"], capture_output=True, text=True, check=True,
                           cwd=ROOT).stdout.strip().split(",")
    untrained = [n for n in names if (ROOT / "configs" / "agents" / f"{n}.yaml").is_file()
                 and not list((ROOT / "agents" / n).glob("seed-*/agent.json"))]
    out = run(str(python), "-c", INSTALLED_CHECK, str(site), ",".join(scenario_names()), ",".join(names),
              ",".join(untrained))
    assert out.strip() == f"ok {len(names)}"
    run(str(python), "-m", "smc_gym.evaluate", "--scenarios", "case1", "--controllers", "proposed",
        "--horizon", "0.2", "--out", str(tmp_path / "lb"), "--no-figures", "--quiet")
    assert (tmp_path / "lb" / "results.csv").is_file()
    assert "vegaEmbed" in (tmp_path / "lb" / "index.html").read_text()  # the page, from the wheel's assets
    assert "evaluate" in run(str(python.parent / "smc-gym"), "--help")


# ------------------------------------------------------------------------------------------------
# The smc-gym console script (smc_gym.cli)


def test_cli_help_lists_every_command(capsys):
    from smc_gym import cli

    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("evaluate", "train", "bench", "tune", "robustness", "paper-fit", "tune-agent"):
        assert f"\n  {name} " in out


@pytest.mark.parametrize(("argv", "message"), [
    ([], r"^usage: smc-gym <command>"),
    (["nope"], r"^error: unknown command 'nope'; known: evaluate, train, bench, tune, robustness, paper-fit"),
    (["absent"], r"^error: command 'absent' is not available in this installation \(no module smc_gym\._absent\)\n$"),
    (["needs"], r"^error: command 'needs' needs the package 'smc_gym_no_such_dep', which is not installed\n$"),
])
def test_cli_refuses_with_status_2(monkeypatch, tmp_path, capsys, argv, message):
    from smc_gym import cli

    (tmp_path / "smc_gym_test_needs_dep.py").write_text("import smc_gym_no_such_dep\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(cli.COMMANDS, "absent", ("smc_gym._absent", "a module that does not exist"))
    monkeypatch.setitem(cli.COMMANDS, "needs", ("smc_gym_test_needs_dep", "a module with a missing dependency"))
    assert cli.main(argv) == 2
    assert re.match(message, capsys.readouterr().err)


def test_cli_passes_the_arguments_and_the_exit_status(monkeypatch, tmp_path):
    from smc_gym import cli

    (tmp_path / "smc_gym_test_cmd.py").write_text(
        "import sys\ndef main(argv):\n    assert sys.argv[0] == 'smc-gym fake'\n    return len(argv)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(cli.COMMANDS, "fake", ("smc_gym_test_cmd", "a fake command"))
    assert cli.main(["fake", "--a", "1", "b"]) == 3
    assert cli.main(["bench", "--help"]) == 0  # argparse's SystemExit(0) becomes the status


def _module_level_imports(path: Path) -> set[str]:
    """Top-level names of the modules ``path`` imports at module level (not inside a function: those are
    lazy, for the optional extras), relative imports left out."""
    import ast

    names: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            return
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    return names


def test_every_module_level_import_is_a_declared_dependency():
    """What smc_gym imports when its modules load comes from the standard library, smc_gym itself or a
    dependency pyproject.toml declares (not an extra): a fresh `pip install .` must run the evaluator."""
    import tomllib

    def norm(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name).lower()

    declared = {norm(re.split(r"[<>=!~;\[ ]", d, maxsplit=1)[0])
                for d in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]}
    dists = importlib.metadata.packages_distributions()
    missing = []
    for path in sorted((ROOT / "smc_gym").rglob("*.py")):
        for top in _module_level_imports(path) - set(sys.stdlib_module_names) - {"smc_gym", "__future__"}:
            if not {norm(d) for d in dists.get(top, [top])} & declared:
                missing.append(f"{path.relative_to(ROOT)}: {top}")
    assert not missing, missing
