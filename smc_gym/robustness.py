r"""Robustness curves and Monte Carlo: how each policy degrades as the plant leaves its design point.

Usage::

    python -m smc_gym.robustness                       # the default study -> leaderboard/robustness/
    python -m smc_gym.robustness --scenario case1 --controllers proposed,pid \
        --param arm_scale --values 0.5,1,2 --seeds 3 --out DIR
    python -m smc_gym.robustness --scenario randomized --monte-carlo 1000 --out DIR

Parameters (:data:`PARAMS`; each value changes the plant or the episode, never the policy and never the
controllers' nominal model):

==================  ==================================================================  ======================
param               what the value v does to the scenario                               reset option of a row
==================  ==================================================================  ======================
arm_scale           plant p1..p5 = v x the scenario's plant (masses and inertias         ``p`` (N, 5)
                    together; nominal unchanged)
disturbance_scale   tau_d bias and amplitude x v (the paper's disturbance: v = 1)       ``disturbance_scale``
noise_scale         measurement noise sigma_q, sigma_dq x v; a noiseless scenario       ``noise_scale``
                    takes case2's sigmas (1e-3 rad, 1e-2 rad/s) as its unit
delay_steps         actuator delay of v control periods (v = 10: 10 ms at dt = 1 ms)    ``delay_steps``
friction_scale      joint friction = v x :data:`REFERENCE_FRICTION` (viscous and         ``friction_scale``
                    Coulomb), or v x the scenario's own friction when it has one
==================  ==================================================================  ======================

How it runs: for each (parameter, policy) the runs are one batch of the native vector env, rows = values
x seeds, each row's value through its reset option (``smc_gym.envs.episode``; the batch's scenario is
the given one, with the unit noise or friction switched on where it has none: a scale of 0 switches it
off again, exactly). Each value is also applied as the scenario override it stands for (``Param.overrides``),
which checks it and says whether the value's scenario is stochastic; rows equal those scenarios' runs
(tested). The batch runs through :func:`smc_gym.closed_loop.closed_loop` (every metric of
:data:`smc_gym.metrics.METRICS` streamed, memory O(rows); a terminated run reduced over its own steps). A deterministic
value (no noise, no random disturbance, no randomization) runs one seed whatever ``--seeds`` says: more
would repeat it. ``--monte-carlo N`` runs N rows of the scenario's ``randomize:`` section (row i seeded
BASE + i), one batch per policy.

Outputs in DIR: ``robustness.csv`` (long format: one row per controller, param, value, seed or sample,
joint; a column per registered metric, :func:`csv_columns`), ``robustness.md`` (per parameter and
policy: nominal RMSE, worst case, median, fraction of runs within 1 deg) and
``figures/robustness_<param>.png`` (mean-joint RMSE against the value, median per policy with the
min-max band over seeds), ``figures/monte_carlo_ecdf.png``. Text outputs are
byte-identical across runs of the same command; ``terminated`` is 0/1 as in the evaluator's results.csv;
names a spreadsheet would run as formulas are neutralized, Markdown is escaped. At the end one summary
line per parameter goes to stdout (the policies by median RMSE; not with ``--quiet``).

Bad input: exit 2, one line, DIR untouched; checked before any work: an empty ``--controllers``, a batch
of more than :data:`MAX_ROWS` runs (values x seeds, or Monte Carlo samples), a study whose estimated
memory exceeds the limit (``SMC_GYM_MEMORY_LIMIT``, :func:`smc_gym.leaderboard.budget.check_bytes`). A
policy that raises, or returns an action the env refuses, ends the run the same way, naming it.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Callable, Sequence

import numpy as np

from .config_io import ConfigError
from .cli import Parser, add_jobs, add_out, add_quiet, add_seeds
from .parallel import add_backend_arguments
from .scenarios import Scenario, load_scenario

__all__ = ["MAX_ROWS", "PARAMS", "Param", "PolicyFailed", "csv_columns", "main", "run_monte_carlo", "run_param",
           "seeds_per_value"]

DEFAULT_OUT = "leaderboard/robustness"
DEFAULT_SCENARIO = "case1"
DEFAULT_MC_SCENARIO = "randomized"
DEFAULT_MC_SAMPLES = 1000
DEFAULT_SEEDS = 5
MAX_ROWS = 100_000  #: runs of one batch (values x seeds, or Monte Carlo samples): 3.5 GB measured at this size
WITHIN_DEG = 1.0  #: [deg] a run "within 1 deg" has a mean-joint RMSE at most this
NOISE_UNIT = {"sigma_q": (1e-3, 1e-3), "sigma_dq": (1e-2, 1e-2)}  #: case2's sigmas [rad], [rad/s]
#: unit friction for friction_scale: viscous [N m s/rad] and Coulomb [N m] per joint
REFERENCE_FRICTION = {"viscous": (1.0, 1.0), "coulomb": (1.0, 1.0)}
#: robustness.csv's columns before and after the metrics (every metric of smc_gym.metrics.METRICS, read at call time)
KEY_COLUMNS = ("controller", "param", "value", "seed", "joint")
TAIL_COLUMNS = ("terminated",)


def csv_columns() -> tuple[str, ...]:
    """robustness.csv's columns: the keys, every registered metric (:data:`smc_gym.metrics.METRICS`), terminated."""
    from . import metrics

    return (*KEY_COLUMNS, *[m.column for m in metrics.METRICS], *TAIL_COLUMNS)


