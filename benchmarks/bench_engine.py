"""Engine speed and memory: prints figures, asserts nothing (run with `make bench`).

1. Marginal rate of the fast engine, one job: (steps of a large workload - steps of a small
   one) / (time of the large - time of the small), Q-learning on map_a at Table I's parameters.
2. The plain-Python reference on the same kind of workload, and the ratio.
3. Wall time and peak resident memory of a whole `rsrl run` process: 100 seeds x 600
   episodes of Q-learning on map_a, after one warm-up run so that compiled code is cached.
4. Shallow trials only (Table I's Ep_rule on map_b, no learning episodes), marginal rate of
   each built-in rule and of random-trials, and each against the paper's rules (the target:
   the memory rules within 2x of the paper rules' speed).
5. The learning phase of each method on map_a (600 episodes at Table I's parameters).
6. Each learner (Q-learning, SARSA, Expected SARSA, Double Q-learning), with the rule phase and
   without, on both maps, and each against Q-learning's rate with the same phase (the target:
   every learner within 1.5x of Q-learning's time per step).
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rsrl.execution.runs import run_chunk
from rsrl.model.config import LEARNER_NAMES
from rsrl.model.engine import rule_walk_lengths, run_fast
from rsrl.model.grid import load_map
from rsrl.model.learner import run_generator
from rsrl.model.reference import run_reference
from rsrl.model.rules import BUILTIN_RULES
from rsrl.paper import STUDY


def timed_steps(engine, grid, config, seeds: int, episodes: int) -> tuple[int, float]:
    start = time.perf_counter()
    chunk = run_chunk(grid, config, range(seeds), episodes, engine=engine)
    return int(chunk.steps.sum()), time.perf_counter() - start


def marginal_rate(engine, grid, config, small: int, large: int, episodes: int) -> float:
    steps_small, time_small = timed_steps(engine, grid, config, small, episodes)
    steps_large, time_large = timed_steps(engine, grid, config, large, episodes)
    return (steps_large - steps_small) / (time_large - time_small)


def whole_process(seeds: int, episodes: int) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB) of one `rsrl run` process."""
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "rsrl", "run", "--map", "map_a", "--method",
                   "qlearning", "--seeds", str(seeds), "--episodes", str(episodes),
                   "--out", out]  # fmt: skip
        subprocess.run(command, check=True, capture_output=True)  # warm-up: compile cache
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        wall = time.perf_counter() - start
        table = Path(out) / "map_a_qlearning.parquet"
        assert table.exists()
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return wall, peak_mb


def cpu_steps(grid, config, runs: int, episodes: int) -> tuple[int, float]:
    """Steps of `runs` runs and the CPU seconds they took (the machine is shared: CPU time is
    what this process spent, whatever else runs beside it)."""
    start = time.process_time()
    chunk = run_chunk(grid, config, range(runs), episodes)
    return int(chunk.steps.sum()), time.process_time() - start


def trial_rate(grid, config, repeats: int = 5) -> float:
    """Marginal steps per CPU second of the trial phase: Ep_rule against 10 x Ep_rule, four
    runs, no learning episodes (so per-run costs cancel); the best of `repeats`."""
    rates = []
    for _ in range(repeats):
        steps_small, time_small = cpu_steps(grid, config, 4, 0)
        steps_large, time_large = cpu_steps(
            grid, config.with_changes(ep_rule=10 * config.ep_rule), 4, 0
        )
        rates.append((steps_large - steps_small) / (time_large - time_small))
    return max(rates)


def learning_rate(grid, config, repeats: int = 5) -> float:
    """Marginal steps per CPU second of whole runs: 30 runs against 5, the best of `repeats`."""
    rates = []
    for _ in range(repeats):
        steps_small, time_small = cpu_steps(grid, config, 5, 600)
        steps_large, time_large = cpu_steps(grid, config, 30, 600)
        rates.append((steps_large - steps_small) / (time_large - time_small))
    return max(rates)


