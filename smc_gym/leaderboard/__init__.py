"""The generic leaderboard core: plan, run, summary (one aggregation), reports.

It names no controller, scenario or figure: what the paper of Zhang et al. (2022) adds (Table 1, its
claims and figures) lives in :mod:`smc_gym.paper`, on top of this core. Output sets are :mod:`smc_gym.output`'s, the
worker pool :mod:`smc_gym.parallel`'s.

========================  =====================================================================
module                    concept
========================  =====================================================================
``plan``                  what runs: picklable :class:`Job` specs, validated before the first run
``run``                   one batch per job on the native vector env -> :class:`RunResult`
``summary``               per (scenario, policy) mean/std over runs, and the ranking
``report``                results.csv, settling_sweep.csv, provenance.json, Markdown tables
``robustness_sweep``      the robustness parameters and their batches (CLI: :mod:`smc_gym.robustness`)
``robustness_report``     robustness.csv, robustness.md, the summary lines and the robustness figures
========================  =====================================================================
"""