def _scale_pair(pair: Sequence[float], v: float) -> list[float]:
    return [float(x) * v for x in pair]


def _disturbance(sc: Scenario, v: float) -> dict:
    if sc.disturbance.kind not in ("paper", "random"):
        raise ConfigError(f"disturbance_scale: scenario {sc.name!r} has disturbance kind "
                          f"{sc.disturbance.kind!r}; allowed: paper, random")
    return {"disturbance": {"bias": _scale_pair(sc.disturbance.bias, v),
                            "amplitude": _scale_pair(sc.disturbance.amplitude, v)}}


def _noise(sc: Scenario, v: float) -> dict:
    base = {k: getattr(sc.noise, k) for k in NOISE_UNIT} if sc.noise.enabled else NOISE_UNIT
    return {"noise": {k: _scale_pair(p, v) for k, p in base.items()}}


def _delay(sc: Scenario, v: float) -> dict:
    return {"delay_steps": int(v)}


def _friction(sc: Scenario, v: float) -> dict:
    base = {k: getattr(sc.friction, k) for k in REFERENCE_FRICTION} if sc.friction.enabled else REFERENCE_FRICTION
    return {"friction": {k: _scale_pair(p, v) for k, p in base.items()}}


def _with_noise(sc: Scenario) -> dict:
    return {} if sc.noise.enabled else {"noise": dict(NOISE_UNIT)}


def _with_friction(sc: Scenario) -> dict:
    return {} if sc.friction.enabled else {"friction": dict(REFERENCE_FRICTION)}


@dataclass(frozen=True)
class Param:
    """A robustness parameter: its values' unit, the nominal value, the default grid, the reset option
    that gives a row its value, and the scenario override the value stands for."""

    name: str
    unit: str
    nominal: float
    values: tuple[float, ...]
    lower: float  #: smallest allowed value
    upper: float  #: largest allowed value
    option: str  #: the reset option of a row (smc_gym.envs.episode); "p": v x the scenario's plant
    #: scenario overrides for value v (the value's meaning, its checks; None: the scenario as it is)
    overrides: Callable[[Scenario, float], dict] | None = None
    #: overrides of the batch's scenario: the effect switched on at scale 1 where the scenario lacks it
    unit_overrides: Callable[[Scenario], dict] | None = None
    integer: bool = False

    def batch_scenario(self, sc: Scenario) -> Scenario:
        """The scenario of the batch whose rows take their value through :attr:`option`."""
        return sc if self.unit_overrides is None else sc.with_overrides(**self.unit_overrides(sc))

    def options(self, sc: Scenario, value_of_row: np.ndarray) -> dict[str, np.ndarray]:
        """The reset options giving row i the value ``value_of_row[i]`` on :meth:`batch_scenario`."""
        if self.option == "p":
            return {"p": value_of_row[:, None] * sc.plant().params.as_array()}
        return {self.option: value_of_row.astype(np.int64) if self.integer else value_of_row}


