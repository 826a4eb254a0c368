"""The ``smc_gym.policies`` entry-point group: an installed package's policies are found by make_policy
and policy_names with no edit of smc_gym; a broken plugin is reported in one line and skipped.

The "installed package" is a real one: a module and a ``*.dist-info`` folder with an entry_points.txt on
sys.path, which is what pip leaves behind and what importlib.metadata reads.
"""
from __future__ import annotations

import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest

from smc_gym import policies
from smc_gym.control.family import ControllerFactory
from smc_gym.policies import PluginWarning, make_policy, plugin_errors, policy_names, reload_plugins

PLUGIN = '''
import numpy as np
from smc_gym.control.base import BasePolicy


class HoldPolicy(BasePolicy):
    """Zero torque, counting its calls in the state."""

    state_shape = (1,)

    def __init__(self, env, gain=0.0):
        self.gain = gain

    def _predict(self, obs, state, deterministic):
        return np.full((obs.shape[0], 2), self.gain), state + 1.0


def factory(env, **overrides):
    return HoldPolicy(env, **overrides)
'''


def _install(root, dist, entry_points: str, module_text: str | None = None, module="acme_policies"):
    if module_text is not None:
        (root / f"{module}.py").write_text(module_text)
    info = root / f"{dist}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(textwrap.dedent(entry_points))


@pytest.fixture
def site(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    reload_plugins()
    yield tmp_path
    reload_plugins()


@pytest.fixture(scope="module")
def venv():
    v = gym.make_vec("TwoLinkTracking-v0", num_envs=3, vectorization_mode="vector_entry_point", horizon=0.05)
    yield v
    v.close()


def test_an_installed_plugin_is_a_policy(site, venv):
    _install(site, "acme-policies", """
        [smc_gym.policies]
        acme-hold = acme_policies:factory
    """, PLUGIN)
    assert "acme-hold" in policy_names() and "proposed" in policy_names()
    policy = make_policy("acme-hold", venv, gain=0.25)
    obs, _ = venv.reset(seed=0)
    action, state = policy.predict(obs)  # the base class's contract: batch, state, clip, float32
    assert action.shape == (3, 2) and action.dtype == np.float32 and np.all(action == 0.25)
    np.testing.assert_array_equal(state, np.ones((3, 1)))
    _, state = policy.predict(obs, state, episode_start=np.array([True, False, False]))
    np.testing.assert_array_equal(state[:, 0], [1.0, 2.0, 2.0])
    obs, *_ = venv.step(action)


def test_a_broken_plugin_is_one_line_and_the_rest_still_work(site, venv):
    _install(site, "acme-policies", """
        [smc_gym.policies]
        acme-hold = acme_policies:factory
        acme-missing = acme_policies:no_such_factory
    """, PLUGIN)
    _install(site, "broken-pkg", """
        [smc_gym.policies]
        broken = not_a_module_anywhere:factory
    """)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        names = policy_names()
    messages = [str(w.message) for w in caught if issubclass(w.category, PluginWarning)]
    assert len(messages) == 2 and all("\n" not in m for m in messages)
    assert any("'broken' (not_a_module_anywhere:factory from broken-pkg) skipped: ModuleNotFoundError" in m
               for m in messages)
    assert any("'acme-missing'" in m and "AttributeError" in m for m in messages)
    assert "acme-hold" in names and "broken" not in names and "proposed" in names
    assert set(plugin_errors()) == {"broken", "acme-missing"}
    with pytest.raises(ValueError, match=r"plugin 'broken' .* skipped"):
        make_policy("broken", venv)
    make_policy("acme-hold", venv)
    make_policy("pid", venv)


def test_a_plugin_overrides_nothing_registered_at_run_time(site, venv):
    _install(site, "acme-policies", """
        [smc_gym.policies]
        acme-hold = acme_policies:factory
    """, PLUGIN)
    policies.register_policy("acme-hold", lambda env, **kw: "registered", overwrite=True)
    try:
        assert make_policy("acme-hold", venv) == "registered"  # run-time registration comes first
    finally:
        policies._REGISTRY.pop("acme-hold")


@pytest.mark.parametrize("name", ["proposed", "controller2", "controller3", "controller4",
                                  "computed-torque", "pid", "super-twisting"])
def test_the_project_factories_build_the_yaml_controllers(venv, name):
    from smc_gym.control import family

    attr = name.replace("-", "_")
    factory = getattr(family, attr)
    assert isinstance(factory, ControllerFactory) and factory.name == name
    policy = factory(venv)
    assert policy.name == name and type(policy) is type(make_policy(name, venv))


def test_a_yaml_dropped_in_the_config_folder_is_still_a_policy(tmp_path, monkeypatch, venv):
    import shutil

    from smc_gym import config_io

    folder = tmp_path / "controllers"
    shutil.copytree(config_io.CONFIG_DIR / "controllers", folder)
    (folder / "my-ct.yaml").write_text("family: computed_torque\nkp: 400.0\nkd: 40.0\n")
    monkeypatch.setattr(config_io, "CONFIG_DIR", tmp_path)
    assert "my-ct" in policy_names()
    policy = make_policy("my-ct", venv)
    assert policy.name == "my-ct" and policy.config.kp == 400.0
