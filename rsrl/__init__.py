"""rsrl: rule-based shallow-trial reinforcement learning (RSRL) for grid path planning.

The model (`grid`, `rules`, `config`, `reference`, `engine`) imports nothing from the pipeline
(`experiments`, `runner`, `cache`, `store`) or the reports (`analysis`, `plots`, `figures`,
`tables`, `report`); `cli` only parses and delegates.
"""