PARAMS: dict[str, Param] = {p.name: p for p in (
    Param("arm_scale", "x plant p", 1.0, (0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0), 0.05, 20.0, "p"),
    Param("disturbance_scale", "x tau_d", 1.0, (0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0), 0.0, 1e3,
          "disturbance_scale", _disturbance),
    Param("noise_scale", "x sigma", 0.0, (0.0, 1.0, 3.0, 10.0, 30.0), 0.0, 1e3, "noise_scale", _noise, _with_noise),
    Param("delay_steps", "control periods", 0.0, (0, 1, 2, 3, 5, 7, 10), 0, 1000, "delay_steps", _delay,
          integer=True),
    Param("friction_scale", "x reference friction", 0.0, (0.0, 0.5, 1.0, 2.0, 5.0, 10.0), 0.0, 1e3,
          "friction_scale", _friction, _with_friction),
)}


class PolicyFailed(ConfigError):
    """A policy raised while it ran, or returned an action the env refuses: one line naming it, exit 2."""


# --- running ----------------------------------------------------------------------------------------
def _stochastic(sc: Scenario) -> bool:
    """Whether seeds change the episode (noise, a random disturbance or a randomize section)."""
    return bool(sc.noise.enabled or sc.disturbance.kind == "random" or sc.randomize.enabled)


def _batch(sc: Scenario, policy_name: str, seeds: np.ndarray, options: dict | None) -> dict[str, np.ndarray]:
    """One batch: rows seeded ``seeds``, reset with ``options`` (per-row values, or None)."""
    from .closed_loop import closed_loop
    from .envs import make_env
    from .policies import make_policy

    venv = make_env(sc, len(seeds))
    try:
        res = closed_loop(venv, make_policy(policy_name, venv), seeds=seeds, options=options)
    except ConfigError:
        raise
    except Exception as exc:  # the policy raised, or returned an action the env refuses (shape, type)
        raise PolicyFailed(f"policy {policy_name!r} on {sc.name}: {type(exc).__name__}: "
                           f"{' '.join(str(exc).split())[:300]}") from None
    finally:
        venv.close()
    return {**res.metrics, "terminated": np.repeat(res.terminated[:, None], 2, axis=1)}


def seeds_per_value(sc: Scenario, param: Param, values: Sequence[float], n_seeds: int) -> list[int]:
    """Runs of each value: ``n_seeds`` where the value's scenario is stochastic, else 1 (more would repeat
    it); building each value's scenario checks the value."""
    counts = []
    for v in values:
        scenario = sc if param.overrides is None else sc.with_overrides(**param.overrides(sc, v))
        counts.append(n_seeds if _stochastic(scenario) else 1)
    return counts


def run_param(sc: Scenario, policy: str, param: Param, values: Sequence[float], n_seeds: int,
              seed_base: int = 0) -> list[dict[str, Any]]:
    """Long-format rows (one per value, seed, joint) of ``policy`` on ``sc`` with ``param`` at ``values``:
    one batch, rows = values x seeds, each row's value through ``param.option``."""
    counts = seeds_per_value(sc, param, values, n_seeds)
    value_of_row = np.repeat(np.asarray(values, dtype=np.float64), counts)
    seeds = np.concatenate([seed_base + np.arange(k) for k in counts])
    batch_sc = param.batch_scenario(sc)
    out = _batch(batch_sc, policy, seeds, param.options(batch_sc, value_of_row))
    return [{"controller": policy, "param": param.name, "value": float(v), "seed": int(s), "joint": j + 1,
             **{m: out[m][i, j] for m in out}}
            for i, (v, s) in enumerate(zip(value_of_row, seeds, strict=True)) for j in range(2)]


def run_monte_carlo(sc: Scenario, policy: str, n: int, seed_base: int = 0) -> list[dict[str, Any]]:
    """Long-format rows of ``n`` samples of the scenario's ``randomize:`` section (one batch)."""
    if not sc.randomize.enabled:
        raise ConfigError(f"--monte-carlo: scenario {sc.name!r} has no randomize: section")
    seeds = seed_base + np.arange(n)
    out = _batch(sc, policy, seeds, None)
    return [{"controller": policy, "param": "monte_carlo", "value": math.nan, "seed": int(s), "joint": j + 1,
             **{m: out[m][i, j] for m in out}} for i, s in enumerate(seeds) for j in range(2)]


