"""rl-zoo3's log layout, both ways: a zoo run -> a run folder :mod:`smc_gym.rl.export` converts into an
agent seed folder (the leaderboard then ranks it), and an agent seed folder -> a zoo run ``rl_zoo3.enjoy``
loads.

The zoo's layout (``python -m rl_zoo3.train -f LOGS``): ``LOGS/<algo>/<env>_<n>/`` holds ``<env>.zip`` (the
final model), ``best_model.zip`` (after at least one evaluation: a run shorter than ``--eval-freq`` has none),
``evaluations.npz``, ``*.monitor.csv`` and ``<env>/`` with ``config.yml`` (the hyperparameters, as saved),
``args.yml`` (the command line) and ``vecnormalize.pkl`` (with ``normalize``).

Reading a zoo run runs no code from it: config.yml and args.yml are read by a safe YAML loader that
accepts the one Python tag rl-zoo3 writes (``collections.OrderedDict``), ``policy_kwargs`` by an AST
reader of ``dict(net_arch=[...], activation_fn=nn.Tanh, ...)`` literals, and the model and statistics as
:mod:`smc_gym.rl.export` reads them. What the agent sees and does is the env's: a run with
``smc_gym.TrainingWrapper`` (or ``smc_gym.rl.residual.ResidualWrapper``, then ``ClipReward``) keeps its
``base``, ``beta``, ``observation`` and ``include_base_action``; a run without a wrapper acts on the
env's action directly (beta = 1); ``smc_gym.rl.episodes.TrainEpisodes`` (every reset a protocol train
episode) gives ``train_split: train`` and an env_kwargs ``tau_max`` of an effort track's limit that
``track``. Any other wrapper is refused (it may change the observation).
"""
from __future__ import annotations

import ast
import math
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from .. import ENV_ID
from ..config_io import ConfigError

#: wrapper paths of a zoo config that are the project's training aids
TRAINING_WRAPPERS = ("smc_gym.TrainingWrapper", "smc_gym.rl.TrainingWrapper", "smc_gym.rl.residual.TrainingWrapper",
                     "smc_gym.rl.ResidualWrapper", "smc_gym.rl.residual.ResidualWrapper")
CLIP_REWARD = "gymnasium.wrappers.ClipReward"
#: wrapper paths of the protocol's train-split episodes (smc_gym.rl.episodes.TrainEpisodes): train_split train
TRAIN_EPISODES = ("smc_gym.rl.episodes.TrainEpisodes",)
#: torch.nn activation class names -> smc_gym.policies.actor.ACTIVATIONS keys
ACTIVATION_NAMES = {"Tanh": "tanh", "ReLU": "relu", "ELU": "elu", "LeakyReLU": "leaky_relu"}
WRAPPER_KEYS = ("base", "beta", "action_repeat", "reward_clip", "include_base_action", "observation")


