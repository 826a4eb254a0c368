"""The one table of RL algorithms: :data:`ALGORITHMS` maps a name to an :class:`AlgoSpec`.

An entry says everything train and deploy need about an algorithm: the stable-baselines3 class, the
hyperparameter dataclass (same names and meaning as SB3's, every field checked finite and in range
before SB3 sees it), and where the deterministic actor sits in the SB3 policy's ``state_dict`` (so that
the actor can be exported to safetensors and run in numpy without SB3, see :mod:`smc_gym.policies.actor`:
:func:`actor_from_state_dict`).
Adding an algorithm = one entry here + a configs/agents/<name>.yaml.

| algo | actor layers (state_dict keys)                 | output            | exploration noise              |
|------|------------------------------------------------|-------------------|--------------------------------|
| ppo  | mlp_extractor.policy_net.*, head action_net    | clip to [-1, 1]   | state-independent log_std      |
| sac  | actor.latent_pi.*, head actor.mu               | tanh              | actor.log_std (Linear), [-20, 2] |
| td3  | actor.mu.* (last Linear is the head)           | tanh              | none (deterministic actor)     |
"""
from __future__ import annotations

import dataclasses
import importlib
import math
from dataclasses import dataclass, field
from typing import Any

from ..config_io import ConfigError, bounded, check_bounds
from ..policies.actor import MlpActor


def require(where: str, ok: bool, name: str, value: Any, allowed: str) -> None:
    """ConfigError ``<where><name>=<value>: <allowed>`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{where}{name}={value!r}: {allowed}")


def finite(x: Any) -> bool:
    """True for a finite int or float (bools excluded)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


#: the ranges shared by every algorithm (learning rate, batch size, discount)
LEARNING_RATE = bounded(0.0, 1.0, "-", lo_open=True, hi_open=True)
BATCH_SIZE = bounded(1, 1_000_000, "samples")
GAMMA = bounded(0.0, 1.0, "-", lo_open=True)


@dataclass(frozen=True)
class PPOParams:
    """stable_baselines3.PPO hyperparameters (same names and meaning)."""

    learning_rate: float = field(default=3e-4, metadata=LEARNING_RATE)
    n_steps: int = field(default=1024, metadata=bounded(2, 10_000_000, "steps"))  #: rollout length per env
    batch_size: int = field(default=256, metadata=BATCH_SIZE)
    n_epochs: int = field(default=10, metadata=bounded(1, 1000, "epochs"))
    gamma: float = field(default=0.99, metadata=GAMMA)
    gae_lambda: float = field(default=0.95, metadata=bounded(0.0, 1.0, "-"))
    clip_range: float = field(default=0.2, metadata=bounded(0.0, 1.0, "-", lo_open=True, hi_open=True))
    ent_coef: float = field(default=0.0, metadata=bounded(0.0, 1.0, "-"))
    vf_coef: float = field(default=0.5, metadata=bounded(0.0, 100.0, "-"))
    max_grad_norm: float = field(default=0.5, metadata=bounded(0.0, 1e6, "-", lo_open=True))
    target_kl: float | None = field(default=None, metadata=bounded(0.0, 100.0, "nats", lo_open=True))  #: null: none

    def __post_init__(self) -> None:
        check_bounds(self, "hyperparams")

    def to_sb3(self, n_actions: int) -> dict:
        return dataclasses.asdict(self)


def _auto_initial(text: str) -> float | None:
    """The initial value of an ``auto_<x>`` ent_coef, or None when <x> is not a finite number > 0."""
    try:
        x = float(text[len("auto_"):])
    except ValueError:
        return None
    return x if math.isfinite(x) and x > 0 else None


