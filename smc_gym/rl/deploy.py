"""Trained agents as fixed policies with the stable-baselines3 ``predict`` contract.

An agent folder (written by ``python -m smc_gym.train``) holds ``model.zip``, ``config.yaml`` (the
resolved :class:`~smc_gym.rl.config.AgentConfig`) and, with ``normalize: true``, ``vecnormalize.pkl``.
:func:`load_agent` turns it into an :class:`AgentPolicy` that acts on the *standard* env at every
control period:

    x      = obs[observation set] (+ a_base if include_base_action), normalized with the saved VecNormalize statistics
    a_rl   = pi(x)                      (SB3 policy, deterministic = mean action)
    action = clip(a_base + beta a_rl)   (a_base = 0 for pure RL)

The state returned by ``predict`` is the base policy's state (for the SMCs v_hat, (n_envs, 3, 2)),
None for pure RL: the agent itself keeps no episode memory.
"""
from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from .config import AgentConfig
from .residual import combine, rl_observation

#: Where ``make_policy("ppo" | "sac" | "residual-sac", env)`` looks for agents/<name>/;
#: override with the SMC_GYM_AGENTS_DIR environment variable.
AGENTS_DIR = Path(os.environ.get("SMC_GYM_AGENTS_DIR", Path(__file__).resolve().parents[2] / "agents"))


class ObsNormalizer:
    """Frozen VecNormalize observation transform: clip((x - mean) / sqrt(var + eps), +-clip)."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, clip_obs: float, epsilon: float):
        self.mean = np.asarray(mean, np.float64).copy()
        self.std = np.sqrt(np.asarray(var, np.float64) + epsilon)
        self.clip_obs = float(clip_obs)

    @classmethod
    def from_vecnormalize(cls, vn: Any) -> "ObsNormalizer":
        return cls(vn.obs_rms.mean, vn.obs_rms.var, vn.clip_obs, vn.epsilon)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) / self.std, -self.clip_obs, self.clip_obs)


_ACTIVATIONS = {
    "ReLU": lambda x: np.maximum(x, 0.0),
    "Tanh": np.tanh,
    "ELU": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "LeakyReLU": lambda x: np.where(x > 0, x, 0.01 * x),
}


def numpy_actor(policy: Any):
    """The deterministic action of an SB3 MlpPolicy (SAC: tanh(mu); PPO: the Gaussian mean) as a
    float32 numpy function, or None when the network is not a plain MLP. A single-row forward pass in
    numpy costs a few microseconds where torch costs about 100 (the evaluator runs 10,000-step episodes);
    it agrees with SB3's predict to float32 rounding (tested to 1e-6)."""
    import torch.nn as nn
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if hasattr(policy, "actor") and hasattr(policy.actor, "latent_pi"):  # SAC
        actor = policy.actor
        if getattr(actor, "use_sde", False) or not isinstance(actor.features_extractor, FlattenExtractor):
            return None
        modules, head, squash = list(actor.latent_pi), actor.mu, True
    elif hasattr(policy, "mlp_extractor") and hasattr(policy, "action_net"):  # PPO
        fe = getattr(policy, "pi_features_extractor", policy.features_extractor)
        if getattr(policy, "use_sde", False) or not isinstance(fe, FlattenExtractor):
            return None
        modules, head, squash = list(policy.mlp_extractor.policy_net), policy.action_net, False
    else:
        return None
    layers = []
    for m in modules + [head]:
        if isinstance(m, nn.Linear):
            layers.append(("linear", m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()))
        elif type(m).__name__ in _ACTIVATIONS and (type(m).__name__ != "LeakyReLU" or m.negative_slope == 0.01):
            layers.append(("act", _ACTIVATIONS[type(m).__name__], None))
        else:
            return None

    def forward(x: np.ndarray) -> np.ndarray:
        h = np.asarray(x, np.float32)
        for kind, a, b in layers:
            h = (h @ a + b) if kind == "linear" else a(h).astype(np.float32)
        return np.tanh(h) if squash else np.clip(h, -1.0, 1.0)

    return forward