class _ZooLoader(yaml.SafeLoader):
    """Safe YAML plus the ``!!python/object/apply:collections.OrderedDict`` tag of rl-zoo3's files."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict:
    (pairs,) = loader.construct_sequence(node, deep=True)
    return {k: v for k, v in pairs}


_ZooLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def _read_yaml(path: Path) -> dict:
    try:
        data = yaml.load(path.read_text(), Loader=_ZooLoader)  # a SafeLoader subclass
    except (OSError, yaml.YAMLError, ValueError, TypeError) as exc:
        raise ConfigError(f"{path}: not a readable rl-zoo3 file ({str(exc).splitlines()[0][:120]})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping")
    return data


def is_zoo_run(folder: Path, env_id: str = ENV_ID) -> bool:
    """Whether ``folder`` is a zoo run of ``env_id`` (``<env>/config.yml`` and a model zip)."""
    return (folder / env_id / "config.yml").is_file() and (
        (folder / f"{env_id}.zip").is_file() or (folder / "best_model.zip").is_file())


def policy_kwargs(text: Any, where: str) -> dict:
    """The zoo's ``policy_kwargs`` (a ``dict(...)`` expression or a mapping) as PolicyKwargs fields."""
    if text is None:
        return {}
    if isinstance(text, Mapping):
        items = dict(text)
    else:
        try:
            call = ast.parse(str(text), mode="eval").body
        except SyntaxError:
            call = None
        if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == "dict" and not call.args):
            raise ConfigError(f"{where}: policy_kwargs {str(text)[:80]!r}: expected dict(key=value, ...)")
        items = {}
        for kw in call.keywords:
            v = kw.value
            if isinstance(v, ast.Attribute) and isinstance(v.value, ast.Name) and v.value.id == "nn":
                items[kw.arg] = v.attr
            else:
                try:
                    items[kw.arg] = ast.literal_eval(v)
                except ValueError:
                    raise ConfigError(f"{where}: policy_kwargs.{kw.arg}: not a literal") from None
    out: dict[str, Any] = {}
    for key, value in items.items():
        if key == "net_arch":
            if isinstance(value, Mapping):  # dict(pi=[...], vf=[...]): the actor's layers
                value = value.get("pi")
            out["net_arch"] = list(value) if isinstance(value, (list, tuple)) else value
        elif key == "activation_fn":
            name = str(value).rsplit(".", 1)[-1]
            if name not in ACTIVATION_NAMES:
                raise ConfigError(f"{where}: policy_kwargs.activation_fn={value!r}: allowed nn."
                                  + ", nn.".join(ACTIVATION_NAMES))
            out["activation_fn"] = ACTIVATION_NAMES[name]
        elif key in ("log_std_init", "ortho_init"):
            out[key] = value
        # other keys (e.g. the critic's n_critics, use_expln) do not change the deployed actor
    return out


def _wrappers(spec: Any, where: str) -> list[tuple[str, dict]]:
    if spec is None:
        return []
    items = spec if isinstance(spec, list) else [spec]
    out = []
    for item in items:
        if isinstance(item, str):
            out.append((item, {}))
        elif isinstance(item, Mapping) and len(item) == 1:
            name, kwargs = next(iter(item.items()))
            out.append((name, dict(kwargs or {})))
        else:
            raise ConfigError(f"{where}: env_wrapper entry {item!r:.80}: expected a path or {{path: kwargs}}")
    return out


def _normalize(value: Any, where: str) -> tuple[bool, bool]:
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            raise ConfigError(f"{where}: normalize={value!r}: expected a bool or a dict literal") from None
    if isinstance(value, Mapping):
        return bool(value.get("norm_obs", True)), bool(value.get("norm_reward", True))
    return bool(value), bool(value)


