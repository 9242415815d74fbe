"""The paper as one client of the generic pipeline.

What is specific to *Reinforcement Learning for Robots Path Planning with Rule-based
Shallow-trial* lives here and nowhere else: its registry (`paper.toml`: Table I, the sweeps of
Figs. 2–5 and the claims C2–C5, all data), the requirements its maps must meet
(`requirements`), Table I (`table1`) and the list of its reports (`reports`). The generic
modules (analysis, claims, figures, report) know nothing of map_a, map_b or the figures.
"""
