"""The trained RL agents as a policy family: agent folders read without pickle, numpy and safetensors only.

The agent names are found, not listed: every configs/agents/<name>.yaml and every folder
agents/<name>/ holding trained seeds (:func:`agent_names`, :data:`AGENTS_DIR`). ``make_policy(name, env)``
deploys the agent's default training seed, ``make_policy(name, env, seed=k)`` seed k (:func:`make_agent`,
with make_policy handed down as the builder of a residual agent's base); a name whose folder holds no
trained seed raises :class:`~smc_gym.policies.actor.AgentUnavailable` (a PolicyUnavailable).

Folder layout (written by ``python -m smc_gym.train``, or converted from an SB3 run folder by
``python -m smc_gym.rl.export``)::

    agents/<name>/
      default_seed.txt         the training seed that make_policy(name, env) deploys
      seed-<k>/                one training run (a model card)
        agent.json             deploy card: algo, residual base, beta, observation layout, actor architecture
        actor.safetensors      actor weights (float32)
        normalization.json     the frozen VecNormalize observation statistics (mean, var, clip_obs, epsilon)
        model.zip              SB3 model, for continued training only (deploy never opens it)
        vecnormalize.pkl       SB3 VecNormalize, for continued training only (deploy never opens it)
        config.yaml command.txt seed.txt versions.txt learning_curve.csv learning_curve.png train_info.json

Deploying reads only agent.json, normalization.json (``json``) and actor.safetensors (``safetensors``):
no file is unpickled, and neither torch nor stable-baselines3 is imported. :func:`load_agent` turns a
seed folder into an :class:`AgentPolicy` that acts on the *standard* env at every control period:

    x      = obs[observation set] (+ a_base if include_base_action), normalized with the saved statistics
    a_rl   = pi(x)                      (numpy actor, deterministic = SB3's mean action)
    action = clip(a_base + beta a_rl)   (a_base = 0 for pure RL)

The state returned by ``predict`` is the base policy's state (for the SMCs v_hat, (n_envs, 3, 2)),
None for pure RL: the agent itself keeps no episode memory. A folder whose files are missing,
truncated, corrupt or inconsistent (a residual base that is a path, the agent itself or a cycle of
agents) raises :class:`~smc_gym.policies.actor.AgentUnavailable` (a :class:`~smc_gym.policies.PolicyUnavailable`):
the evaluator skips that agent with a one-line notice when its default seed cannot be deployed, and
refuses the run with one line when another of its seeds cannot (or a ``seed-*`` entry is not a seed:
:func:`seed_folder_problems`), so that an agent's mean is never over a silent subset of its seeds.
Seed folder names are canonical, ``seed-<k>`` with k in 0..2^32 - 1 written without leading zeros.
"""
from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from ..config_io import AGENTS_DIR as _AGENTS_DIR
from ..config_io import ConfigError, bounded, check_bounds, config_names, field_range
from .base import BasePolicy
from .actor import ACTOR_FILE, AgentUnavailable, MlpActor
from .observation import OBSERVATIONS, combine, rl_observation

#: Where ``make_policy(<agent name>, env)`` looks for agents/<name>/: SMC_GYM_AGENTS_DIR, the checkout's
#: agents/ or the installed package data (:data:`smc_gym.config_io.AGENTS_DIR`).
AGENTS_DIR = _AGENTS_DIR

CARD_FILE, NORMALIZATION_FILE, DEFAULT_SEED_FILE = "agent.json", "normalization.json", "default_seed.txt"
DEPLOY_FILES = (CARD_FILE, ACTOR_FILE, NORMALIZATION_FILE)  #: what deploying reads (normalization: if normalized)
FORMAT, FORMAT_VERSION = "smc-gym-agent", 1
#: a seed folder's name: seed-<k>, k a decimal without leading zeros in 0..MAX_SEED (the range of a train_seed)
_SEED_DIR = re.compile(r"seed-(0|[1-9][0-9]{0,9})")
MAX_SEED = 2**32 - 1