def zoo_agent_config(run: Path, env_id: str = ENV_ID, seed: int | None = None) -> dict:
    """The AgentConfig mapping of zoo run ``run`` (what :func:`smc_gym.rl.config.AgentConfig.from_dict` takes)."""
    from .algorithms import ALGORITHMS
    from .config import HYPERPARAMS

    where = str(run / env_id / "config.yml")
    hp = _read_yaml(run / env_id / "config.yml")
    args = _read_yaml(run / env_id / "args.yml") if (run / env_id / "args.yml").is_file() else {}
    algo = args.get("algo") or run.parent.name
    if algo not in ALGORITHMS:
        raise ConfigError(f"{run}: algo {algo!r} (from args.yml or the folder name): allowed: {', '.join(ALGORITHMS)}")
    env_kwargs = dict(hp.get("env_kwargs") or {})
    env_kwargs.update(args.get("env_kwargs") or {})
    unknown = set(env_kwargs) - {"scenario", "horizon", "tau_max"}
    if unknown:
        raise ConfigError(f"{where}: env_kwargs {sorted(unknown)[0]!r}: only scenario, horizon and tau_max (an effort "
                          "track's limit) can be exported (other overrides change the task the agent was trained on)")
    track = _track_of(env_kwargs.get("tau_max"), where) if "tau_max" in env_kwargs else None
    wrap: dict = {"beta": 1.0, "action_repeat": 1}  # no wrapper: the env's action itself
    reward_clip, train_split = None, None
    for name, kwargs in _wrappers(hp.get("env_wrapper"), where):
        if name in TRAIN_EPISODES:
            train_split = "train"  # every reset a protocol train episode (its own seeded draws)
        elif name in TRAINING_WRAPPERS:
            bad = set(kwargs) - set(WRAPPER_KEYS)
            if bad or (kwargs.get("base") is not None and not isinstance(kwargs.get("base"), str)):
                raise ConfigError(f"{where}: {name} {kwargs!r:.100}: allowed keys {', '.join(WRAPPER_KEYS)} "
                                  "(base: a policy name or null)")
            defaults = {"beta": 0.2, "action_repeat": 20, "reward_clip": 1000.0} if "TrainingWrapper" in name else \
                {"beta": 0.05, "action_repeat": 1}
            wrap = {**defaults, **kwargs}
            reward_clip = wrap.pop("reward_clip", None)
        elif name == CLIP_REWARD:
            lo = kwargs.get("min_reward")
            reward_clip = -float(lo) if lo is not None and math.isfinite(float(lo)) and float(lo) < 0 else reward_clip
        else:
            raise ConfigError(f"{where}: env_wrapper {name!r}: cannot be exported (it may change what the agent "
                              f"sees); allowed: {', '.join((*TRAIN_EPISODES, *TRAINING_WRAPPERS))}, {CLIP_REWARD}")
    norm_obs, norm_reward = _normalize(hp.get("normalize", False), where)
    params = HYPERPARAMS[algo].__dataclass_fields__
    hyper = {k: v for k, v in hp.items() if k in params and isinstance(v, (int, float, str)) and not isinstance(v, bool)}
    repeat = int(wrap.get("action_repeat", 1))
    decisions = args.get("n_timesteps") if (args.get("n_timesteps") or 0) > 0 else hp.get("n_timesteps", 1)
    train_seed = seed if seed is not None else args.get("seed")
    if not isinstance(train_seed, int) or isinstance(train_seed, bool) or train_seed < 0:
        raise ConfigError(f"{run}: no training seed in args.yml (seed={train_seed!r}); pass --seed")
    return {
        "algo": algo, "residual": wrap.get("base"), "beta": float(wrap.get("beta", 1.0)),
        "include_base_action": bool(wrap.get("include_base_action", True)),
        "observation": wrap.get("observation", "full"), "scenario": env_kwargs.get("scenario", "case1"),
        "train_horizon": env_kwargs.get("horizon"), "action_repeat": repeat,
        "n_timesteps": max(1, int(float(decisions) * repeat)), "n_envs": int(hp.get("n_envs", 1)), "seed": train_seed,
        "normalize": norm_obs, "normalize_reward": norm_obs and norm_reward, "reward_clip": reward_clip,
        "policy": hp.get("policy", "MlpPolicy"), "policy_kwargs": policy_kwargs(hp.get("policy_kwargs"), where),
        "hyperparams": hyper, "description": f"trained with rl-zoo3 ({algo} on {env_id}), imported by smc_gym.rl.export",
        "track": track, "train_split": train_split,
    }


def _track_of(tau_max: Any, where: str) -> str:
    """The effort track (configs/tracks.yaml) whose limit is ``tau_max`` [N m] on both joints."""
    from ..tracks import load_tracks

    try:
        lim = [float(x) for x in (tau_max if isinstance(tau_max, (list, tuple)) else [tau_max, tau_max])]
    except (TypeError, ValueError):
        lim = []
    tracks = load_tracks()
    match = [t.name for t in tracks if len(lim) == 2 and lim == [t.tau_max, t.tau_max]]
    if not match:
        raise ConfigError(f"{where}: env_kwargs tau_max={tau_max!r}: an agent exports only under an effort track's "
                          f"limit on both joints; allowed: {', '.join(f'[{t.tau_max:g}, {t.tau_max:g}]' for t in tracks)}")
    return match[0]