@dataclass(frozen=True)
class OffPolicyParams:
    """Hyperparameters shared by the replay-buffer algorithms (SAC, TD3); SB3's names and meaning."""

    learning_rate: float = field(default=3e-4, metadata=LEARNING_RATE)
    buffer_size: int = field(default=200_000, metadata=bounded(1, 100_000_000, "transitions"))
    learning_starts: int = field(default=1000, metadata=bounded(0, 1_000_000_000, "steps"))
    batch_size: int = field(default=256, metadata=BATCH_SIZE)
    tau: float = field(default=0.005, metadata=bounded(0.0, 1.0, "-", lo_open=True))
    gamma: float = field(default=0.99, metadata=GAMMA)
    #: env steps (per env) between updates
    train_freq: int = field(default=1, metadata=bounded(1, 1_000_000, "steps"))
    gradient_steps: int = field(default=1, metadata=bounded(1, 10_000, "steps"))  #: gradient steps per update

    def __post_init__(self) -> None:
        check_bounds(self, "hyperparams")


@dataclass(frozen=True)
class SACParams(OffPolicyParams):
    """stable_baselines3.SAC hyperparameters (same names and meaning)."""

    #: "auto", "auto_<init>" (init > 0) or a fixed number
    ent_coef: str | float = field(default="auto", metadata=bounded(0.0, 100.0, "-", lo_open=True))
    target_entropy: str | float = field(default="auto", metadata=bounded(-1000.0, 1000.0, "nats"))  #: "auto" or a number
    target_update_interval: int = field(default=1, metadata=bounded(1, 1_000_000, "updates"))

    def __post_init__(self) -> None:
        w = "hyperparams."
        super().__post_init__()
        if isinstance(self.ent_coef, str):
            ok = self.ent_coef == "auto" or (self.ent_coef.startswith("auto_") and _auto_initial(self.ent_coef) is not None)
            require(w, ok, "ent_coef", self.ent_coef, "allowed: 'auto', 'auto_<initial value > 0>' or a number > 0")
        if isinstance(self.target_entropy, str):
            require(w, self.target_entropy == "auto", "target_entropy", self.target_entropy, "allowed: 'auto' or a number")

    def to_sb3(self, n_actions: int) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class TD3Params(OffPolicyParams):
    """stable_baselines3.TD3 hyperparameters (same names and meaning), the exploration noise as a sigma."""

    learning_rate: float = field(default=1e-3, metadata=LEARNING_RATE)  #: (SAC's default: 3e-4)
    policy_delay: int = field(default=2, metadata=bounded(1, 1000, "updates"))  #: critic updates per actor update
    #: std of the target policy smoothing noise (normalized action)
    target_policy_noise: float = field(default=0.2, metadata=bounded(0.0, 10.0, "normalized action"))
    target_noise_clip: float = field(default=0.5, metadata=bounded(0.0, 10.0, "normalized action"))  #: clip of that noise
    #: std of the Gaussian exploration noise (normalized action); 0 = none
    action_noise_sigma: float = field(default=0.1, metadata=bounded(0.0, 10.0, "normalized action"))

    def to_sb3(self, n_actions: int) -> dict:
        import numpy as np
        from stable_baselines3.common.noise import NormalActionNoise

        kwargs = dataclasses.asdict(self)
        sigma = kwargs.pop("action_noise_sigma")
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n_actions), sigma * np.ones(n_actions)) if sigma > 0 else None
        return kwargs


@dataclass(frozen=True)
class AlgoSpec:
    """One RL algorithm: its SB3 class, hyperparameters, and where its deterministic actor sits."""

    name: str
    sb3_class: str  #: "module:Class" of the stable-baselines3 algorithm
    hyperparams: type  #: frozen dataclass of its hyperparameters (with ``to_sb3(n_actions) -> kwargs``)
    actor_layers: str  #: state_dict prefix of the actor's nn.Sequential of Linear + activation layers
    actor_head: str | None  #: prefix of the output Linear; None = the last Linear of actor_layers
    squash: bool  #: True: action = tanh(head); False: action = clip(head, -1, 1)
    log_std: str | None = None  #: state_dict key (prefix) of the exploration log std, None = deterministic
    log_std_linear: bool = False  #: True: log_std is a Linear of the last hidden layer (SAC), else a vector
    own_policy_kwargs: tuple[str, ...] = ()  #: policy_kwargs only this algorithm accepts

    def model_class(self):
        """The stable-baselines3 class (imports SB3)."""
        module, cls = self.sb3_class.split(":")
        return getattr(importlib.import_module(module), cls)