class AgentPolicy:
    """A trained SB3 model (plus optional base policy and normalization) as one fixed policy."""

    def __init__(self, model: Any, config: AgentConfig, base: Any = None,
                 normalizer: ObsNormalizer | None = None, name: str | None = None):
        import torch as th

        self._th = th
        self.model = model
        self.config = config
        self.base = base
        self.beta = float(config.beta)
        self.include_base_action = bool(config.include_base_action and base is not None)
        self.normalizer = normalizer
        self.name = name or config.name
        self.action_space = model.action_space
        self._fast = numpy_actor(model.policy)  # deterministic actions without torch (None: use torch)

    def _rl_input(self, obs: np.ndarray, a_base: np.ndarray) -> np.ndarray:
        x = rl_observation(obs, a_base if self.include_base_action else None, self.config.observation)
        return self.normalizer(x) if self.normalizer is not None else x

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """(action float32 in [-1, 1], state) for one observation (14,) or a batch (n, 14)."""
        obs = np.asarray(observation, np.float64)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        n = obs.shape[0]
        if self.base is not None:
            a_base, state = self.base.predict(obs, state, episode_start, True)
            a_base = np.asarray(a_base, np.float32).reshape(n, 2)
        else:
            a_base, state = np.zeros((n, 2), np.float32), None
        x = self._rl_input(obs, a_base)
        if deterministic and self._fast is not None:
            a_rl = self._fast(x)
        else:
            th = self._th
            with th.no_grad():
                a_rl = self.model.policy._predict(th.as_tensor(x, dtype=th.float32),
                                                  deterministic=deterministic).numpy()
        a = combine(a_base, np.clip(a_rl, -1.0, 1.0), self.beta)
        return (a[0] if single else a), state

    def __repr__(self) -> str:
        base = f", base={self.config.residual!r}, beta={self.beta}" if self.base is not None else ""
        return f"AgentPolicy({self.name!r}, algo={self.config.algo!r}{base})"


def _model_class(algo: str):
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo]


def load_agent(path: str | os.PathLike, env: Any, name: str | None = None, **overrides: Any) -> AgentPolicy:
    """The agent stored in folder ``path`` as an :class:`AgentPolicy` for ``env``.

    Raises PolicyUnavailable (a FileNotFoundError) when model.zip or config.yaml is missing.
    ``overrides``: ``beta`` (float) only, e.g. beta=0 to run the bare base.
    """
    from ..config_io import load_yaml
    from ..policies import PolicyUnavailable, make_policy

    path = Path(path)
    model_file, config_file = path / "model.zip", path / "config.yaml"
    for f in (model_file, config_file):
        if not f.is_file():
            raise PolicyUnavailable(
                f"agent {name or path.name!r}: {f} is missing; train it with "
                f"`python -m smc_gym.train` (see configs/agents/)")
    unknown = set(overrides) - {"beta"}
    if unknown:
        raise ValueError(f"agent {name or path.name!r}: unknown override {sorted(unknown)[0]!r}; allowed: beta")
    config = AgentConfig.from_dict(load_yaml(config_file), str(config_file))
    if overrides:
        config = config.replace(**overrides)
    model = _model_class(config.algo).load(model_file, device="cpu")
    model.policy.set_training_mode(False)
    normalizer = None
    if config.normalize:
        vn_file = path / "vecnormalize.pkl"
        if not vn_file.is_file():
            raise PolicyUnavailable(f"agent {name or path.name!r}: {vn_file} is missing")
        with open(vn_file, "rb") as fh:
            normalizer = ObsNormalizer.from_vecnormalize(pickle.load(fh))
    base = make_policy(config.residual, env) if config.residual else None
    return AgentPolicy(model, config, base=base, normalizer=normalizer, name=name or path.name)


__all__ = ["AgentPolicy", "ObsNormalizer", "load_agent", "numpy_actor", "AGENTS_DIR"]
