"""A trained agent's actor as plain arrays: numpy forward pass, safetensors file, no SB3 and no pickle.

The actor describes itself (:meth:`MlpActor.architecture`, stored in agent.json): its layers, activation,
output and exploration noise, so deploying needs no algorithm table (training cuts the actor out of an
SB3 policy with :func:`smc_gym.rl.algorithms.actor_from_state_dict`). :meth:`MlpActor.save` writes its
tensors to ``actor.safetensors`` and returns the JSON-able architecture; :meth:`MlpActor.load` reads them
back with the architecture checked against the tensors. The forward pass is

    h_0 = x (float32);  h_{i+1} = act(W_i h_i + b_i);  y = W_head h_n + b_head
    action = tanh(y) (output "tanh": SAC, TD3)  or  clip(y, -1, 1) (output "clip": PPO)   (deterministic: SB3's mean action)

and with ``deterministic=False`` the SB3 sampling: a state-independent log std (PPO) y + exp(log_std) N(0, 1)
then the output; a state-dependent one (SAC) tanh(y + exp(clip(W_std h_n + b_std, -20, 2)) N(0, 1)); no
noise (TD3) is deterministic either way (as SB3's). It equals SB3's ``predict`` on the same input to
float32 rounding (tested to 1e-6).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PolicyUnavailable

#: activations by config name (smc_gym.rl.config.ACTIVATIONS); LeakyReLU with torch's slope 0.01
ACTIVATIONS = {
    "relu": lambda x: np.maximum(x, np.float32(0.0)),
    "tanh": np.tanh,
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, np.float32(0.0)))),
    "leaky_relu": lambda x: np.where(x > 0, x, np.float32(0.01) * x),
}
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  #: SAC's clamp of the state-dependent log std (SB3's constants)
ACTOR_FILE = "actor.safetensors"
OUTPUTS = ("tanh", "clip")  #: the action from the head y: tanh(y), or clip(y, -1, 1)
NOISES = ("none", "state_independent", "state_dependent")  #: the exploration noise of a sampled action


class AgentUnavailable(PolicyUnavailable):
    """An agent's deploy files are missing, truncated, corrupt or inconsistent (one-line message); a
    :class:`~smc_gym.errors.PolicyUnavailable`, so the evaluator skips that agent with a notice."""


@dataclass
class MlpActor:
    """Deterministic (and sampling) actor of an SB3 MlpPolicy as float32 arrays.

    ``weights[i]`` is (out, in) like torch's nn.Linear; the last pair is the head.
    """

    algo: str  #: the algorithm it was trained with (a label: the arrays say how it acts)
    activation: str  #: a key of ACTIVATIONS
    output: str  #: a key of OUTPUTS: "tanh" (SAC, TD3) or "clip" (PPO)
    weights: list[np.ndarray]
    biases: list[np.ndarray]
    log_std: np.ndarray | None = None  #: state-independent (PPO): (act_dim,); state-dependent (SAC): (act_dim, hidden)
    log_std_bias: np.ndarray | None = None  #: state-dependent (SAC): (act_dim,)

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation {self.activation!r}: allowed {', '.join(ACTIVATIONS)}")
        if self.output not in OUTPUTS:
            raise ValueError(f"output {self.output!r}: allowed {', '.join(OUTPUTS)}")
        self.weights = [np.ascontiguousarray(w, np.float32) for w in self.weights]
        self.biases = [np.ascontiguousarray(b, np.float32) for b in self.biases]
        self._wt = [w.T.copy() for w in self.weights]  # (in, out) for x @ W^T

    # --- shape ---------------------------------------------------------------------------------------
    @property
    def obs_dim(self) -> int:
        return int(self.weights[0].shape[1])

    @property
    def act_dim(self) -> int:
        return int(self.weights[-1].shape[0])

    @property
    def hidden(self) -> list[int]:
        return [int(w.shape[0]) for w in self.weights[:-1]]

    def architecture(self) -> dict[str, Any]:
        """JSON-able description (what :meth:`load` checks the tensors against)."""
        return {"algo": self.algo, "obs_dim": self.obs_dim, "act_dim": self.act_dim, "net_arch": self.hidden,
                "activation": self.activation, "output": self.output, "noise": self.noise}

    @property
    def noise(self) -> str:
        """The exploration noise, a key of NOISES."""
        if self.log_std is None:
            return "none"
        return "state_dependent" if self.log_std_bias is not None else "state_independent"

    # --- forward -------------------------------------------------------------------------------------
    def __call__(self, x: np.ndarray, deterministic: bool = True, rng: np.random.Generator | None = None) -> np.ndarray:
        """Actions (n, act_dim) float32 in [-1, 1] for inputs ``x`` (n, obs_dim)."""
        act = ACTIVATIONS[self.activation]
        h = np.asarray(x, np.float32)
        for wt, b in zip(self._wt[:-1], self.biases[:-1], strict=True):
            h = act(h @ wt + b).astype(np.float32)
        y = h @ self._wt[-1] + self.biases[-1]
        if not deterministic and self.log_std is not None:
            rng = rng if rng is not None else np.random.default_rng()
            if self.log_std_bias is not None:
                ls = np.clip(h @ self.log_std.T + self.log_std_bias, LOG_STD_MIN, LOG_STD_MAX)
            else:
                ls = self.log_std
            y = y + np.exp(ls) * rng.standard_normal(y.shape).astype(np.float32)
        return (np.tanh(y) if self.output == "tanh" else np.clip(y, -1.0, 1.0)).astype(np.float32)

    # --- files ---------------------------------------------------------------------------------------
    def tensors(self) -> dict[str, np.ndarray]:
        out = {}
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            out[f"layers.{i}.weight"], out[f"layers.{i}.bias"] = w, b
        if self.log_std is not None:
            out["log_std.weight" if self.log_std_bias is not None else "log_std"] = np.asarray(self.log_std, np.float32)
        if self.log_std_bias is not None:
            out["log_std.bias"] = np.asarray(self.log_std_bias, np.float32)
        return out

    def save(self, folder: str | os.PathLike) -> dict[str, Any]:
        """Write ``folder/actor.safetensors``; returns :meth:`architecture`."""
        from safetensors.numpy import save_file

        save_file(self.tensors(), str(Path(folder) / ACTOR_FILE))
        return self.architecture()

    @classmethod
    def load(cls, folder: str | os.PathLike, arch: dict[str, Any], where: str = "agent") -> MlpActor:
        """The actor in ``folder/actor.safetensors`` with architecture ``arch``; AgentUnavailable (one line)
        when the file is missing, truncated or corrupt, or its tensors do not match ``arch``."""
        from safetensors.numpy import load_file

        path = Path(folder) / ACTOR_FILE
        if not path.is_file():
            raise AgentUnavailable(f"{where}: {path} is missing")
        try:
            t = load_file(str(path))
        except Exception as exc:  # safetensors raises its own error type for truncated/corrupt files
            raise AgentUnavailable(f"{where}: {path} is not a readable safetensors file ({exc})") from None
        try:
            return cls._from_tensors(t, arch)
        except (KeyError, TypeError, ValueError) as exc:
            raise AgentUnavailable(f"{where}: {path} does not match its architecture ({exc})") from None

    @classmethod
    def _from_tensors(cls, t: dict[str, np.ndarray], arch: dict[str, Any]) -> MlpActor:
        algo, sizes = arch["algo"], [int(arch["obs_dim"]), *map(int, arch["net_arch"]), int(arch["act_dim"])]
        noise = arch.get("noise", "none")
        if noise not in NOISES:
            raise ValueError(f"noise {noise!r}: allowed {', '.join(NOISES)}")
        weights = [t[f"layers.{i}.weight"] for i in range(len(sizes) - 1)]
        biases = [t[f"layers.{i}.bias"] for i in range(len(sizes) - 1)]
        expected = {f"layers.{i}.{leaf}" for i in range(len(sizes) - 1) for leaf in ("weight", "bias")}
        log_std = log_std_bias = None
        if noise != "none":
            if noise == "state_dependent":
                log_std, log_std_bias = t["log_std.weight"], t["log_std.bias"]
                expected |= {"log_std.weight", "log_std.bias"}
                if log_std.shape != (sizes[-1], sizes[-2]) or log_std_bias.shape != (sizes[-1],):
                    raise ValueError(f"log_std of shape {log_std.shape}")
            else:
                log_std = t["log_std"]
                expected.add("log_std")
                if log_std.shape != (sizes[-1],):
                    raise ValueError(f"log_std of shape {log_std.shape}")
        extra = sorted(set(t) - expected)
        if extra:
            raise ValueError(f"unexpected tensor {extra[0]!r} for a {algo} actor")
        for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
            if w.shape != (sizes[i + 1], sizes[i]) or b.shape != (sizes[i + 1],):
                raise ValueError(f"layers.{i} of shape {w.shape}, expected {(sizes[i + 1], sizes[i])}")
        for name, a in t.items():
            if a.dtype != np.float32 or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} is not finite float32")
        return cls(algo, arch["activation"], arch["output"], weights, biases, log_std, log_std_bias)


__all__ = ["ACTIVATIONS", "ACTOR_FILE", "NOISES", "OUTPUTS", "AgentUnavailable", "MlpActor"]