# --- reports ----------------------------------------------------------------------------------------
def _cell(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"  # as results.csv's terminated
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else f"{float(v):.8g}"
    return str(v)


def robustness_csv(rows: Sequence[dict[str, Any]]) -> str:
    """The long table; booleans 0/1 (as in results.csv), a name a spreadsheet would run as a formula
    neutralized (:func:`smc_gym.leaderboard.report.csv_cell`)."""
    from .leaderboard.report import csv_text

    columns = csv_columns()
    return csv_text(columns, [[_cell(r[c]) for c in columns] for r in rows])


def _runs(rows: Sequence[dict[str, Any]]):
    """{(controller, param): {(value, seed): (mean-joint RMSE [deg], terminated)}}."""
    runs: dict[tuple[str, str], dict[tuple[float, int], list]] = {}
    for r in rows:
        key = (r["value"] if not math.isnan(r["value"]) else -1.0, r["seed"])
        run = runs.setdefault((r["controller"], r["param"]), {}).setdefault(key, [0.0, False])
        run[0] += r["rmse_deg"] / 2
        run[1] = run[1] or bool(r["terminated"])
    return runs


def _fmt(x: float) -> str:
    return "inf" if not math.isfinite(x) else f"{x:.3f}"


def _code(name: str) -> str:
    """A name in Markdown prose: as code where it is a plain word, else escaped text (no raw HTML)."""
    from .leaderboard.report import md_escape

    return f"`{name}`" if re.fullmatch(r"[\w.+-]+", name) else md_escape(name)


def _seeds_lines(controllers: Sequence[str]) -> list[str]:
    """How many training seeds each trained agent among ``controllers`` ran here: the one make_policy deploys
    (agents/<name>/default_seed.txt) of the seeds it has; [] when no trained agent ran."""
    from .policies import agents as deploy

    parts = []
    for c in controllers:
        folder = Path(c) if Path(c).is_dir() else Path(deploy.AGENTS_DIR) / c
        seeds = deploy.agent_seeds(folder)
        if seeds:
            parts.append(f"{_code(c)} seed {deploy.default_seed(folder)} of {len(seeds)} ({', '.join(map(str, seeds))})")
    if not parts:
        return []
    return [f"Trained agents: 1 training seed each, the one `make_policy` deploys ({'; '.join(parts)}); their "
            "medians and bands are over the scenario's seeds, not over training seeds, so they do not show the "
            "spread between training seeds (the leaderboard runs every training seed).", ""]


def robustness_md(rows: Sequence[dict[str, Any]], command: str, scenario: str, mc_scenario: str | None) -> str:
    from .leaderboard.report import md_escape

    runs = _runs(rows)
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    params = list(dict.fromkeys(r["param"] for r in rows))
    lines = ["# Robustness", "", f"Generated by `{command.replace('`', '')}`. Mean-joint RMSE (Eq. 58) per run, "
             f"degrees, whole episode; a terminated run counts as inf. Scenario {_code(scenario)}"
             + (f"; Monte Carlo over {_code(mc_scenario)}'s randomize section." if mc_scenario else "."), ""]
    lines += _seeds_lines(controllers)
    for param in params:
        spec = PARAMS.get(param)
        title = f"`{param}` ({spec.unit}, nominal {spec.nominal:g})" if spec else "Monte Carlo"
        lines += [f"## {title}", "", "| controller | nominal | median | worst | within 1 deg |",
                  "| --- | ---: | ---: | ---: | ---: |"]
        for c in controllers:
            r = runs.get((c, param))
            if not r:
                continue
            vals = np.array([np.inf if term else x for x, term in r.values()])
            nominal = [np.inf if t else x for (v, _), (x, t) in r.items() if spec and v == spec.nominal]
            lines.append(f"| {md_escape(c)} | {_fmt(float(np.median(nominal))) if nominal else '-'} | "
                         f"{_fmt(float(np.median(vals)))} | {_fmt(float(vals.max()))} | "
                         f"{np.mean(vals <= WITHIN_DEG):.0%} |")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def summary_lines(rows: Sequence[dict[str, Any]]) -> list[str]:
    """One line per parameter (and the Monte Carlo): the policies by median mean-joint RMSE over its runs,
    best first, and the share of runs within :data:`WITHIN_DEG` (a terminated run counts as inf)."""
    runs = _runs(rows)
    lines = []
    for param in dict.fromkeys(r["param"] for r in rows):
        stats = []
        for (c, p), r in runs.items():
            if p == param:
                vals = np.array([np.inf if term else x for x, term in r.values()])
                stats.append((float(np.median(vals)), c, float(np.mean(vals <= WITHIN_DEG))))
        stats.sort()
        ranked = "  ".join(f"{i}. {c} {_fmt(med)} ({within:.0%})" for i, (med, c, within) in enumerate(stats, 1))
        lines.append(f"{param}: {ranked}   [median mean-joint RMSE, deg (runs within {WITHIN_DEG:g} deg)]")
    return lines


def make_figures(rows: Sequence[dict[str, Any]], folder: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = _runs(rows)
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    colors = {c: plt.get_cmap("tab20")(i % 20) for i, c in enumerate(controllers)}
    written = []
    folder.mkdir(parents=True, exist_ok=True)
    for param in dict.fromkeys(r["param"] for r in rows):
        fig, ax = plt.subplots(figsize=(7, 4.2))
        for c in controllers:
            r = runs.get((c, param))
            if not r:
                continue
            xs = np.array(sorted({v for v, _ in r}))
            per = [np.array([np.inf if t else x for (v, _), (x, t) in r.items() if v == xv]) for xv in xs]
            if param == "monte_carlo":
                y = np.sort(per[0])
                ax.step(y, np.arange(1, len(y) + 1) / len(y), where="post", color=colors[c], label=c)
                continue
            med = np.array([np.median(p) for p in per])
            ax.plot(xs, med, marker="o", ms=3, color=colors[c], label=c)
            ax.fill_between(xs, [p.min() for p in per], [p.max() for p in per], color=colors[c], alpha=0.15)
        if param == "monte_carlo":
            ax.set(xscale="log", xlabel="mean-joint RMSE [deg]", ylabel="fraction of plants", title="Monte Carlo ECDF")
            name = "monte_carlo_ecdf.png"
        else:
            spec = PARAMS[param]
            ax.set(yscale="log", xlabel=f"{param} [{spec.unit}]", ylabel="mean-joint RMSE [deg]",
                   title=f"Robustness: {param} (median, band: min-max over seeds)")
            name = f"robustness_{param}.png"
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        fig.savefig(folder / name, dpi=110, metadata={"Software": None})
        plt.close(fig)
        written.append(name)
    return written


# --- CLI --------------------------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m smc_gym.robustness",
                description="Robustness curves (one parameter swept) and Monte Carlo (a randomize section) for "
                            "every policy; writes robustness.csv, robustness.md and figures to DIR.")
    p.add_argument("--scenario", default=None, help=f"scenario of the sweeps (default: {DEFAULT_SCENARIO})")
    p.add_argument("--controllers", default=None, help="comma-separated policy names (default: every policy)")
    p.add_argument("--param", default=None, help=f"one of {', '.join(PARAMS)} (default: all, each on its grid)")
    p.add_argument("--values", default=None, help="comma-separated values of --param (default: its grid)")
    add_seeds(p, default=DEFAULT_SEEDS, help="seeds per value (stochastic scenarios)")
    p.add_argument("--seed", type=int, default=0, help="base seed (default: 0)")
    p.add_argument("--horizon", type=float, default=None, help="override the scenarios' horizon [s] (quick looks)")
    p.add_argument("--monte-carlo", type=int, default=None, metavar="N",
                   help="N samples of the scenario's randomize section (alone: no sweep)")
    add_out(p, help=f"output folder (default: {DEFAULT_OUT})")
    add_jobs(p)
    add_backend_arguments(p)
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    add_quiet(p)
    return p


def _values(param: Param, text: str | None) -> tuple[float, ...]:
    if text is None:
        return param.values
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ConfigError(f"--values {text!r}: expected comma-separated numbers") from None
    if not vals:
        raise ConfigError("--values: expected at least one number")
    for v in vals:
        if not (math.isfinite(v) and param.lower <= v <= param.upper) or (param.integer and v != int(v)):
            kind = "integers" if param.integer else "numbers"
            raise ConfigError(f"--values {v:g}: {param.name} allows {kind} in [{param.lower:g}, {param.upper:g}]")
    return tuple(sorted(set(vals)))


@dataclass
class _Study:
    sweeps: list[tuple[Scenario, str, Param, tuple[float, ...]]]
    monte_carlo: list[tuple[Scenario, str, int]]
    scenario: str
    mc_scenario: str | None


def _available(names: list[str], sc: Scenario) -> list[str]:
    """The policies whose files are there; a trained agent without them is skipped with a one-line notice
    (as in the evaluator)."""
    from .envs import make_env
    from .policies import PolicyUnavailable, make_policy

    env, kept = make_env(sc, 1), []
    try:
        for n in names:
            try:
                make_policy(n, env)
                kept.append(n)
            except PolicyUnavailable as exc:
                print(f"skipped {n}: {' '.join(str(exc).split())}", file=sys.stderr)
            except ConfigError:
                raise
            except Exception as exc:  # a plugin's factory failing in its own way: one line naming it
                raise ConfigError(f"controller {n!r}: building it failed: {type(exc).__name__}: "
                                  f"{' '.join(str(exc).split())[:300]}") from None
    finally:
        env.close()
    if not kept:
        raise ConfigError("no policy to run: every one given was skipped (see the lines above)")
    return kept


def _check_size(sweeps: list, mc: list, args: argparse.Namespace) -> int:
    """Refuse a batch over :data:`MAX_ROWS` runs, and a study whose estimated memory exceeds the limit
    (:mod:`smc_gym.leaderboard.budget`: the ``jobs`` largest batches at once, every run's rows kept); one line."""
    from .leaderboard import budget

    batches, counted = [], {}  # (runs, noisy) per work item; runs per (param, values), the same for every policy
    for sc, _, param, vals in sweeps:
        if (param.name, vals) not in counted:
            counted[param.name, vals] = sum(seeds_per_value(sc, param, vals, args.seeds))
        runs = counted[param.name, vals]
        if runs > MAX_ROWS:
            raise ConfigError(f"--param {param.name}: {len(vals)} values x --seeds {args.seeds} = {runs} runs in one "
                              f"batch; allowed at most {MAX_ROWS} (use fewer values or seeds)")
        batches.append((runs, param.batch_scenario(sc).noise.enabled))
    batches += [(n, sc.noise.enabled) for sc, _, n in mc]
    jobs = args.jobs or min(2, os.cpu_count() or 1)
    working = sorted((budget.rollout_bytes(n, noisy) for n, noisy in batches), reverse=True)[:jobs]
    need = budget.BASE_BYTES + sum(working) + sum(n for n, _ in batches) * budget.RESULT_ROW_BYTES
    return budget.check_bytes(need, "--seeds, --values, --monte-carlo, --controllers or --jobs")


def _check_args(args: argparse.Namespace) -> None:
    """The ranges of the numeric flags and the flags' combinations."""
    if not 1 <= args.seeds <= 1000:
        raise ConfigError(f"--seeds={args.seeds}: allowed 1..1000")
    if not 0 <= args.seed <= 2**31 - 1:
        raise ConfigError(f"--seed={args.seed}: allowed 0..2147483647")
    if args.monte_carlo is not None and not 1 <= args.monte_carlo <= MAX_ROWS:
        raise ConfigError(f"--monte-carlo={args.monte_carlo}: allowed 1..{MAX_ROWS}")
    if args.param is not None and args.param not in PARAMS:
        raise ConfigError(f"--param {args.param!r}: allowed: {', '.join(PARAMS)}")
    if args.values is not None and args.param is None:
        raise ConfigError("--values needs --param")


def _names(args: argparse.Namespace) -> list[str]:
    """The policies of ``--controllers`` (default: every known one): a non-empty list of known names, once each."""
    from .policies import policy_names

    known = policy_names()
    names = [x.strip() for x in args.controllers.split(",") if x.strip()] if args.controllers is not None else known
    if not names:
        raise ConfigError(f"--controllers {args.controllers!r}: expected a comma-separated list of policy names, "
                          "got an empty one")
    if len(set(names)) != len(names):
        raise ConfigError("--controllers: a policy is given twice")
    for n in names:
        if n not in known:
            raise ConfigError(f"--controllers: unknown policy {n!r}; known: {', '.join(known)}")
    return names


def build_study(args: argparse.Namespace) -> _Study:
    """Every check that can fail before running."""
    _check_args(args)
    names = _names(args)
    sweeps, mc = [], []
    explicit_mc = args.monte_carlo is not None and args.param is None
    scenario_name = args.scenario or (DEFAULT_MC_SCENARIO if explicit_mc else DEFAULT_SCENARIO)
    horizon = {} if args.horizon is None else {"horizon": args.horizon}
    sc = load_scenario(scenario_name, **horizon)
    if not explicit_mc:
        params = [PARAMS[args.param]] if args.param else list(PARAMS.values())
        for param in params:
            vals = _values(param, args.values)
            sweeps += [(sc, n, param, vals) for n in names]
    mc_name = None
    if args.monte_carlo is not None or (args.param is None and args.scenario is None):
        mc_name = scenario_name if explicit_mc else DEFAULT_MC_SCENARIO
        try:
            mc_sc = sc if explicit_mc else load_scenario(mc_name, **horizon)
        except ConfigError:
            if args.monte_carlo is not None:
                raise
            mc_sc, mc_name = None, None  # the default study without a randomized scenario: sweeps only
        if mc_sc is not None:
            if not mc_sc.randomize.enabled:
                raise ConfigError(f"--monte-carlo: scenario {mc_name!r} has no randomize: section")
            mc = [(mc_sc, n, args.monte_carlo or DEFAULT_MC_SAMPLES) for n in names]
    _check_size(sweeps, mc, args)  # before building any policy
    kept = set(_available(names, sc))  # last: a notice only once the command line is known to be good
    return _Study([t for t in sweeps if t[1] in kept], [t for t in mc if t[1] in kept], sc.name, mc_name)


def _task(item: tuple) -> list[dict[str, Any]]:
    """One (parameter or Monte Carlo, policy) work item; plain data, so it runs on any backend."""
    if "torch" in sys.modules:  # trained agents: one thread, the same bits on every backend
        sys.modules["torch"].set_num_threads(1)
    kind, sc, policy, what, n, seed_base = item
    if kind == "mc":
        return run_monte_carlo(sc, policy, n, seed_base)
    return run_param(sc, policy, PARAMS[what[0]], what[1], n, seed_base)


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI; exit status 0, 2 with one line for bad input, a dead worker or an unwritable DIR, 128 + N
    for signal N (see :func:`smc_gym.parallel.cli_main`)."""
    from .parallel import cli_main

    return cli_main(lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    from .output import OutputSet
    from .parallel import run_tasks
    from .provenance import portable_command

    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    study = build_study(args)
    out = OutputSet(args.out if args.out is not None else DEFAULT_OUT, tool="robustness",
                    targets=["robustness.csv", "robustness.md", "figures/"])
    items = [("sweep", sc, pol, (param.name, vals), args.seeds, args.seed) for sc, pol, param, vals in study.sweeps]
    items += [("mc", sc, pol, None, n, args.seed) for sc, pol, n in study.monte_carlo]
    results = run_tasks(_task, items, jobs=args.jobs or min(2, os.cpu_count() or 1), backend=args.backend,
                        address=args.address, progress=not args.quiet, desc="robustness",
                        describe=lambda it: f"{it[2]}/{it[3][0] if it[3] else 'monte-carlo'}")
    rows = [r for batch in results for r in batch]
    command = portable_command("python -m smc_gym.robustness", argv)
    with out:
        out.write_text("robustness.csv", robustness_csv(rows))
        out.write_text("robustness.md", robustness_md(rows, command, study.scenario, study.mc_scenario))
        if not args.no_figures:
            make_figures(rows, out.path("figures"))
        out.commit()
    if not args.quiet:
        print("\n".join(summary_lines(rows)))
        print(f"wrote the robustness study ({len(rows) // 2} runs) to {out.out}/", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
