"""Searches over one study core (the machinery behind ``python -m smc_gym.tune`` and ``tune_agent``).

* :mod:`.study` -- the study core: a :class:`~.study.Space` plugged into batched ask/tell, resume, the
  lock, objectives (one or several) and constraints;
* :mod:`.report` -- the core's outputs: trials.csv, front.csv, best.yaml, the figures;
* :mod:`.space` -- the controller-gain space (which gains, over which range; evaluation as rows of one
  native vector env, :mod:`.rollout`; the effort budget as constraints);
* :mod:`.gains` -- the controller-gain study (settings, budget from the starting config, best.yaml);
* :mod:`.plugin` -- a plugin policy's declared gain space.

The RL hyperparameter space is :class:`smc_gym.rl.search.AgentSpace`.
"""
from .gains import TuneSettings, run_study
from .rollout import Effort, evaluate_configs
from .space import Budget, GainSpace, Param, search_space
from .study import Objective, Space, TuneError

__all__ = [
           "Budget",
           "Effort",
           "GainSpace",
           "Objective",
           "Param",
           "Space",
           "TuneError",
           "TuneSettings",
           "evaluate_configs",
           "run_study",
           "search_space",
]