def seed_dir(agent_dir: str | os.PathLike, seed: int) -> Path:
    """agents/<name>/seed-<seed>."""
    return Path(agent_dir) / f"seed-{int(seed)}"


class ObsNormalizer:
    """Frozen VecNormalize observation transform: clip((x - mean) / sqrt(var + eps), +-clip)."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, clip_obs: float, epsilon: float):
        self.mean = np.asarray(mean, np.float64).copy()
        self.var = np.asarray(var, np.float64).copy()
        self.epsilon = float(epsilon)
        self.std = np.sqrt(self.var + self.epsilon)
        self.clip_obs = float(clip_obs)

    @classmethod
    def from_vecnormalize(cls, vn: Any) -> ObsNormalizer:
        return cls(vn.obs_rms.mean, vn.obs_rms.var, vn.clip_obs, vn.epsilon)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) / self.std, -self.clip_obs, self.clip_obs)

    def to_json(self) -> dict[str, Any]:
        """Exact (float64 repr) JSON of the statistics."""
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "clip_obs": self.clip_obs, "epsilon": self.epsilon}

    @classmethod
    def from_json(cls, data: Any, dim: int) -> ObsNormalizer:
        """Inverse of :meth:`to_json`; a ValueError unless mean and var are ``dim`` finite numbers (var >= 0),
        clip_obs > 0 and epsilon >= 0."""
        if not isinstance(data, dict) or set(data) != {"mean", "var", "clip_obs", "epsilon"}:
            raise ValueError("expected keys mean, var, clip_obs, epsilon")
        mean, var = (np.asarray(data[k], np.float64) for k in ("mean", "var"))
        if mean.shape != (dim,) or var.shape != (dim,):
            raise ValueError(f"mean/var of shapes {mean.shape}/{var.shape}, expected ({dim},)")
        c, e = data["clip_obs"], data["epsilon"]
        ok = (np.all(np.isfinite(mean)) and np.all(np.isfinite(var)) and np.all(var >= 0)
              and isinstance(c, (int, float)) and math.isfinite(c) and c > 0
              and isinstance(e, (int, float)) and math.isfinite(e) and e >= 0)
        if not ok:
            raise ValueError("non-finite or out-of-range statistics")
        return cls(mean, var, c, e)


@dataclass(frozen=True)
class DeploySpec:
    """What deployment needs besides the actor and the statistics (the ``agent`` part of agent.json)."""

    name: str
    algo: str
    residual: str | None  #: base policy name for make_policy, None = pure RL
    beta: float = field(metadata=bounded(0.0, 1.0, "-"))  #: a = clip(a_base + beta a_rl)
    include_base_action: bool  #: the RL input ends with the base's action
    observation: str  #: a key of smc_gym.policies.observation.OBSERVATIONS
    normalize: bool  #: normalization.json applies to the RL input
    train_seed: int = field(metadata=bounded(0, MAX_SEED, "-"))
    #: [N m] the training env's actuator limit (both joints' largest), so that the agent commands the torques
    #: it was trained with on an env of another limit; None: not recorded (cards written before it was)
    tau_max: float | None = field(default=None, metadata=bounded(0.0, 1e6, "N m", lo_open=True))

    def __post_init__(self) -> None:
        check_bounds(self, "agent")

    @classmethod
    def from_config(cls, cfg: Any, name: str | None = None) -> DeploySpec:
        """From an :class:`~smc_gym.rl.config.AgentConfig` (its seed is the training seed)."""
        tau_max = getattr(cfg, "tau_max", None)  # the track trained under, else the training scenario's limit
        if tau_max is None and getattr(cfg, "scenario", None):
            from ..scenarios import load_scenario

            tau_max = max(load_scenario(cfg.scenario).tau_max)
        return cls(name or cfg.name, cfg.algo, cfg.residual, float(cfg.beta),
                   bool(cfg.include_base_action and cfg.residual), cfg.observation, bool(cfg.normalize), int(cfg.seed),
                   None if tau_max is None else float(tau_max))

    @classmethod
    def from_json(cls, d: Any) -> DeploySpec:
        ok = (isinstance(d, dict) and set(cls.__dataclass_fields__) - {"tau_max"} <= set(d) <= set(cls.__dataclass_fields__)
              and (d.get("tau_max") is None or (isinstance(d["tau_max"], (int, float))
                                                and not isinstance(d["tau_max"], bool)))
              and isinstance(d["name"], str) and isinstance(d["algo"], str) and d["algo"]
              and (d["residual"] is None or (isinstance(d["residual"], str) and d["residual"]))
              and isinstance(d["beta"], (int, float)) and not isinstance(d["beta"], bool)
              and isinstance(d["include_base_action"], bool) and d["observation"] in OBSERVATIONS
              and isinstance(d["normalize"], bool) and isinstance(d["train_seed"], int)
              and not isinstance(d["train_seed"], bool))
        if not ok:
            raise ValueError(f"bad agent section {d!r:.200}")
        if d["residual"] is not None and not _is_policy_name(d["residual"]):
            raise ValueError(f"residual {d['residual']!r:.80}: expected a policy name (a controller or agent), "
                             "not a path")
        try:
            return cls(**{**d, "tau_max": None if d.get("tau_max") is None else float(d["tau_max"])})
        except (TypeError, ValueError) as exc:
            raise ValueError(str(exc)) from None

    def beta_on(self, tau_max: Any) -> float:
        """The action scale on an env of actuator limit ``tau_max`` [N m] (per joint) that commands the torques
        the agent was trained with: beta T_0 / L, T_0 = :attr:`tau_max` as trained and L the env's largest
        limit (beta itself where T_0 is not recorded). A pure agent's cap and a residual agent's authority
        [N m] stay beta T_0; the env then clips at its own limit."""
        if self.tau_max is None or tau_max is None:
            return float(self.beta)
        return float(self.beta) * float(self.tau_max) / float(np.max(np.asarray(tau_max, dtype=np.float64)))

    @property
    def input_dim(self) -> int:
        """Length of the RL input: the observation slice (+ 2 base-action values)."""
        return len(range(14)[OBSERVATIONS[self.observation]]) + (2 if self.include_base_action else 0)


def _is_policy_name(text: str) -> bool:
    """A registry name, not a path: no folder separator, no YAML suffix, not '.' or '..'."""
    return not ("/" in text or "\\" in text or os.sep in text or text in (".", "..")
                or Path(text).suffix.lower() in (".yaml", ".yml"))


def write_deploy_files(folder: str | os.PathLike, spec: DeploySpec, actor: MlpActor,
                       normalizer: ObsNormalizer | None) -> None:
    """Write agent.json, actor.safetensors and (if normalized) normalization.json into ``folder``."""
    folder = Path(folder)
    if actor.obs_dim != spec.input_dim:
        raise ValueError(f"actor input {actor.obs_dim} != RL input {spec.input_dim} of {spec}")
    card = {"format": FORMAT, "format_version": FORMAT_VERSION, "agent": asdict(spec), "actor": actor.save(folder)}
    (folder / CARD_FILE).write_text(json.dumps(card, indent=2) + "\n")
    if spec.normalize:
        if normalizer is None:
            raise ValueError("normalize=True needs the observation statistics")
        (folder / NORMALIZATION_FILE).write_text(json.dumps(normalizer.to_json(), indent=1) + "\n")
    umask = os.umask(0)
    os.umask(umask)
    for f in DEPLOY_FILES:  # safetensors writes 0600; the card gets the usual permissions
        if (folder / f).is_file():
            (folder / f).chmod(0o666 & ~umask)


def _read_json(path: Path, where: str) -> Any:
    if not path.is_file():
        raise AgentUnavailable(f"{where}: {path} is missing")
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        raise AgentUnavailable(f"{where}: {path} is not valid JSON ({str(exc).splitlines()[0][:120]})") from None


def read_deploy_files(folder: str | os.PathLike, where: str = "agent") -> tuple[DeploySpec, MlpActor, ObsNormalizer | None]:
    """(spec, actor, normalizer) of a seed folder, every file checked; AgentUnavailable (one line) otherwise."""
    folder = Path(folder)
    card = _read_json(folder / CARD_FILE, where)
    if not isinstance(card, dict) or card.get("format") != FORMAT or card.get("format_version") != FORMAT_VERSION:
        raise AgentUnavailable(f"{where}: {folder / CARD_FILE} is not a {FORMAT} v{FORMAT_VERSION} card")
    try:
        spec = DeploySpec.from_json(card.get("agent"))
        arch = card["actor"]
        if not isinstance(arch, dict) or arch.get("algo") != spec.algo:
            raise ValueError(f"actor of algo {arch.get('algo') if isinstance(arch, dict) else arch!r}, "
                             f"agent of algo {spec.algo!r}")
        if arch.get("obs_dim") != spec.input_dim or arch.get("act_dim") != 2:
            raise ValueError(f"actor of input/output {arch.get('obs_dim')}/{arch.get('act_dim')}, "
                             f"expected {spec.input_dim}/2")
    except (KeyError, TypeError, ValueError) as exc:
        raise AgentUnavailable(f"{where}: {folder / CARD_FILE}: {exc}") from None
    actor = MlpActor.load(folder, arch, where)
    normalizer = None
    if spec.normalize:
        stats = _read_json(folder / NORMALIZATION_FILE, where)
        try:
            normalizer = ObsNormalizer.from_json(stats, spec.input_dim)
        except (TypeError, ValueError) as exc:
            raise AgentUnavailable(f"{where}: {folder / NORMALIZATION_FILE}: {exc}") from None
    return spec, actor, normalizer


# --- seeds -------------------------------------------------------------------------------------------
def _seed_of(name: str) -> int | None:
    """k of a canonical seed folder name ``seed-<k>`` (:data:`_SEED_DIR`, k <= :data:`MAX_SEED`), else None."""
    m = _SEED_DIR.fullmatch(name)
    return int(m.group(1)) if m and int(m.group(1)) <= MAX_SEED else None


def agent_seeds(agent_dir: str | os.PathLike) -> list[int]:
    """Training seeds present under ``agent_dir`` (canonical folders seed-<k> holding an agent.json), sorted.
    Anything else named ``seed-*`` is not a seed: :func:`seed_folder_problems` reports it."""
    agent_dir = Path(agent_dir)
    if not agent_dir.is_dir():
        return []
    out = []
    for p in agent_dir.iterdir():
        k = _seed_of(p.name)
        if k is not None and (p / CARD_FILE).is_file():
            out.append(k)
    return sorted(out)


def seed_folder_problems(agent_dir: str | os.PathLike) -> list[str]:
    """One line per entry of ``agent_dir`` named ``seed-*`` that is not a training seed: a name that is not
    canonical (``seed-01`` beside ``seed-1`` would count seed 1 twice; ``seed-99999999999999999999`` is out
    of range) or a seed folder without its agent.json. Sorted by name; [] for a clean folder."""
    agent_dir = Path(agent_dir)
    if not agent_dir.is_dir():
        return []
    out = []
    for p in sorted(agent_dir.iterdir(), key=lambda p: p.name):
        if not p.name.startswith("seed-"):
            continue
        if _seed_of(p.name) is None:
            out.append(f"{p.name!r} is not a seed folder name (seed-<k>, k in 0..{MAX_SEED} without leading "
                       "zeros): rename or remove it")
        elif not (p / CARD_FILE).is_file():
            out.append(f"{p.name!r} holds no {CARD_FILE} (an unfinished or damaged training run): retrain or "
                       "remove it")
    return out


def default_seed(agent_dir: str | os.PathLike) -> int | None:
    """The seed in ``agent_dir/default_seed.txt`` if that seed is present, else the lowest present, else None."""
    seeds = agent_seeds(agent_dir)
    f = Path(agent_dir) / DEFAULT_SEED_FILE
    if f.is_file():
        text = f.read_text(errors="replace").strip()
        if text.isdigit() and int(text) in seeds:
            return int(text)
    return seeds[0] if seeds else None


def resolve_seed_folder(path: str | os.PathLike, seed: int | None = None, where: str = "agent") -> Path:
    """The seed folder to deploy: ``path`` itself when it holds agent.json (a seed folder), else
    ``path/seed-<seed>`` (default: :func:`default_seed`)."""
    path = Path(path)
    if (path / CARD_FILE).is_file():
        return path
    seeds = agent_seeds(path)
    if seed is None:
        if not seeds:
            problems = seed_folder_problems(path)
            hint = (f"; {path} holds an SB3 run folder: convert it with `python -m smc_gym.rl.export {path} DEST`"
                    if (path / "model.zip").is_file() else f"; {problems[0]}" if problems else "")
            raise AgentUnavailable(f"{where}: no trained agent in {path} (no seed-<k>/{CARD_FILE}); train it with "
                                   f"`python -m smc_gym.train` (see configs/agents/){hint}")
        seed = default_seed(path)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) not in seeds:
        raise ConfigError(f"{where}: seed={seed!r} not trained; available seeds: "
                          f"{', '.join(map(str, seeds)) or '(none)'}")
    return seed_dir(path, int(seed))


#: the agents being deployed in this thread, outermost first: a residual base that is one of them is a cycle
_DEPLOYING: list[str] = []


def _base_policy(residual: str, env: Any, where: str, name: str, make_base: Any = None):
    """make_base(residual, env), refusing a residual that is the agent itself or an agent deploying it.

    ``make_base`` is handed down by the registry (:func:`smc_gym.policies.make_policy` passes itself, so a
    base may be any policy); without it (``load_agent`` called directly) the base is a controller config
    (:func:`smc_gym.control.registry.make_controller_policy`)."""
    chain = [*_DEPLOYING, name]
    if residual in chain:
        loop = " -> ".join([*chain[chain.index(residual):], residual])
        raise AgentUnavailable(f"{where}: {CARD_FILE}: residual {residual!r} makes a cycle ({loop})")
    if make_base is None:
        from ..control.registry import controller_names, make_controller_policy

        if residual not in controller_names():
            raise AgentUnavailable(f"{where}: {CARD_FILE}: residual base {residual!r} is not a controller config; "
                                   "deploy the agent with smc_gym.make_policy, which builds any policy as the base")
        make_base = make_controller_policy
    _DEPLOYING.append(name)
    try:
        return make_base(residual, env)
    finally:
        _DEPLOYING.pop()


# --- policy ------------------------------------------------------------------------------------------
def _base_action(base: Any, obs: np.ndarray, state):
    """(the base policy's actions (n, 2) float32, its new state) for observations (n, 14); zeros and None for
    pure RL (no base)."""
    if base is None:
        return np.zeros((obs.shape[0], 2), np.float32), None
    a_base, state = base.predict(obs, state, None, True)
    return np.asarray(a_base, np.float32).reshape(obs.shape[0], 2), state


class AgentPolicy(BasePolicy):
    """A trained actor (plus optional base policy and normalization) as one fixed policy, with the
    predict contract of :class:`smc_gym.control.base.BasePolicy` (the state is the base policy's, e.g.
    the SMC's v_hat, or None for pure RL).

    ``config`` is a :class:`DeploySpec` (or anything with its attributes, e.g. an AgentConfig);
    ``train_seed`` is the training seed of the deployed run."""

    def __init__(self, actor: MlpActor, config: Any, base: Any = None,
                 normalizer: ObsNormalizer | None = None, name: str | None = None, train_seed: int | None = None):
        self.actor = actor
        self.config = config
        self.base = base
        self.beta = float(config.beta)
        self.include_base_action = bool(config.include_base_action and base is not None)
        self.normalizer = normalizer
        self.name = name or config.name
        if train_seed is None:
            train_seed = config.train_seed if hasattr(config, "train_seed") else config.seed
        self.train_seed = int(train_seed)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._rng = np.random.default_rng()
        if base is not None:
            self.state_shape, self.state_name = base.state_shape, base.state_name
            self.state_trace = bool(getattr(base, "state_trace", False))  # the base's state, drawn as its own

    def initial_state(self, n_envs: int = 1):
        return self.base.initial_state(n_envs) if self.base is not None else None

    def _rl_input(self, obs: np.ndarray, a_base: np.ndarray) -> np.ndarray:
        x = rl_observation(obs, a_base if self.include_base_action else None, self.config.observation)
        return self.normalizer(x) if self.normalizer is not None else x

    def _predict(self, obs: np.ndarray, state, deterministic: bool):
        """a = clip(a_base + beta a_rl) (pure RL: a_base = 0) for float64 observations (n, 14); the base
        class has already reset the rows that start an episode."""
        a_base, state = _base_action(self.base, obs, state)
        return self._act(obs, a_base, deterministic), state

    def _act(self, obs: np.ndarray, a_base: np.ndarray, deterministic: bool) -> np.ndarray:
        """a = clip(a_base + beta a_rl) for observations (n, 14) and the base's actions (n, 2)."""
        a_rl = self.actor(self._rl_input(obs, a_base), deterministic, self._rng)
        return combine(a_base, np.clip(a_rl, -1.0, 1.0), self.beta)

    def __repr__(self) -> str:
        base = f", base={self.config.residual!r}, beta={self.beta}" if self.base is not None else ""
        return f"AgentPolicy({self.name!r}, algo={self.config.algo!r}, train_seed={self.train_seed}{base})"


def load_agent(path: str | os.PathLike, env: Any, name: str | None = None, seed: int | None = None,
               make_base: Any = None, **overrides: Any) -> AgentPolicy:
    """The agent in folder ``path`` (a seed folder, or an agent folder with seed-<k>/ inside: ``seed``
    picks one, default :func:`default_seed`) as an :class:`AgentPolicy` for ``env``.

    Reads only agent.json, normalization.json and actor.safetensors. Raises AgentUnavailable (a
    PolicyUnavailable) when they are missing or unreadable, ConfigError for a seed not trained.
    ``overrides``: ``beta`` (float) only, e.g. beta=0 to run the bare base. ``make_base(name, env)``
    builds a residual agent's base (default: a controller config by name; make_policy passes itself).
    """
    where = f"agent {name or Path(path).name!r}"
    unknown = set(overrides) - {"beta"}
    if unknown:
        raise ConfigError(f"{where}: unknown override {sorted(unknown)[0]!r}; allowed: beta, seed")
    folder = resolve_seed_folder(path, seed, where)
    spec, actor, normalizer = read_deploy_files(folder, where)
    k = _seed_of(folder.name)
    if k is not None and k != spec.train_seed:
        raise AgentUnavailable(f"{where}: {folder / CARD_FILE} has train_seed {spec.train_seed}, its folder says "
                               f"{folder.name}")
    if "beta" in overrides:
        beta = overrides["beta"]
        lo, hi = field_range(DeploySpec, "beta")
        if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not lo <= beta <= hi:
            raise ConfigError(f"{where}: beta={beta!r}: allowed {lo:g} <= beta <= {hi:g}")
        spec = DeploySpec(**{**asdict(spec), "beta": float(beta)})
    base = _base_policy(spec.residual, env, where, name or spec.name, make_base) if spec.residual else None
    policy = AgentPolicy(actor, spec, base=base, normalizer=normalizer, name=name or spec.name, train_seed=spec.train_seed)
    if "beta" not in overrides:  # the torques it was trained with, whatever the env's limit
        policy.beta = spec.beta_on(_env_tau_max(env))
    return policy


def _env_tau_max(env: Any) -> Any:
    """The env's actuator limit [N m] per joint, or None for an env that does not say."""
    from ..control.env_access import env_attribute

    try:
        return env_attribute(env, "tau_max")
    except (AttributeError, IndexError):
        return None


# --- the family ----------------------------------------------------------------------------------
def agent_names() -> list[str]:
    """Names of the agent configs (configs/agents/) and of the agent folders (agents/) holding a seed folder
    (``seed-*``, even a damaged one: deploying it then says what is wrong), sorted."""
    names = set(config_names("agents"))
    if AGENTS_DIR.is_dir():
        names |= {p.name for p in AGENTS_DIR.iterdir()
                  if p.is_dir() and not p.name.startswith(".")
                  and (agent_seeds(p) or seed_folder_problems(p))}  # the latter: skipped, with why
    return sorted(names)


def make_agent(name: str, env: Any, seed: int | None = None, make_base: Any = None, **overrides: Any) -> AgentPolicy:
    """Agent ``name`` deployed for ``env``: its default training seed, or ``seed``; ``make_base`` as
    :func:`load_agent`'s."""
    return load_agent(AGENTS_DIR / name, env, name=name, seed=seed, make_base=make_base, **overrides)


#: the shipped agents' entry-point factories (pyproject.toml [project.entry-points."smc_gym.policies"])
ppo = partial(make_agent, "ppo")
sac = partial(make_agent, "sac")
residual_sac = partial(make_agent, "residual-sac")
td3 = partial(make_agent, "td3")

__all__ = ["AGENTS_DIR", "AgentPolicy", "AgentUnavailable", "DeploySpec", "ObsNormalizer", "StackedAgentPolicy",
           "agent_names", "agent_seeds",
           "default_seed", "load_agent", "make_agent", "ppo", "read_deploy_files", "residual_sac", "resolve_seed_folder",
           "sac", "seed_dir", "seed_folder_problems", "td3", "write_deploy_files"]


class StackedAgentPolicy(BasePolicy):
    """Several training seeds of one agent acting on one batch: row block j (``sizes[j]`` rows, blocks in
    order) acts with ``policies[j]`` exactly as that policy alone would on those rows; a residual agent's
    base (the same controller config for every seed: checked) acts once on all rows. What the leaderboard
    runs so that an agent's seeds share one vector env: one env step and one base call per control step."""

    def __init__(self, policies: Sequence[AgentPolicy], sizes: Sequence[int]):
        policies = list(policies)
        if not policies or len(policies) != len(sizes) or any(int(s) < 0 for s in sizes):
            raise ValueError(f"{len(policies)} policies for {len(sizes)} row blocks: expected one block each")
        if not all(isinstance(p, AgentPolicy) for p in policies):
            raise TypeError("StackedAgentPolicy stacks AgentPolicy objects only")
        if len({(p.config.residual, p.base is None) for p in policies}) != 1:
            raise ValueError("the stacked seeds have different residual bases")
        self.policies = policies
        self.bounds = np.cumsum([0, *[int(s) for s in sizes]])
        first = policies[0]
        self.base, self.name, self.train_seed, self.config = first.base, first.name, first.train_seed, first.config
        self.action_space = first.action_space
        self.state_shape, self.state_name = first.state_shape, first.state_name
        self.state_trace = first.state_trace
        self.n_rows = int(self.bounds[-1])

    def initial_state(self, n_envs: int = 1):
        return self.base.initial_state(n_envs) if self.base is not None else None

    def _predict(self, obs: np.ndarray, state, deterministic: bool):
        a_base, state = _base_action(self.base, obs, state)
        out = np.empty((obs.shape[0], 2), np.float32)
        for p, lo, hi in zip(self.policies, self.bounds[:-1], self.bounds[1:], strict=True):
            out[lo:hi] = p._act(obs[lo:hi], a_base[lo:hi], deterministic)
        return out, state

    def __repr__(self) -> str:
        return f"StackedAgentPolicy({self.name!r}, train_seeds={[p.train_seed for p in self.policies]})"