ALGORITHMS: dict[str, AlgoSpec] = {
    "ppo": AlgoSpec("ppo", "stable_baselines3:PPO", PPOParams, actor_layers="mlp_extractor.policy_net",
                    actor_head="action_net", squash=False, log_std="log_std", own_policy_kwargs=("ortho_init",)),
    "sac": AlgoSpec("sac", "stable_baselines3:SAC", SACParams, actor_layers="actor.latent_pi", actor_head="actor.mu",
                    squash=True, log_std="actor.log_std", log_std_linear=True),
    "td3": AlgoSpec("td3", "stable_baselines3:TD3", TD3Params, actor_layers="actor.mu", actor_head=None, squash=True),
}

#: algorithm names, in table order
ALGOS = tuple(ALGORITHMS)


def algo_spec(name: str) -> AlgoSpec:
    """The table entry of ``name``; a ConfigError listing the known ones otherwise."""
    try:
        return ALGORITHMS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"algo={name!r}: unknown algorithm; allowed: {', '.join(ALGOS)}") from None


def _linear_indices(state: dict[str, Any], prefix: str) -> list[int]:
    """Sorted indices i with ``<prefix>.<i>.weight`` in ``state`` (the Linear layers of an nn.Sequential)."""
    out = []
    for key in state:
        rest = key[len(prefix) + 1:] if key.startswith(prefix + ".") else ""
        idx, _, leaf = rest.partition(".")
        if leaf == "weight" and idx.isdigit():
            out.append(int(idx))
    return sorted(out)


def actor_from_state_dict(algo: str, state: dict[str, Any], activation: str) -> MlpActor:
    """The actor in SB3 policy ``state`` (tensors or arrays) of algorithm ``algo``, where its table entry says
    it sits; a ValueError naming the missing key when the state is not an ``algo`` MlpPolicy (e.g. a model
    of another algorithm)."""
    import numpy as np

    spec = algo_spec(algo)
    state = {k: np.asarray(v.detach().cpu().numpy() if hasattr(v, "detach") else v) for k, v in state.items()}
    hidden = _linear_indices(state, spec.actor_layers)
    names = [f"{spec.actor_layers}.{i}" for i in hidden]
    if spec.actor_head is not None:
        names.append(spec.actor_head)
    if len(names) < 2:
        raise ValueError(f"not a {algo} MlpPolicy: no actor layers {spec.actor_layers}.<i>.weight")
    missing = [f"{n}.{leaf}" for n in names for leaf in ("weight", "bias") if f"{n}.{leaf}" not in state]
    if missing:
        raise ValueError(f"not a {algo} MlpPolicy: {missing[0]} missing")
    log_std = log_std_bias = None
    if spec.log_std is not None:
        key = f"{spec.log_std}.weight" if spec.log_std_linear else spec.log_std
        if key not in state:
            raise ValueError(f"not a {algo} MlpPolicy: {key} missing")
        log_std = state[key]
        log_std_bias = state.get(f"{spec.log_std}.bias") if spec.log_std_linear else None
    return MlpActor(algo, activation, "tanh" if spec.squash else "clip", [state[f"{n}.weight"] for n in names],
                    [state[f"{n}.bias"] for n in names], log_std, log_std_bias)


def actor_from_model(model: Any, algo: str, activation: str) -> MlpActor:
    """The actor of a live SB3 model (used by training to evaluate and to export)."""
    return actor_from_state_dict(algo, model.policy.state_dict(), activation)


__all__ = ["ALGORITHMS", "ALGOS", "AlgoSpec", "PPOParams", "SACParams", "TD3Params", "actor_from_model",
           "actor_from_state_dict", "algo_spec"]
