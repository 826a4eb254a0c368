"""smc-gym: two-link robot-arm trajectory tracking for sliding-mode control and RL.

Importing the package registers ``TwoLinkTracking-v0`` (single env and native vector env) with
Gymnasium: ``gym.make("TwoLinkTracking-v0")`` or ``gym.make("smc_gym:TwoLinkTracking-v0")``, and
``ArmTracking-v0`` (the n-DOF arms of smc_gym.arms: ``gym.make("ArmTracking-v0", arm="panda")``).
"""
from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_ID = "TwoLinkTracking-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="smc_gym.envs.two_link_tracking:TwoLinkTrackingEnv",
        vector_entry_point="smc_gym.envs.vector:TwoLinkTrackingVectorEnv",
        # no max_episode_steps (no fixed TimeLimit): the env truncates at its scenario's own horizon, so a
        # 20 s scenario runs 20 s; gym.make(..., max_episode_steps=n) only shortens (as for any Gymnasium env)
    )

ARM_ENV_ID = "ArmTracking-v0"  #: the n-DOF arms of smc_gym.arms (smc_gym.envs.arm_tracking)

if ARM_ENV_ID not in registry:
    register(
        id=ARM_ENV_ID,
        entry_point="smc_gym.envs.arm_tracking:ArmTrackingEnv",
        vector_entry_point="smc_gym.envs.arm_tracking:ArmTrackingVectorEnv",
    )


def make_policy(name, env, **overrides):
    """A fixed or trained policy by name, with the stable-baselines3 ``predict`` interface
    (see :func:`smc_gym.policies.make_policy`): a controller config (``proposed``, ``computed-torque``,
    ``pid``, ``super-twisting``, ...), a trained agent, or a policy of another installed package (entry
    point group ``smc_gym.policies``)."""
    from .policies import make_policy as _make_policy

    return _make_policy(name, env, **overrides)


def policy_names():
    """Every policy name ``make_policy`` knows (see :func:`smc_gym.policies.policy_names`)."""
    from .policies import policy_names as _policy_names

    return _policy_names()


def __getattr__(name):
    if name == "TrainingWrapper":  # the training aids for your own SB3 script (smc_gym.rl.residual)
        from .rl.residual import TrainingWrapper

        return TrainingWrapper
    raise AttributeError(f"module 'smc_gym' has no attribute {name!r}")


__all__ = ["ARM_ENV_ID", "ENV_ID", "TrainingWrapper", "__version__", "make_policy", "policy_names"]
