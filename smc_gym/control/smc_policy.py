r"""The sliding-mode controllers as policies: :class:`SMCPolicy` (the predict contract of :mod:`.base`).

State: the adaptive estimates v_hat, (n_envs, 3, 2), v_hat[:, k, j] = v_(k+1) of joint j+1; zeros at the
start of an episode. ``deterministic`` is accepted and ignored (the SMCs are deterministic).

Speed: predict runs the compiled step of :mod:`.fused` (equal to the numpy parts of :mod:`.controller`
bit for bit, tested), and the numpy parts where it does not apply (a nominal model other than the p-form
arm, parts it does not know).

Per-row gains: :meth:`SMCPolicy.with_row_gains` (from :class:`~.base.ConfiguredPolicy`) builds one policy
whose row i of a batch uses its own config (row i of ``rows``), so a tuner evaluates N candidate gain sets
as the N rows of one vector env in one run. Each row is validated as a whole config (coupled constraints
included); its error names the row.
"""
from __future__ import annotations

import numpy as np

from smc_gym.dynamics import TwoLinkArm
from smc_gym.envs import OBS_DDQD, OBS_DQ, OBS_E, OBS_EDOT, OBS_Q

from .base import ConfiguredPolicy
from .controller import ControllerConfig, SlidingModeController
from .env_access import env_attribute
from .fused import fused_step

__all__ = ["SMCPolicy"]


class SMCPolicy(ConfiguredPolicy):
    """A sliding-mode controller as a policy. ``SMCPolicy(config, nominal_arm, tau_max, dt)``, or
    :meth:`from_env`, or :meth:`with_row_gains` (one config per row)."""

    state_shape = (3, 2)
    state_name = "v_hat"
    state_trace = True  #: the adaptive estimates are drawn (Fig. 6)
    DERIVED = ("_fused",)  #: the compiled step, built from the controller on first use (stack_rows drops it)

    def __init__(self, config: ControllerConfig, nominal_arm: TwoLinkArm, tau_max, dt: float):
        self.controller = SlidingModeController(config, nominal_arm, dt)
        self._set_tau_max(tau_max)
        self.configs: tuple[ControllerConfig, ...] = (config,)

    @classmethod
    def from_env(cls, config: ControllerConfig, env) -> SMCPolicy:
        """The controller with the env's nominal model, torque limit and control period."""
        return cls(config, env_attribute(env, "nominal_arm"), env_attribute(env, "tau_max"), env_attribute(env, "dt"))

    def fixed_time_bound(self):
        """(T1, T2) [s] per joint of Eq. (14) and the reaching bound (:func:`.theory.fixed_time_bound`)
        when both are finite; None for per-row gains or a part without a bound."""
        from .theory import fixed_time_bound

        if self.config is None:
            return None
        b = fixed_time_bound(self.config)
        if not np.all(np.isfinite(b.total)):
            return None
        return np.asarray(b.T1, dtype=np.float64), np.asarray(b.T2, dtype=np.float64)

    def _predict(self, obs, v_hat, deterministic):
        """tau / tau_max and v_hat_next from the compiled step (:mod:`.fused`; equal to :meth:`_torque`'s
        numpy parts bit for bit), or from the numpy parts where it does not apply."""
        fused = self.__dict__.get("_fused", False)
        if fused is False:  # built on first use (after with_row_gains has stacked the rows)
            fused = self._fused = fused_step(self.controller, self.tau_max, self.n_rows)
        if fused is None:
            return super()._predict(obs, v_hat, deterministic)
        return fused.action(obs, v_hat)

    def _torque(self, obs, v_hat):
        if obs.shape[0] == 1 and self.n_rows is None:
            # one row: compute on (2,)-shaped arrays (same code, no broadcasting overhead)
            o = obs[0]
            tau, v_next, _ = self.controller.step(o[OBS_Q], o[OBS_DQ], o[OBS_DDQD], o[OBS_E], o[OBS_EDOT], v_hat[0])
            return tau[None], v_next[None]
        tau, v_next, _ = self.controller.step(obs[:, OBS_Q], obs[:, OBS_DQ], obs[:, OBS_DDQD], obs[:, OBS_E],
                                              obs[:, OBS_EDOT], v_hat)
        return tau, v_next
