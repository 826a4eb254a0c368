r"""Effort tracks: one actuator limit applied to every policy, and budgets on its torque, declared in one place.

``configs/tracks.yaml`` declares the tracks (docs/tracks.md says why these). A :class:`Track` is

* an actuator limit ``tau_max`` [N m] on both joints, the same for every policy, controllers and agents
  alike: the env clips at it (every ranked scenario is run with ``tau_max = [limit, limit]``), and
  :func:`deploy` sets a trained agent's action scale to it;
* budgets (:class:`Budgets`) on the peak torque [N m], the torque's chattering rate [N m/s] and its energy
  [N^2 m^2 s] (the registry's ``max_torque_Nm``, ``chattering_rate_Nm_s``, ``control_effort_N2m2s``),
  each per run and joint, checked on **every** scenario the track ranks (``scenarios``: noise and
  randomized plants included). An entry over a budget (or the limit) in any run of a scenario is shown
  with its figure, flagged and not ranked there (:func:`over_budget`).

Deploying an agent under a track (:func:`deploy`), in the env's normalized action a = tau / tau_max:

=========  ==========================================  ===============================================
agent      action                                      under a track of limit L (env tau_max = L)
=========  ==========================================  ===============================================
pure RL    a = clip(beta a_rl)                         beta = 1: beta tau_max = L, the agent's cap is L
residual   a = clip(a_base + beta a_rl)                beta = beta_0 T_0 / L (at most 1): the residual's
                                                       authority beta tau_max [N m] as trained; cap L
=========  ==========================================  ===============================================

An agent trained with another cap (:func:`trained_cap`: beta_0 T_0 for pure RL, T_0 for a residual
agent, with T_0 the tau_max of its training scenario) meets torques it never produced in training: under a
higher limit a pure agent's torques are scaled by L / (beta_0 T_0). Its figures stand, flagged "trained at
cap X N m" beside them (:func:`cap_note`); only agents trained at the track's limit are deployed as trained.
"""
from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config_io import CONFIG_DIR, ConfigError, bounded, from_mapping, load_yaml

__all__ = ["BUDGET_COLUMNS", "TRACKS_FILE", "Budgets", "Track", "cap_note", "deploy", "load_tracks", "over_budget",
           "track_names", "trained_cap"]

#: metric columns a track budgets (smc_gym.metrics.METRICS), in the order of :class:`Budgets`
BUDGET_COLUMNS = ("max_torque_Nm", "chattering_rate_Nm_s", "control_effort_N2m2s")
TRACKS_FILE = "tracks.yaml"  #: under configs/
#: relative slack of a budget check: values are compared as results.csv writes them (8 significant digits)
RTOL = 1e-7


@dataclass(frozen=True)
class Budgets:
    """Per run and joint, on every ranked scenario: an entry over one of them is flagged, not ranked."""

    max_torque_Nm: float = field(metadata=bounded(0, 1e6, "N m", lo_open=True))  #: [N m] peak |tau|
    chattering_rate_Nm_s: float = field(metadata=bounded(0, 1e9, "N m/s", lo_open=True))  #: [N m/s] TV per second
    control_effort_N2m2s: float = field(metadata=bounded(0, 1e12, "N^2 m^2 s", lo_open=True))  #: [N^2 m^2 s]

    def values(self) -> dict[str, float]:
        """{metric column: budget}."""
        return {c: float(getattr(self, c)) for c in BUDGET_COLUMNS}


@dataclass(frozen=True)
class Track:
    """One effort track: the actuator limit every policy runs under, its budgets, the scenarios it ranks."""

    name: str
    description: str
    tau_max: float = field(metadata=bounded(1e-6, 1e6, "N m"))  #: [N m] actuator limit, both joints
    budgets: Budgets = field(default=None)  # type: ignore[assignment]
    scenarios: tuple[str, ...] = ()  #: the scenarios it ranks (names under configs/scenarios/)

    def __post_init__(self):
        where = f"{TRACKS_FILE}: track {self.name!r}"
        if not self.name or any(c in self.name for c in " /\\,|`"):
            raise ConfigError(f"{TRACKS_FILE}: track name {self.name!r}: expected a non-empty name without spaces, "
                              "slashes, commas, | or backticks")
        if self.budgets is None:
            raise ConfigError(f"{where}: budgets: missing; allowed keys: {', '.join(BUDGET_COLUMNS)}")
        if self.budgets.max_torque_Nm > self.tau_max:
            raise ConfigError(f"{where}: budgets.max_torque_Nm = {self.budgets.max_torque_Nm:g} N m is above the "
                              f"track's limit tau_max = {self.tau_max:g} N m; allowed: <= tau_max")
        if not self.scenarios or len(set(self.scenarios)) != len(self.scenarios):
            raise ConfigError(f"{where}: scenarios: expected a non-empty list of distinct scenario names")

    def limits(self) -> dict[str, float]:
        """{metric column: the value no ranked run may exceed}: the budgets, and the peak at most tau_max."""
        out = self.budgets.values()
        out["max_torque_Nm"] = min(out["max_torque_Nm"], float(self.tau_max))
        return out


@dataclass(frozen=True)
class _TracksFile:
    tracks: tuple[Track, ...]


