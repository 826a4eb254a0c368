"""SB3 callbacks: a tqdm progress bar and the periodic tracking evaluation that keeps the best model.

The evaluation runs the *deployed* agent (:class:`~smc_gym.policies.agents.AgentPolicy`: the current
network, a frozen copy of the normalization statistics and, for residual agents, a fresh base policy)
for one deterministic episode of each evaluation scenario (a one-row native vector env, acting at every
control period) or, with ``config.eval_split`` (validation), every episode of the protocol's validation
split (:func:`run_split`; the test split is never run here; a failed episode makes the score inf)
through :func:`smc_gym.closed_loop.closed_loop`, and scores it like the evaluator: RMSE
and AAE in degrees over info["tracking_error"] of every step (Eq. 58-59); a failed episode is reduced
over its own steps, and its score (below) is inf. The score that picks the best model (saved as soon as
it is found: the deploy files agent.json, actor.safetensors, normalization.json, and for continued training model.zip and
vecnormalize.pkl) is ``config.best_by``:

- ``first``: the first evaluation scenario's mean RMSE over both joints [deg] (:func:`model_score`);
- ``mean_relative`` (residual agents): the mean over the evaluation scenarios of
  score(agent) / RMSE(base alone), so that a model better on the training scenario but worse elsewhere
  (e.g. light-arm vs case1) does not win.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from collections.abc import Callable
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from .config import AgentConfig
from ..policies.actor import MlpActor
from ..policies.agents import AgentPolicy, DeploySpec, ObsNormalizer, write_deploy_files
from .algorithms import actor_from_model


def tracking_metrics(rmse_deg: np.ndarray, aae_deg: np.ndarray) -> dict[str, float]:
    """The log row's tracking numbers from RMSE and AAE per joint (2,) [deg] (Eq. 58-59)."""
    rmse, aae = np.asarray(rmse_deg, dtype=np.float64), np.asarray(aae_deg, dtype=np.float64)
    return {"rmse_q1": float(rmse[0]), "rmse_q2": float(rmse[1]), "rmse_mean": float(rmse.mean()),
            "aae_q1": float(aae[0]), "aae_q2": float(aae[1])}


def run_episode(policy: Any, env: Any, seed: int) -> dict[str, float]:
    """One deterministic episode of ``policy`` on ``env`` (a one-row native vector env) through
    :func:`smc_gym.closed_loop.closed_loop`: its tracking metrics (a failed episode's over its own steps,
    the closed loop's rule), return, steps and ``failed``."""
    from ..closed_loop import closed_loop

    res = closed_loop(env, policy, seeds=[seed])
    m = tracking_metrics(res.metrics["rmse_deg"][0], res.metrics["aae_deg"][0])
    m.update({"return": float(res.episode_return[0]), "steps": int(res.n_steps[0]), "failed": bool(res.terminated[0])})
    return m


def run_split(policy_for: Callable[[Any], Any], batches: list[tuple[Any, dict]]) -> dict[str, float]:
    """Every episode of a split's batches (``[(vector env, reset options)]``, one row per episode, row i
    reset with seed i) under ``policy_for(venv)``, deterministic, through :func:`smc_gym.closed_loop.closed_loop`:
    the means over the episodes of RMSE and AAE per joint [deg] (Eq. 58-59), ``rmse_mean`` = the mean over
    the episodes of each one's mean RMSE over both joints, the mean return, ``episodes`` and ``failed`` (how
    many ended by a limit)."""
    from ..closed_loop import closed_loop
    from ..parallel import single_thread

    rmse, aae, ret, failed = [], [], [], 0
    for venv, options in batches:
        with single_thread():  # as the leaderboard runs a batch: the same sums, no BLAS threads spinning
            res = closed_loop(venv, policy_for(venv), seeds=range(venv.num_envs), options=options)
        rmse.append(np.asarray(res.metrics["rmse_deg"], dtype=np.float64))
        aae.append(np.asarray(res.metrics["aae_deg"], dtype=np.float64))
        ret.append(np.asarray(res.episode_return, dtype=np.float64))
        failed += int(np.count_nonzero(res.terminated))
    r, a = np.concatenate(rmse), np.concatenate(aae)
    m = tracking_metrics(r.mean(axis=0), a.mean(axis=0))
    m["rmse_mean"] = float(r.mean(axis=1).mean())
    m.update({"return": float(np.concatenate(ret).mean()), "episodes": len(r), "failed": failed})
    return m


