"""Agent configs: configs/agents/<agent>.yaml -> a frozen, validated :class:`AgentConfig`.

The layout follows rl-baselines3-zoo (``n_timesteps``, ``n_envs``, ``policy``, ``policy_kwargs``,
``normalize``, the algorithm's hyperparameters), with the smc-gym specifics on top: the scenario, the
residual base, the training horizon and the periodic tracking evaluation. Unknown keys, wrong types and
out-of-range or non-finite values are :class:`~smc_gym.config_io.ConfigError` s naming the field (the
hyperparameter dataclasses live in the algorithm table, :mod:`smc_gym.rl.algorithms`).

Example (configs/agents/residual-sac.yaml)::

    algo: sac
    residual: proposed        # base policy from make_policy; null = pure RL
    beta: 0.05                # a = clip(a_base + beta * a_rl, -1, 1), i.e. tau = tau_base + beta tau_max a_rl
    scenario: light-arm
    train_horizon: 3.0        # [s] episodes during training only; evaluation runs the full scenario
    n_timesteps: 100000
    policy_kwargs: {net_arch: [64, 64], activation_fn: relu}
    hyperparams: {learning_rate: 3.0e-4, batch_size: 256, gamma: 0.99}
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Mapping

from ..config_io import ConfigError, bounded, check_bounds, from_mapping, load_yaml, plain, resolve_config
from .algorithms import ALGORITHMS, ALGOS, PPOParams, SACParams, TD3Params, algo_spec
from .algorithms import require as _require

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")


@dataclass(frozen=True)
class PolicyKwargs:
    """Network of the SB3 ``MlpPolicy`` (actor and critics share the layout)."""

    net_arch: tuple[int, ...] = field(default=(64, 64), metadata=bounded(1, 1024, "units"))  #: hidden layer sizes
    activation_fn: str = "tanh"  #: one of ACTIVATIONS
    #: initial log std of the Gaussian (PPO, SAC); None = SB3 default
    log_std_init: float | None = field(default=None, metadata=bounded(-20.0, 2.0, "-"))
    ortho_init: bool | None = None  #: PPO orthogonal init; None = SB3 default

    def __post_init__(self) -> None:
        w = "policy_kwargs."
        check_bounds(self, "policy_kwargs")
        _require(w, len(self.net_arch) >= 1, "net_arch", list(self.net_arch), "one or more layer sizes in 1..1024")
        _require(w, self.activation_fn in ACTIVATIONS, "activation_fn", self.activation_fn,
                 f"allowed: {', '.join(ACTIVATIONS)}")

    def to_sb3(self, algo: str) -> dict:
        import torch.nn as nn

        act = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}[self.activation_fn]
        kwargs: dict[str, Any] = {"net_arch": list(self.net_arch), "activation_fn": act}
        if self.log_std_init is not None:
            kwargs["log_std_init"] = self.log_std_init
        if self.ortho_init is not None:
            if "ortho_init" not in algo_spec(algo).own_policy_kwargs:
                raise ConfigError(f"policy_kwargs.ortho_init: not accepted by {algo}")
            kwargs["ortho_init"] = self.ortho_init
        return kwargs


HYPERPARAMS = {name: spec.hyperparams for name, spec in ALGORITHMS.items()}


@dataclass(frozen=True)
class AgentConfig:
    """Everything that defines a training run (and, with the trained files, the deployed agent)."""

    algo: str  #: a key of smc_gym.rl.algorithms.ALGORITHMS ("ppo", "sac", "td3")
    residual: str | None = None  #: base policy name for make_policy (residual RL); None = pure RL
    #: residual scale: a = clip(a_base + beta a_rl); pure RL: a = clip(beta a_rl)
    beta: float = field(default=0.05, metadata=bounded(0.0, 1.0, "-"))
    include_base_action: bool = True  #: residual only: append the base's action to the observation
    observation: str = "full"  #: what the RL policy sees: "full" (14 values) or "errors" (e, e_dot)
    scenario: str = "case1"  #: training scenario (name under configs/scenarios/ or a path)
    #: horizon override during training; None = the scenario's
    train_horizon: float | None = field(default=None, metadata=bounded(0.0, 1e4, "s", lo_open=True))
    #: training only: the RL action is held this many control periods
    action_repeat: int = field(default=1, metadata=bounded(1, 1000, "periods"))
    #: training only: env i starts the sine reference (i mod k)/k of a period later (q0 keeps the initial
    #: error), so short episodes cover the whole cycle; 1 = no shift
    train_time_shifts: int = field(default=1, metadata=bounded(1, 256, "shifts"))
    #: env steps (control periods) of training, summed over envs
    n_timesteps: int = field(default=100_000, metadata=bounded(1, 10**11, "steps"))
    n_envs: int = field(default=1, metadata=bounded(1, 256, "envs"))
    seed: int = field(default=0, metadata=bounded(0, 2**32 - 1, "-"))
    normalize: bool = True  #: VecNormalize on observations (stats saved as vecnormalize.pkl)
    normalize_reward: bool = False  #: VecNormalize on rewards (training only)
    #: training only: rewards below -reward_clip are clipped (the env's failure reward, up to about -6e5
    #: in one step, would wreck a critic); None = no clipping
    reward_clip: float | None = field(default=None, metadata=bounded(0.0, 1e12, "-", lo_open=True))
    #: normalized observations are clipped to +-clip_obs
    clip_obs: float = field(default=10.0, metadata=bounded(0.0, 1e6, "-", lo_open=True))
    #: env steps between tracking evaluations (plus one at the end)
    eval_freq: int = field(default=10_000, metadata=bounded(1, 10**11, "steps"))
    eval_scenarios: tuple[str, ...] = ()  #: scenarios evaluated; the first picks the best model; () = (scenario,)
    #: evaluation horizon; None = the scenario's full horizon
    eval_horizon: float | None = field(default=None, metadata=bounded(0.0, 1e4, "s", lo_open=True))
    best_by: str = "first"  #: best-model score: "first" (first eval scenario's mean RMSE) or "mean_relative"
    policy: str = "MlpPolicy"
    policy_kwargs: PolicyKwargs = field(default_factory=PolicyKwargs)
    hyperparams: PPOParams | SACParams | TD3Params | None = None  #: None = defaults of ``algo``
    description: str = ""

    def __post_init__(self) -> None:
        _require("", self.algo in ALGOS, "algo", self.algo, f"allowed: {', '.join(ALGOS)}")
        if self.hyperparams is None:
            object.__setattr__(self, "hyperparams", HYPERPARAMS[self.algo]())
        elif not isinstance(self.hyperparams, HYPERPARAMS[self.algo]):
            raise ConfigError(f"hyperparams: {type(self.hyperparams).__name__} given for algo={self.algo!r}")
        from ..policies.observation import OBSERVATIONS

        _require("", self.observation in OBSERVATIONS, "observation", self.observation,
                 f"allowed: {', '.join(OBSERVATIONS)}")
        check_bounds(self)
        _require("", self.best_by in ("first", "mean_relative"), "best_by", self.best_by,
                 "allowed: first, mean_relative")
        _require("", self.best_by == "first" or self.residual is not None, "best_by", self.best_by,
                 "mean_relative needs a residual base (it divides by the base's RMSE)")
        _require("", self.policy == "MlpPolicy", "policy", self.policy, "allowed: MlpPolicy")
        if self.residual is not None:
            _require("", bool(self.residual.strip()), "residual", self.residual, "a policy name or null")
        self.policy_kwargs.to_sb3(self.algo)  # validates algo-specific keys
        # scenarios must exist (and validate, with the training override)
        from ..scenarios import load_scenario

        load_scenario(self.scenario, **({"horizon": self.train_horizon} if self.train_horizon else {}))
        for name in self.eval_scenarios:
            load_scenario(name, **({"horizon": self.eval_horizon} if self.eval_horizon else {}))

    @property
    def name(self) -> str:
        """Default agent name: ``<algo>`` or ``residual-<algo>``."""
        return f"residual-{self.algo}" if self.residual else self.algo

    @property
    def evaluation_scenarios(self) -> tuple[str, ...]:
        return self.eval_scenarios or (self.scenario,)

    def to_dict(self) -> dict:
        return plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "") -> AgentConfig:
        data = dict(data)
        prefix = f"{where}: " if where else ""
        algo = data.get("algo")
        if algo not in ALGOS:
            raise ConfigError(f"{prefix}algo={algo!r}: allowed: {', '.join(ALGOS)}")
        hp = data.get("hyperparams")
        if hp is not None:
            if not isinstance(hp, Mapping):
                raise ConfigError(f"{prefix}hyperparams: expected a mapping, got {hp!r}")
            try:
                data["hyperparams"] = from_mapping(HYPERPARAMS[algo], hp, "hyperparams")
            except ConfigError as exc:
                raise ConfigError(f"{prefix}{exc} (algo {algo})") from None
        try:
            return from_mapping(cls, data)
        except ConfigError as exc:
            raise ConfigError(f"{prefix}{exc}") from None

    def replace(self, **changes: Any) -> AgentConfig:
        """A copy with top-level fields replaced (validated again); changing ``algo`` resets hyperparams."""
        data = self.to_dict()
        if "algo" in changes and changes["algo"] != self.algo:
            data.pop("hyperparams")
        data.update(changes)
        return AgentConfig.from_dict(data)


def load_agent_config(name_or_path: str | os.PathLike) -> AgentConfig:
    """An agent config by name (configs/agents/<name>.yaml) or path."""
    path = resolve_config("agents", name_or_path)
    return AgentConfig.from_dict(load_yaml(path), str(path.name))


def agent_config_names() -> list[str]:
    from ..config_io import config_names

    return config_names("agents")


__all__ = [
    "ALGOS",
    "AgentConfig",
    "PPOParams",
    "PolicyKwargs",
    "SACParams",
    "TD3Params",
    "agent_config_names",
    "load_agent_config",
]