def stage_zoo_run(run: Path, stage: Path, env_id: str = ENV_ID, seed: int | None = None, best: bool = False) -> None:
    """Write zoo run ``run`` into the empty folder ``stage`` in the run-folder layout of
    :mod:`smc_gym.rl.export` (config.yaml, model.zip, vecnormalize.pkl, seed.txt)."""
    from .config import AgentConfig

    cfg = AgentConfig.from_dict(zoo_agent_config(run, env_id, seed), str(run / env_id / "config.yml"))
    model = run / ("best_model.zip" if best else f"{env_id}.zip")
    if not model.is_file():
        hint = (" (rl-zoo3 writes it after its first evaluation: the run was shorter than --eval-freq; "
                "export the final model without --best)") if best else ""
        raise ConfigError(f"{model}: not found{hint}")
    shutil.copy2(model, stage / "model.zip")
    if cfg.normalize:
        stats = run / env_id / "vecnormalize.pkl"
        if not stats.is_file():
            raise ConfigError(f"{stats}: not found (the run normalized observations)")
        shutil.copy2(stats, stage / "vecnormalize.pkl")
    (stage / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))


def write_zoo_run(seed_folder: Path, logs: Path, env_id: str = ENV_ID) -> Path:
    """Agent seed folder ``seed_folder`` -> ``logs/<algo>/<env>_<n>/`` (n the next free run id) for
    ``rl_zoo3.enjoy``: ``<env>.zip`` (the SB3 model), ``<env>/config.yml`` (the deployed agent's env:
    ``smc_gym.TrainingWrapper`` with its base, beta, observation, acting every control period, no reward
    clip; normalize without rewards) and ``<env>/vecnormalize.pkl``. Returns the run folder."""
    from .config import load_agent_config

    for f in ("model.zip", "config.yaml"):
        if not (seed_folder / f).is_file():
            raise ConfigError(f"{seed_folder}: no {f} (an agent seed folder keeps model.zip and config.yaml for rl-zoo3)")
    cfg = load_agent_config(seed_folder / "config.yaml")
    if cfg.normalize and not (seed_folder / "vecnormalize.pkl").is_file():
        raise ConfigError(f"{seed_folder}: no vecnormalize.pkl (the agent normalizes its observations)")
    root = logs / cfg.algo
    n = 1 + max([int(p.name.rsplit("_", 1)[1]) for p in root.glob(f"{env_id}_*")
                 if p.name.rsplit("_", 1)[1].isdigit()] or [0])
    run = root / f"{env_id}_{n}"
    (run / env_id).mkdir(parents=True)
    shutil.copy2(seed_folder / "model.zip", run / f"{env_id}.zip")
    if cfg.normalize:
        shutil.copy2(seed_folder / "vecnormalize.pkl", run / env_id / "vecnormalize.pkl")
    wrapper = {"base": cfg.residual, "beta": cfg.beta, "action_repeat": 1, "reward_clip": None,
               "include_base_action": cfg.include_base_action, "observation": cfg.observation}
    kw = cfg.policy_kwargs
    act = {v: k for k, v in ACTIVATION_NAMES.items()}[kw.activation_fn]
    pk = f"dict(net_arch={list(kw.net_arch)}, activation_fn=nn.{act}"
    pk += "" if kw.log_std_init is None else f", log_std_init={kw.log_std_init!r}"
    env_kwargs = {"scenario": cfg.scenario}
    if cfg.tau_max is not None:  # trained under an effort track: its limit, so that beta acts as trained
        env_kwargs["tau_max"] = [cfg.tau_max, cfg.tau_max]
    hp = {"env_kwargs": env_kwargs, "env_wrapper": [{"smc_gym.TrainingWrapper": wrapper}],
          "normalize": repr({"norm_obs": bool(cfg.normalize), "norm_reward": False}) if cfg.normalize else False,
          "n_envs": 1, "policy": cfg.policy, "policy_kwargs": pk + ")"}
    (run / env_id / "config.yml").write_text(yaml.safe_dump(hp, sort_keys=True))
    return run


__all__ = ["is_zoo_run", "policy_kwargs", "stage_zoo_run", "write_zoo_run", "zoo_agent_config"]