def model_score(m: dict[str, Any]) -> float:
    """The mean RMSE [deg] of an evaluation episode for picking the best model; inf for a failed episode
    (an episode cut short by a failure must never look good: the ranking rule of smc_gym.closed_loop)."""
    return math.inf if m["failed"] else float(m["rmse_mean"])


class ProgressBar(BaseCallback):
    """tqdm progress bar over control periods (``total``: the planned ones; each SB3 timestep is one
    decision of one env, held ``action_repeat`` control periods). SB3's own bar needs `rich`."""

    def __init__(self, total: int, action_repeat: int = 1, enabled: bool = True):
        super().__init__()
        self.total, self.k, self.enabled = total, action_repeat, enabled
        self.bar = None

    def _on_training_start(self) -> None:
        if self.enabled:
            from tqdm.auto import tqdm

            tty = sys.stderr.isatty()
            self.bar = tqdm(total=self.total, unit="period", unit_scale=True, dynamic_ncols=True,
                            mininterval=0.5 if tty else 30.0, file=sys.stderr, desc="train")

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(min(self.model.num_timesteps * self.k, self.total) - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def write(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr)


class TrackingEvalCallback(BaseCallback):
    """Every ``config.eval_freq`` control periods (and at the end): evaluate, log a CSV row, keep the best.

    Args:
        config: the run's AgentConfig.
        make_env: scenario name -> single evaluation env (standard env, full or eval_horizon).
        make_base: env -> base policy (or None for pure RL).
        vecnormalize: the training VecNormalize (or None).
        workdir: where the best model's files go.
        log: a callable taking one line of text.
        on_eval: called after each evaluation with its CSV row; returning False stops training (a
            hyperparameter search prunes a trial this way); None = never stop.
    """

    def __init__(self, config: AgentConfig, make_env: Callable[[str], Any], make_base: Callable[[Any], Any],
                 vecnormalize: Any, workdir: Path, log: Callable[[str], None] = print,
                 on_eval: Callable[[dict[str, Any]], bool] | None = None):
        super().__init__()
        self.on_eval = on_eval
        self.stopped = False  #: True when on_eval stopped training
        self.config = config
        self.scenarios = config.evaluation_scenarios
        if config.eval_split is not None:  # one entry: the validation split's batches
            from ..envs import make_env as make_vector_env
            from .episodes import validation_batches

            self.envs = {config.eval_split: [(make_vector_env(sc, len(opts["q0"])), opts) for sc, opts in
                                             validation_batches(config.eval_horizon, config.tau_max)]}
        else:
            self.envs = {name: make_env(name) for name in self.scenarios}
        self.make_base = make_base
        self.vecnormalize = vecnormalize
        self.workdir = Path(workdir)
        self.log = log
        self.k = config.action_repeat
        self.next_eval = config.eval_freq
        self.rows: list[dict[str, Any]] = []
        self.best: float = math.inf
        self.best_key: tuple[int, float] = (0, math.inf)  #: (episodes ended by a limit, score) of the best
        self.best_step: int | None = None
        #: the base policy alone on each evaluation scenario (residual agents), for best_by="mean_relative"
        self.base_eval: dict[str, dict[str, float]] = {}
        if config.residual:
            for name, env in self.envs.items():
                self.base_eval[name] = self._run(make_base, env)
        self.t0 = time.perf_counter()
        self.eval_seconds = 0.0
        self.spec = DeploySpec.from_config(config)

    @property
    def steps(self) -> int:
        return int(self.model.num_timesteps * self.k)

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self.steps >= self.next_eval:
            while self.next_eval <= self.steps:
                self.next_eval += self.config.eval_freq
            row = self.evaluate()
            if self.on_eval is not None and not self.on_eval(row):
                self.stopped = True
                return False
        return True

    def _on_training_end(self) -> None:
        if not self.stopped and (not self.rows or self.rows[-1]["timesteps"] != self.steps):
            row = self.evaluate()
            if self.on_eval is not None:
                self.on_eval(row)

    def _normalizer(self) -> ObsNormalizer | None:
        return ObsNormalizer.from_vecnormalize(self.vecnormalize) if self.vecnormalize is not None else None

    def _actor(self) -> MlpActor:
        return actor_from_model(self.model, self.config.algo, self.config.policy_kwargs.activation_fn)

    def policy_now(self, env: Any) -> AgentPolicy:
        """The deployed agent as it would be written now (numpy actor, frozen statistics, fresh base)."""
        return AgentPolicy(self._actor(), self.spec, base=self.make_base(env), normalizer=self._normalizer())

    def _run(self, policy_for: Callable[[Any], Any], env: Any) -> dict[str, Any]:
        """One evaluation of ``policy_for(env)``: a split's batches (eval_split) or one scenario's episode."""
        if self.config.eval_split is not None:
            return run_split(policy_for, env)
        return run_episode(policy_for(env), env, self.config.seed)

    def evaluate(self) -> dict[str, Any]:
        t = time.perf_counter()
        was_training = self.model.policy.training
        self.model.policy.set_training_mode(False)
        row: dict[str, Any] = {"timesteps": self.steps, "wall_time_s": round(t - self.t0, 3)}
        ep = [e["r"] for e in self.model.ep_info_buffer] if self.model.ep_info_buffer else []
        row["train_episode_return"] = float(np.mean(ep)) if ep else math.nan
        parts, scores, raw, failed = [], {}, {}, 0
        for name, env in self.envs.items():
            m = self._run(self.policy_now, env)
            scores[name], raw[name] = model_score(m), float(m["rmse_mean"])
            failed += int(m["failed"])
            split = ("failed",) if self.config.eval_split is not None else ()
            for key in ("rmse_q1", "rmse_q2", "rmse_mean", "aae_q1", "aae_q2", "return", *split):
                row[f"{name}/{key}"] = m[key]
            parts.append(f"{name} RMSE [{m['rmse_q1']:.4g}, {m['rmse_q2']:.4g}] deg"
                         + (f" FAILED ({int(m['failed'])})" if m["failed"] else ""))
        if self.config.best_by == "mean_relative" and self.base_eval:
            score = float(np.mean([scores[n] / model_score(self.base_eval[n]) for n in self.scenarios]))
            own = float(np.mean([raw[n] / model_score(self.base_eval[n]) for n in self.scenarios]))
        else:
            score, own = scores[self.scenarios[0]], raw[self.scenarios[0]]
        row["score"] = score
        # the best checkpoint: the fewest episodes ended by a limit, then the lowest score (with failures:
        # over each episode's own steps), so that among checkpoints that all fail the least failing is kept
        key = (failed, own if math.isfinite(own) else math.inf)
        improved = self.best_step is None or key < self.best_key
        row["best"] = bool(improved)
        if improved:
            self.best, self.best_key, self.best_step = score, key, self.steps
            self.model.save(self.workdir / "model.zip")
            if self.vecnormalize is not None:
                self.vecnormalize.save(str(self.workdir / "vecnormalize.pkl"))
            write_deploy_files(self.workdir, self.spec, self._actor(), self._normalizer())
        self.model.policy.set_training_mode(was_training)
        self.rows.append(row)
        self.eval_seconds += time.perf_counter() - t
        self.log(f"eval @ {self.steps} steps: " + "; ".join(parts) + f"; score {score:.4g}; "
                 f"train return {row['train_episode_return']:.4g}"
                 + (" (best)" if improved else ""))
        return row


__all__ = ["ProgressBar", "TrackingEvalCallback", "model_score", "run_episode", "run_split", "tracking_metrics"]
