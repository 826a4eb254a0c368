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
from dataclasses import dataclass
from typing import Any

from ..config_io import ConfigError
from ..policies.actor import MlpActor


def require(where: str, ok: bool, name: str, value: Any, allowed: str) -> None:
    """ConfigError ``<where><name>=<value>: <allowed>`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{where}{name}={value!r}: {allowed}")


def finite(x: Any) -> bool:
    """True for a finite int or float (bools excluded)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check_common(hp: Any) -> None:
    """Checks shared by every algorithm (learning rate, batch size, discount)."""
    w = "hyperparams."
    require(w, finite(hp.learning_rate) and 0 < hp.learning_rate < 1, "learning_rate", hp.learning_rate,
            "allowed 0 < lr < 1")
    require(w, 1 <= hp.batch_size <= 1_000_000, "batch_size", hp.batch_size, "allowed 1..1000000")
    require(w, finite(hp.gamma) and 0 < hp.gamma <= 1, "gamma", hp.gamma, "allowed 0 < gamma <= 1")


@dataclass(frozen=True)
class PPOParams:
    """stable_baselines3.PPO hyperparameters (same names and meaning)."""

    learning_rate: float = 3e-4
    n_steps: int = 1024  #: rollout length per env
    batch_size: int = 256
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float | None = None

    def __post_init__(self) -> None:
        w = "hyperparams."
        _check_common(self)
        require(w, 2 <= self.n_steps <= 10_000_000, "n_steps", self.n_steps, "allowed 2..1e7")
        require(w, 1 <= self.n_epochs <= 1000, "n_epochs", self.n_epochs, "allowed 1..1000")
        require(w, finite(self.gae_lambda) and 0 <= self.gae_lambda <= 1, "gae_lambda", self.gae_lambda, "allowed 0..1")
        require(w, finite(self.clip_range) and 0 < self.clip_range < 1, "clip_range", self.clip_range,
                "allowed 0 < clip_range < 1")
        require(w, finite(self.ent_coef) and 0 <= self.ent_coef <= 1, "ent_coef", self.ent_coef, "allowed 0..1")
        require(w, finite(self.vf_coef) and 0 <= self.vf_coef <= 100, "vf_coef", self.vf_coef, "allowed 0..100")
        require(w, finite(self.max_grad_norm) and 0 < self.max_grad_norm <= 1e6, "max_grad_norm", self.max_grad_norm,
                "allowed 0 < max_grad_norm <= 1e6")
        require(w, self.target_kl is None or (finite(self.target_kl) and self.target_kl > 0), "target_kl",
                self.target_kl, "allowed > 0 or null")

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

    learning_rate: float = 3e-4
    buffer_size: int = 200_000
    learning_starts: int = 1000
    batch_size: int = 256
    tau: float = 0.005
    gamma: float = 0.99
    train_freq: int = 1  #: env steps (per env) between updates
    gradient_steps: int = 1  #: gradient steps per update

    def __post_init__(self) -> None:
        w = "hyperparams."
        _check_common(self)
        require(w, 1 <= self.buffer_size <= 100_000_000, "buffer_size", self.buffer_size, "allowed 1..1e8")
        require(w, 0 <= self.learning_starts <= 1_000_000_000, "learning_starts", self.learning_starts, "allowed 0..1e9")
        require(w, finite(self.tau) and 0 < self.tau <= 1, "tau", self.tau, "allowed 0 < tau <= 1")
        require(w, 1 <= self.train_freq <= 1_000_000, "train_freq", self.train_freq, "allowed 1..1000000")
        require(w, 1 <= self.gradient_steps <= 10_000, "gradient_steps", self.gradient_steps, "allowed 1..10000")


@dataclass(frozen=True)
class SACParams(OffPolicyParams):
    """stable_baselines3.SAC hyperparameters (same names and meaning)."""

    ent_coef: str | float = "auto"  #: "auto", "auto_<init>" (init > 0) or a fixed number > 0
    target_entropy: str | float = "auto"
    target_update_interval: int = 1

    def __post_init__(self) -> None:
        w = "hyperparams."
        super().__post_init__()
        require(w, 1 <= self.target_update_interval <= 1_000_000, "target_update_interval",
                self.target_update_interval, "allowed 1..1000000")
        if isinstance(self.ent_coef, str):
            ok = self.ent_coef == "auto" or (self.ent_coef.startswith("auto_") and _auto_initial(self.ent_coef) is not None)
            require(w, ok, "ent_coef", self.ent_coef, "allowed: 'auto', 'auto_<initial value > 0>' or a number > 0")
        else:
            require(w, finite(self.ent_coef) and 0 < self.ent_coef <= 100, "ent_coef", self.ent_coef,
                    "allowed 0 < ent_coef <= 100")
        if isinstance(self.target_entropy, str):
            require(w, self.target_entropy == "auto", "target_entropy", self.target_entropy, "allowed: 'auto' or a number")
        else:
            require(w, finite(self.target_entropy) and abs(self.target_entropy) <= 1000, "target_entropy",
                    self.target_entropy, "allowed: 'auto' or a number in -1000..1000")

    def to_sb3(self, n_actions: int) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class TD3Params(OffPolicyParams):
    """stable_baselines3.TD3 hyperparameters (same names and meaning), the exploration noise as a sigma."""

    learning_rate: float = 1e-3  #: (SAC's default: 3e-4)
    policy_delay: int = 2  #: critic updates per actor update
    target_policy_noise: float = 0.2  #: std of the target policy smoothing noise (normalized action)
    target_noise_clip: float = 0.5  #: clip of that noise
    action_noise_sigma: float = 0.1  #: std of the Gaussian exploration noise (normalized action); 0 = none

    def __post_init__(self) -> None:
        w = "hyperparams."
        super().__post_init__()
        require(w, 1 <= self.policy_delay <= 1000, "policy_delay", self.policy_delay, "allowed 1..1000")
        for name in ("target_policy_noise", "target_noise_clip", "action_noise_sigma"):
            v = getattr(self, name)
            require(w, finite(v) and 0 <= v <= 10, name, v, "allowed 0..10 (normalized action units)")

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
