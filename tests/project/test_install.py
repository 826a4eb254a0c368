"""How torch is installed: pyproject declares a range (as stable-baselines3 does), and the two places that
install the project from scratch, .ci/run and the README's Quick start, install the tested CPU wheel first
(a range alone makes pip pull the newest torch, on Linux a CUDA build of several GB)."""
import re
import shlex

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

from conftest import ROOT

tomllib = pytest.importorskip("tomllib")

TESTED = Version("2.13.0")


def _torch_requirement() -> Requirement:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    (torch,) = [Requirement(d) for d in deps if Requirement(d).name == "torch"]
    return torch


def _pinned_torch(command: str) -> Version | None:
    """The version of `pip install torch==X` in one shell command (None if it installs no pinned torch)."""
    for part in re.split(r"&&|;|\|\|", command):
        argv = shlex.split(part, comments=True)
        if argv[:2] == ["pip", "install"]:
            for a in argv[2:]:
                if a.startswith("torch=="):
                    return Version(a.split("==", 1)[1])
    return None


def _installs_project(command: str) -> bool:
    return any(shlex.split(p, comments=True)[:3] in (["pip", "install", "-e"], ["pip", "install", "."])
               for p in re.split(r"&&|;|\|\|", command) if p.strip())


def test_pyproject_declares_torch_as_a_range_holding_the_tested_release():
    spec = _torch_requirement().specifier
    assert not any(s.operator in ("==", "===", "~=") for s in spec), spec
    assert {s.operator for s in spec} >= {">=", "<"}, spec
    assert spec.contains(TESTED) and spec.contains("2.20") and not spec.contains("3.0")


def _first_pin_then_project(commands: list[str]) -> None:
    pins = [i for i, c in enumerate(commands) if _pinned_torch(c) is not None]
    project = [i for i, c in enumerate(commands) if _installs_project(c)]
    assert pins and project, commands
    assert _pinned_torch(commands[pins[0]]) == TESTED
    assert _torch_requirement().specifier.contains(TESTED)
    # the pin comes first: on the same line before the project's `pip install`, or on an earlier line
    first = commands[project[0]]
    assert pins[0] < project[0] or (pins[0] == project[0] and first.index("torch==") < first.index("pip install -e")), commands


def test_ci_installs_the_pinned_cpu_wheel_before_the_project():
    script = (ROOT / ".ci" / "run").read_text().replace("\\\n", " ")  # bash's line continuations joined
    lines = [ln.strip() for ln in script.splitlines() if ln.strip() and not ln.strip().startswith("#")]
    _first_pin_then_project(lines)


def test_quick_start_installs_the_tested_torch_first_and_says_how_to_get_the_cpu_wheel():
    readme = (ROOT / "README.md").read_text()
    section = re.search(r"(?ims)^#+\s*quick ?start.*?(?=^#+\s|\Z)", readme).group(0)  # as fresh-clone-check reads it
    commands = [ln.strip() for block in re.findall(r"```(?:bash|sh|console|shell)?\n(.*?)```", section, re.S)
                for ln in block.splitlines() if ln.strip() and not ln.strip().startswith("#")]
    assert len(commands) == 2, commands
    _first_pin_then_project(commands)
    assert _pinned_torch(commands[0]) == TESTED and "smc_gym.evaluate" in commands[0]
    assert "--index-url https://download.pytorch.org/whl/cpu" in section
