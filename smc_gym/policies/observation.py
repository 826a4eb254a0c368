"""The RL policy's input and the residual action, shared by the training wrappers
(:mod:`smc_gym.rl.residual`) and the deployed agent (:mod:`smc_gym.policies.agents`), which needs no more.

| symbol  | meaning                                                   |
|---------|-----------------------------------------------------------|
| a_base  | base policy action, normalized torque, (2,) float32       |
| a_rl    | RL action in [-1, 1]^2                                    |
| beta    | residual scale (fraction of tau_max)                      |
"""
from __future__ import annotations

import numpy as np

from ..envs import OBS_DIM, OBS_E, OBS_EDOT

#: Which env observation entries the RL policy sees (the base always gets the full observation):
#: "full" = all 14; "errors" = e and e_dot only (indices 10-13), a pure feedback view that cannot
#: memorize the time course of one training episode.
OBSERVATIONS = {"full": slice(0, OBS_DIM), "errors": slice(OBS_E.start, OBS_EDOT.stop)}  # e, e_dot


def rl_observation(obs: np.ndarray, a_base: np.ndarray | None, observation: str = "full") -> np.ndarray:
    """The RL policy's input: obs[..., OBSERVATIONS[observation]] followed by a_base (if given).

    Works on one observation (14,) or a batch (n, 14); used by the wrapper and the deployed agent alike."""
    x = np.asarray(obs, np.float64)[..., OBSERVATIONS[observation]]
    if a_base is None:
        return x
    return np.concatenate([x, np.asarray(a_base, np.float32).astype(np.float64)], axis=-1)


def combine(a_base: np.ndarray, a_rl: np.ndarray, beta: float) -> np.ndarray:
    """a = clip(a_base + beta * a_rl, -1, 1) as float32 (a_base exactly when beta = 0)."""
    a_rl = np.clip(np.asarray(a_rl, np.float32), -1.0, 1.0)
    if beta == 0.0:
        return np.asarray(a_base, np.float32).copy()
    return np.clip(np.asarray(a_base, np.float32) + np.float32(beta) * a_rl, -1.0, 1.0).astype(np.float32)


__all__ = ["OBSERVATIONS", "combine", "rl_observation"]
