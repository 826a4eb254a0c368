"""Test-suite settings and shared fixtures. Hypothesis runs derandomized by default, so a run is reproducible
(CI sees the same examples every time); HYPOTHESIS_PROFILE=explore draws fresh examples to hunt for new failures.

Layout: the tests of ``smc_gym/<package>/<module>.py`` live in ``tests/<package>/test_<module>.py`` (a tool's CLI
module with the package it drives), those of a top-level module in ``tests/test_<module>.py``, checks of the
repository as a whole in ``tests/project/``. Folders carry no ``__init__.py``, so a test file's basename must be
unique across tests/ (pytest's default import mode refuses two); helpers are imported as ``from conftest import``.

``@pytest.mark.slow`` marks a test that took 30 s or more in a ``-n 2`` run on 2 shared cores (all end to end: a
wheel built or installed, agents trained, Ray started, subprocesses, the browser); ``SMC_GYM_SKIP_SLOW=1`` skips
them, ``-m "not slow"`` deselects them."""
import os
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from hypothesis import settings

matplotlib.use("Agg")

settings.register_profile("repro", derandomize=True, deadline=None)
settings.register_profile("explore", derandomize=False, deadline=None, max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repro"))

SKIP_SLOW = os.environ.get("SMC_GYM_SKIP_SLOW", "") not in ("", "0")  #: SMC_GYM_SKIP_SLOW=1: skip ``slow`` tests


def pytest_collection_modifyitems(config, items):
    if SKIP_SLOW:
        skip = pytest.mark.skip(reason="SMC_GYM_SKIP_SLOW is set")
        for item in items:
            if "slow" in item.keywords:
                item.add_marker(skip)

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


# --- shared fixtures and helpers -------------------------------------------------------------------------

#: the single env of the ``env`` fixture; a test module sets ``ENV_ARGS = {...}`` to change it
ENV_ARGS = {"scenario": "case1", "horizon": 0.5}


@pytest.fixture(scope="module")
def env(request):
    """``gym.make("TwoLinkTracking-v0", **ENV_ARGS)``, one per test module (the module's ``ENV_ARGS`` if it
    has one); tests reset it themselves."""
    import gymnasium as gym

    e = gym.make("TwoLinkTracking-v0", **getattr(request.module, "ENV_ARGS", ENV_ARGS))
    yield e
    e.close()


def random_observations(n: int, seed: int = 0, scale: float = 1.0):
    """n observations drawn N(0, scale^2) whose error block is consistent (e = q - q_d, e_dot = dq - dq_d),
    as the predict contract's tests need; callers then move some rows inside |e| < mu or onto s = 0."""
    import numpy as np

    from smc_gym.envs import OBS_DIM, OBS_DQ, OBS_DQD, OBS_E, OBS_EDOT, OBS_Q, OBS_QD

    rng = np.random.default_rng(seed)
    obs = rng.normal(scale=scale, size=(n, OBS_DIM))
    obs[:, OBS_E] = obs[:, OBS_Q] - obs[:, OBS_QD]
    obs[:, OBS_EDOT] = obs[:, OBS_DQ] - obs[:, OBS_DQD]
    return obs


SHORT_HORIZON = 0.15  #: [s] 150 control steps: enough for the gains to matter, fast enough for a unit test


@pytest.fixture(scope="session")
def short(tmp_path_factory) -> Path:
    """A scenario file ``short-light``: light-arm cut to SHORT_HORIZON (the tuner's tests)."""
    path = tmp_path_factory.mktemp("scen") / "short-light.yaml"
    path.write_text(f"extends: light-arm\nname: short-light\nhorizon: {SHORT_HORIZON}\n")
    return path


def tune_argv(scenario, out, *extra, controller="proposed", trials=4, batch=3, seed=3, jobs=1) -> list[str]:
    """The argv of ``smc_gym.tune`` the tuner's tests share: no progress bar, no figures, ``extra`` last."""
    return ["--controller", controller, "--scenarios", str(scenario), "--trials", str(trials), "--seed", str(seed),
            "--out", str(out), "--batch", str(batch), "--jobs", str(jobs), "--no-progress", "--no-figures", *extra]


def assert_infos_equal(a: dict, b: dict, where="info"):
    """Two step infos are equal: the same keys, dtypes and shapes; floats to 1e-12, the rest exactly."""
    assert set(a) == set(b), (where, sorted(set(a) ^ set(b)))
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, dict):
            assert_infos_equal(x, y, f"{where}[{key}]")
            continue
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape, (where, key, x.dtype, y.dtype, x.shape, y.shape)
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12, err_msg=f"{where}[{key}]")
        else:
            assert x.tolist() == y.tolist(), (where, key, x, y)
