"""The reproduction of Zhang et al. (2022) on top of the generic leaderboard core.

========================  =====================================================================
module                    concept
========================  =====================================================================
``zhang2022``             the paper's facts as quoted: Table 1, its controllers, the Fig. 7 times
``evidence``              what the claims read, gathered once from the run (summaries, traces)
``claims``                one function per claim -> :class:`~smc_gym.paper.claims.Verdict`
``check``                 paper_check.md: Table 1 under both readings, the claims, the differences
``figures``               the paper's Figs. 1-9 (and two of ours) from the run
``fit``                   the Table 1 search's CLI (``python -m smc_gym.paper_fit``)
``fit_score``             a setting's 16 numbers against Table 1 under a reading; the ranking
``fit_grid``              the search's grid and its batches (one per arm setting)
``fit_search``            the grid run and scored into ranked tables; paper_fit.md
========================  =====================================================================
"""
