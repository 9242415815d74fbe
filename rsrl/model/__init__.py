"""The model: maps, the environment's dynamics, the behaviour rules, the learners, map families.

It owns what one run *is*: a grid (`grid`), the rules that drive the shallow trials (`rules`,
named and loaded by `rulespec`), the learner's parameters declared once (`config`), what every
loop shares (`learner`: the run's random stream, its result, its initial Q-table, its errors),
the plain reference loop (`reference`) and the compiled engine equal to it bit for bit
(`engine`, with numba's cache switch in `compiled`), generated map families (`families`) and
rule-only walk statistics (`mapstats`).
It may import the base modules at the top of `rsrl` only: nothing here knows of tables on
disk, statistics, pages or the paper.
"""
