"""Names of test files in the repository's prose are files: a path ``tests/...py`` in the docs, the README,
the package's docstrings, pyproject.toml, .ci/run or the tests themselves (the move of the tests into folders
by package left such names behind)."""
import re

from conftest import ROOT


def test_every_test_file_the_repository_names_exists():
    package = ROOT / "smc_gym"
    texts = [ROOT / "README.md", ROOT / "pyproject.toml", ROOT / ".ci" / "run", *sorted((ROOT / "docs").glob("*.md")),
             *sorted(package.rglob("*.py")), *sorted(package.rglob("*.md")), *sorted((ROOT / "tests").rglob("*.py"))]
    named = {(p.relative_to(ROOT).as_posix(), m) for p in texts if p.is_file()
             for m in re.findall(r"\btests/[\w/]*test_\w+\.py\b", p.read_text(errors="replace"))}
    assert named, "no test file named anywhere: the pattern is wrong"
    assert not [(where, m) for where, m in sorted(named) if not (ROOT / m).is_file()]