def shallow_trials(grid) -> None:
    """Section 4: steps per second of the trial phase alone, per rule and for random-trials."""
    base = STUDY.base_config(grid.name)
    cases = {f"rsrl, rules {name}": base.with_changes(rules=name) for name in BUILTIN_RULES}
    cases["random-trials"] = base.with_changes(method="random-trials", max_steps=1000)
    print(f"{grid.name} shallow trials only, Ep_rule {base.ep_rule} vs {10 * base.ep_rule}, "
          "one job, CPU time")  # fmt: skip
    rates = {}
    for label, config in cases.items():
        run_chunk(grid, config, range(1), 0)  # compile
        rates[label] = trial_rate(grid, config)
    paper = rates["rsrl, rules paper"]
    for label, rate in rates.items():
        print(f"  {label:28s} {rate / 1e6:8.1f} M steps/s   {paper / rate:5.2f}x the paper's time")
    print(f"{grid.name} rule-only walks (rule_walk_lengths), one job, CPU time")
    for name, rules in BUILTIN_RULES.items():
        rule_walk_lengths(grid, run_generator(0, 0), 10, rules=rules)  # compile
        rate = max(walk_rate(grid, rules) for _ in range(5))
        print(f"  rules {name:22s} {rate / 1e6:8.1f} M steps/s")


def walk_rate(grid, rules) -> float:
    """Marginal steps per CPU second of rule-only walks: 5000 walks against 500."""
    timings = []
    for n_walks in (500, 5000):
        start = time.process_time()
        steps = int(rule_walk_lengths(grid, run_generator(0, 0), n_walks, rules=rules).sum())
        timings.append((steps, time.process_time() - start))
    return (timings[1][0] - timings[0][0]) / (timings[1][1] - timings[0][1])


def learning_phase(grid) -> None:
    """Section 5: steps per second of each method over 600 episodes (trials included)."""
    print(f"{grid.name} each method at Table I's parameters, 600 episodes, one job, CPU time")
    for method in ("rsrl", "qlearning", "random-trials", "heuristic-init", "optimistic-init"):
        config = STUDY.base_config(grid.name, method)
        run_chunk(grid, config, range(1), 1)  # compile
        rate = learning_rate(grid, config)
        print(f"  {method:28s} {rate / 1e6:8.1f} M steps/s")


def learners(grid) -> None:
    """Section 6: steps per second of each learner, with and without the rule phase."""
    print(f"{grid.name} each learner at Table I's parameters, 600 episodes, one job, CPU time")
    for method in ("rsrl", "qlearning"):
        rates = {}
        for learner in LEARNER_NAMES:
            config = STUDY.base_config(grid.name, method).with_changes(learner=learner)
            run_chunk(grid, config, range(1), 1)  # compile
            rates[learner] = learning_rate(grid, config)
        for learner, rate in rates.items():
            ratio = rates["q-learning"] / rate
            print(f"  {method:9s} {LEARNER_NAMES[learner]:18s} {rate / 1e6:8.1f} M steps/s   "
                  f"{ratio:5.2f}x Q-learning's time")  # fmt: skip


def main() -> None:
    grid = load_map("map_a")
    config = STUDY.base_config("map_a", "qlearning")
    run_fast(grid, config, 1, np.random.default_rng(0))  # compile
    fast = marginal_rate(run_fast, grid, config, small=10, large=100, episodes=600)
    plain = marginal_rate(run_reference, grid, config, small=1, large=4, episodes=600)
    steps, _ = timed_steps(run_fast, grid, config, 100, 600)
    print(f"map_a Q-learning, Table I parameters, one job (L* = {grid.shortest_path})")
    print(f"  fast engine, marginal rate    {fast / 1e6:8.1f} M steps/s")
    print(f"  plain-Python reference        {plain / 1e6:8.2f} M steps/s")
    print(f"  ratio fast / reference        {fast / plain:8.0f} x")
    wall, peak_mb = whole_process(100, 600)
    print(f"whole `rsrl run` process, 100 seeds x 600 episodes ({steps / 1e6:.1f} M steps)")
    print(f"  wall time (compiled code cached) {wall:6.2f} s")
    print(f"  peak resident memory             {peak_mb:6.0f} MB")
    shallow_trials(load_map("map_b"))
    learning_phase(grid)
    learners(grid)
    learners(load_map("map_b"))


if __name__ == "__main__":
    if sys.argv[1:] == ["learners"]:
        learners(load_map("map_a"))
        learners(load_map("map_b"))
    else:
        main()
