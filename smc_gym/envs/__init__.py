"""The TwoLinkTracking environments: the single env and its native vector version."""
from .two_link_tracking import (
    OBS_DDQD,
    OBS_DIM,
    OBS_DQ,
    OBS_DQD,
    OBS_E,
    OBS_EDOT,
    OBS_Q,
    OBS_QD,
    TwoLinkTrackingEnv,
)
from .vector import TwoLinkTrackingVectorEnv


def make_env(scenario, n: int):
    """The native vector env of ``scenario`` (a :class:`~smc_gym.scenarios.Scenario`) with ``n`` rows.
    ``max_episode_steps=None``: the scenario's horizon ends the episode (the registered 10,000 steps
    would cut a longer one)."""
    import gymnasium as gym

    import smc_gym  # noqa: F401  (registers the env)

    return gym.make_vec("TwoLinkTracking-v0", num_envs=n, vectorization_mode="vector_entry_point", scenario=scenario,
                        max_episode_steps=None)


def register_envs() -> None:
    """Registers TwoLinkTracking-v0 with Gymnasium (importing smc_gym does it): the function of the
    ``gymnasium.envs`` entry point (Gymnasium 0.26-0.29 call it when gymnasium is imported;
    Gymnasium 1.x no longer loads that group)."""
    import gymnasium

    from .. import ENV_ID

    if ENV_ID not in gymnasium.registry:  # pragma: no cover - importing the package registers it
        raise RuntimeError(f"{ENV_ID} is not registered after importing smc_gym")

__all__ = [
    "OBS_DDQD",
    "OBS_DIM",
    "OBS_DQ",
    "OBS_DQD",
    "OBS_E",
    "OBS_EDOT",
    "OBS_Q",
    "OBS_QD",
    "TwoLinkTrackingEnv",
    "TwoLinkTrackingVectorEnv",
    "make_env",
    "register_envs",
]