def load_tracks(path: str | os.PathLike | None = None) -> tuple[Track, ...]:
    """The tracks of ``path`` (default: configs/tracks.yaml), in file order; ConfigError (one line naming the
    file and the field) for a bad file, a name given twice or a scenario that does not exist."""
    from .scenarios import scenario_names

    path = Path(path) if path is not None else CONFIG_DIR / TRACKS_FILE
    if not path.is_file():
        raise ConfigError(f"tracks file {path.name!r} does not exist")
    tracks = from_mapping(_TracksFile, load_yaml(path), path.name).tracks
    names = [t.name for t in tracks]
    if not tracks or len(set(names)) != len(names):
        raise ConfigError(f"{path.name}: tracks: expected a non-empty list of distinct track names, got {names}")
    known = scenario_names()
    for t in tracks:
        for sc in t.scenarios:
            if sc not in known:
                raise ConfigError(f"{path.name}: track {t.name!r}: unknown scenario {sc!r}; known: {', '.join(known)}")
    return tracks


def track_names(path: str | os.PathLike | None = None) -> list[str]:
    """The names of :func:`load_tracks`, in file order."""
    return [t.name for t in load_tracks(path)]


# --- deployment ----------------------------------------------------------------------------------------
def _is_agent(policy: Any) -> bool:
    return getattr(policy, "actor", None) is not None and hasattr(policy, "beta") and hasattr(policy, "config")


def _seed_folder(name: str, train_seed: int | None) -> Path | None:
    """The folder of agent ``name`` (a path, or AGENTS_DIR/<name>) for ``train_seed``; None if absent."""
    from .policies import agents as _deploy

    folder = Path(name) if Path(name).is_dir() else Path(_deploy.AGENTS_DIR) / str(name)
    if (folder / "agent.json").is_file():
        return folder
    if train_seed is None:
        return None
    seed = _deploy.seed_dir(folder, int(train_seed))
    return seed if seed.is_dir() else None


def trained_cap(name: str, train_seed: int | None) -> tuple[float | None, float | None, bool]:
    """(cap [N m], training tau_max T_0 [N m], residual) of agent ``name``'s training seed as trained: its seed
    folder's config.yaml names the training scenario (T_0 = its largest tau_max) or the track trained under
    (T_0 = the track's limit) and agent.json the beta_0;
    cap = beta_0 T_0 for pure RL, T_0 for a residual agent. (None, None, False) where a file is missing (not
    an agent, or one deployed without its training config)."""
    import json

    from .scenarios import load_scenario

    folder = _seed_folder(name, train_seed)
    if folder is None or not (folder / "config.yaml").is_file() or not (folder / "agent.json").is_file():
        return None, None, False
    try:
        card = json.loads((folder / "agent.json").read_text(encoding="utf-8"))["agent"]
        trained = load_yaml(folder / "config.yaml")
        track = trained.get("track")  # trained under a track (smc_gym.rl.config): the env ran at its limit
        t0 = (float(next(t.tau_max for t in load_tracks() if t.name == track)) if track
              else float(max(load_scenario(trained["scenario"]).tau_max)))
        beta0, residual = float(card["beta"]), card["residual"] is not None
    except (OSError, ValueError, KeyError, TypeError, StopIteration, ConfigError):
        return None, None, False
    return (t0 if residual else beta0 * t0), t0, residual


def deploy(policy: Any, limit: float, name: str | None = None) -> Any:
    """``policy`` as it runs under a track of actuator limit ``limit`` [N m] (its env built with tau_max =
    limit): a controller unchanged (it reads the env's tau_max and its torque is clipped there); a trained
    agent a copy with its action scale set as the module docstring's table says. ``name``: the agent's name
    or folder, for its training config (default: ``policy.name``)."""
    if not _is_agent(policy):
        return policy
    if not (math.isfinite(limit) and limit > 0):
        raise ValueError(f"limit={limit!r}: expected a finite torque > 0 N m")
    out = copy.copy(policy)
    if getattr(policy, "base", None) is None:
        out.beta = 1.0  # beta tau_max = limit
        return out
    _, t0, _ = trained_cap(name or policy.name, getattr(policy, "train_seed", None))
    if t0 is not None:
        beta0 = float(getattr(getattr(policy, "config", None), "beta", policy.beta))  # the card's, not the env-scaled
        out.beta = min(1.0, beta0 * t0 / float(limit))  # the residual's authority [N m] as trained
    return out


def cap_note(track: Track, name: str, train_seed: int | None) -> str:
    """'trained at cap X N m' for an agent trained with a cap other than the track's limit, else ''."""
    cap, _, _ = trained_cap(name, train_seed)
    if cap is None or math.isclose(cap, track.tau_max, rel_tol=1e-9):
        return ""
    return f"trained at cap {cap:g} N m"


# --- budgets -------------------------------------------------------------------------------------------
def over_budget(track: Track, values: dict[str, float]) -> list[tuple[str, float, float]]:
    """[(column, value, budget)] of the budgets (and the limit) that ``values`` ({column: the worst run's and
    joint's value}) exceed; a non-finite value exceeds every budget."""
    out = []
    for col, limit in track.limits().items():
        v = float(values[col])
        if not math.isfinite(v) or v > limit * (1 + RTOL):
            out.append((col, v, limit))
    return out
