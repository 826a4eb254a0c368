"""The Table 1 search's scoring: a setting's 16 measured numbers against the paper's Table 1 under a
reading of its unit (``degrees`` or ``radians``), its score the worst of 28 relative deviations, and the
ranking. The CLI is :mod:`smc_gym.paper.fit` (its docstring: the search, the readings, the measured result).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config_io import ConfigError
from . import zhang2022
from .claims import table1_deviations

#: the paper's controllers, by policy name, in Table 1's order (controller 1 = proposed first)
CONTROLLERS = tuple(zhang2022.CONTROLLERS)
METRIC_NAMES = ("rmse", "aae")
#: [deg per table unit] how each reading converts the paper's numbers to degrees
READINGS = {"degrees": 1.0, "radians": 180.0 / math.pi}


def paper_table1() -> dict[str, tuple[tuple[float, float], tuple[float, float]]]:
    """The paper's Table 1, {controller: ((RMSE j1, j2), (AAE j1, j2))} in its own unit ("Degree")."""
    return zhang2022.TABLE1


@dataclass(frozen=True)
class Score:
    """Relative deviations of one or more settings from the paper under one reading; leading axes
    are the settings'. ``value_dev`` (..., 4, 2, 2) [controller, metric, joint]; ``ratio_dev`` (..., 3,
    2, 2) for controllers 2-4 over proposed; inf where a measured number is not finite."""

    reading: str
    value_dev: np.ndarray
    ratio_dev: np.ndarray

    @property
    def worst_value(self) -> np.ndarray:
        """Worst relative deviation over the 16 numbers."""
        return self.value_dev.reshape(*self.value_dev.shape[:-3], 16).max(axis=-1)

    @property
    def worst_ratio(self) -> np.ndarray:
        """Worst relative deviation over the 12 ratios controller k / proposed."""
        return self.ratio_dev.reshape(*self.ratio_dev.shape[:-3], 12).max(axis=-1)

    @property
    def worst(self) -> np.ndarray:
        """The score: the worst of the 28 deviations (lower is better)."""
        return np.maximum(self.worst_value, self.worst_ratio)


def _table(t: Any, name: str) -> np.ndarray:
    """A Table-1-like mapping {controller: ((rmse1, rmse2), (aae1, aae2))} or an array (..., 4, 2, 2)
    as a float array (..., 4, 2, 2) in :data:`CONTROLLERS` order."""
    if isinstance(t, Mapping):
        missing = [c for c in CONTROLLERS if c not in t]
        if missing:
            raise ConfigError(f"{name}: missing controller {missing[0]!r}; need {', '.join(CONTROLLERS)}")
        t = [t[c] for c in CONTROLLERS]
    a = np.asarray(t, dtype=np.float64)
    if a.ndim < 3 or a.shape[-3:] != (4, 2, 2):
        raise ConfigError(f"{name}: shape {a.shape}: expected (..., 4, 2, 2) [controller, RMSE/AAE, joint]")
    return a


def score(measured: Any, paper: Any, reading: str) -> Score:
    """Deviations of ``measured`` (deg; a Table-1 mapping or an array (..., 4, 2, 2)) from ``paper``
    (Table 1 in its own unit, one table) read as ``reading`` (a key of :data:`READINGS`)."""
    if reading not in READINGS:
        raise ConfigError(f"reading={reading!r}: allowed: {', '.join(READINGS)}")
    m = _table(measured, "measured")
    p = _table(paper, "paper")
    if p.shape != (4, 2, 2) or not np.all(p > 0):
        raise ConfigError(f"paper: expected one table of positive numbers (4, 2, 2), got shape {p.shape}")
    value_dev, ratio_dev = table1_deviations(m, p * READINGS[reading])  # the paper check's scoring
    ok = np.all(np.isfinite(m) & (m > 0), axis=(-3, -2, -1))[..., None, None, None]
    return Score(reading, np.where(ok, value_dev, np.inf), np.where(ok, ratio_dev, np.inf))


def rank_order(s: Score) -> np.ndarray:
    """Indices of the settings (1-D), best first: by the worst deviation, then the worst over the 16
    numbers; ties keep the grid order."""
    if s.worst.ndim != 1:
        raise ConfigError(f"rank_order: expected one axis of settings, got shape {s.worst.shape}")
    return np.lexsort((np.arange(s.worst.size), s.worst_value, s.worst))
