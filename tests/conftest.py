"""Test-suite settings. Hypothesis runs derandomized by default, so a run is reproducible (CI sees the
same examples every time); HYPOTHESIS_PROFILE=explore draws fresh examples to hunt for new failures."""
import os
from pathlib import Path

import matplotlib
from hypothesis import settings

matplotlib.use("Agg")

settings.register_profile("repro", derandomize=True, deadline=None)
settings.register_profile("explore", derandomize=False, deadline=None, max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repro"))

#: the repository's root (this file is tests/conftest.py); test modules in any folder import it from here
ROOT = Path(__file__).resolve().parent.parent


def killed_at_step(k: int, exchange: bool, write) -> None:
    """Run ``write()`` in a forked child that dies by ``os._exit(9)`` at the k-th commit step of
    :mod:`smc_gym.output` (its ``_HOOK``), with ``renameat2`` exchange on or off; asserts that it died there."""
    from smc_gym import output

    pid = os.fork()
    if pid == 0:
        count = [0]

        def hook(name):
            if count[0] == k:
                os._exit(9)
            count[0] += 1

        output._HOOK, output._EXCHANGE = hook, exchange
        try:
            write()
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 9, f"the writer did not die at step {k}"


def commit_steps(write_old, write_new, exchange: bool = True) -> list[str]:
    """The names of :mod:`smc_gym.output`'s commit steps (its ``_HOOK``) while ``write_new(dir)`` replaces
    what ``write_old(dir)`` wrote in a fresh temporary folder, with ``renameat2`` exchange on or off."""
    import tempfile
    from pathlib import Path

    from smc_gym import output

    seen: list[str] = []
    output._HOOK, output._EXCHANGE = seen.append, exchange
    try:
        with tempfile.TemporaryDirectory() as t:
            write_old(Path(t))
            seen.clear()
            write_new(Path(t))
    finally:
        output._HOOK, output._EXCHANGE = None, True
    return seen
