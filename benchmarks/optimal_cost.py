"""The cost of the optimal mode: median time of ``solve(..., options=SNSOptions(optimal=True))`` over the greedy
``solve(...)``, on the Panda-sized scenes of ``scenes.py`` and on the small families of ``tests/problems.py``.

    python benchmarks/optimal_cost.py            # every scene and family
    python benchmarks/optimal_cost.py --quick    # fewer problems and rounds

Each problem is timed in both modes in turns (greedy, optimal, greedy, ...), ``--rounds`` calls each, and the
ratio is that of the two medians over a scene's problems (each problem's median first). Times in
microseconds; the machine line heads the report.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scenes import SCENES
from timing import machine

from sns_pin import SNSOptions, solve
from tests.problems import BOX_FAMILIES, FAMILIES, USER_FAMILIES, make_problem

OPTIMAL = SNSOptions(optimal=True)
PANDA_SIZED = ("panda", "random_n7_m3_c7", "random_n7_m3_c15", "random_n7_m6_c15", "near_limit_n7_m6_c15")


def _medians(problem, rounds: int) -> tuple[float, float]:
    """Median times (s) of one problem in the greedy and the optimal mode, taken in turns."""
    args = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    greedy, optimal = [], []
    for _ in range(rounds):
        start = time.perf_counter()
        solve(*args)
        middle = time.perf_counter()
        solve(*args, options=OPTIMAL)
        greedy.append(middle - start)
        optimal.append(time.perf_counter() - middle)
    return float(np.median(greedy)), float(np.median(optimal))


def report(name: str, problems, rounds: int) -> float:
    times = np.array([_medians(p, rounds) for p in problems]) * 1e6
    greedy, optimal = np.median(times[:, 0]), np.median(times[:, 1])
    ratio = optimal / greedy
    print(f"{name:22} {len(problems):5} {greedy:9.2f} {optimal:9.2f} {ratio:7.2f}")
    return float(ratio)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer problems and rounds")
    args = parser.parse_args()
    rounds, seeds = (20, 20) if args.quick else (200, 100)
    print(machine())
    print(f"{'problems':22} {'count':>5} {'greedy':>9} {'optimal':>9} {'ratio':>7}")
    for name in PANDA_SIZED:
        problems = SCENES[name](args.quick)
        report(name, problems[:: max(1, len(problems) // 200)], rounds)
    for family in FAMILIES + USER_FAMILIES + BOX_FAMILIES:
        report(family, [make_problem(seed, family) for seed in range(seeds)], rounds)


if __name__ == "__main__":
    main()
