"""Statistics: functions of result tables, from per-run endpoints to claims and their verdicts.

It owns the two endpoints and their censoring (`endpoints`), the censored paired tests, trend
tests, multiplicity and verdicts (`inference`, its bootstrap's Kaplan–Meier curves compiled in
`resampled_survival`), run tables, learning curves and summaries with
bootstrap intervals (`summaries`), comparisons over many maps (`comparisons`) and the claims a
study states and the data decide (`claims`). Everything here takes frames or arrays and returns
them: it reads no file and runs nothing, so it may import the model (parameter declarations)
and the base modules only.
"""
