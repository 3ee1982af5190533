"""One scene's problems split by how SNS ends them: SNS in both modes against daqp's call, per status.

    python benchmarks/by_status.py                              # shifted_n7_m3_c15 (boxes without 0)
    python benchmarks/by_status.py --scene random_n30_m6_c70    # any scene of scenes.py
    python benchmarks/by_status.py --quick                      # fewer problems and rounds (CI)

The problems are grouped by the greedy mode's status. In each group every problem runs the three methods in
turns (greedy ``solve``, ``solve`` with ``SNSOptions(optimal=True)``, daqp's call on matrices built
beforehand, the fastest direct QP call of ``vs_qp.py``), ``--rounds`` calls each. A group's time is the
median of its problems' medians, in microseconds. ``daqp fails`` counts the problems where daqp reports
no solution (empty boxes: SNS then returns the velocity of least violation). ``greedy < s*`` counts those
where the optimal mode's scale is above the greedy one's (it then runs the exact solve). ``daqp = SNS``
counts those where daqp's velocity is the optimal mode's to ``SAME`` relative: where the task cannot keep its
direction (RELAXED), SNS's answer is the QP's own, and the two solve the same problem.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np
from qp_baselines import DIRECT
from scenes import SCENES
from timing import machine

from sns_pin import SNSOptions, solve

OPTIMAL = SNSOptions(optimal=True)
QP = DIRECT["daqp"]
#: daqp's velocity is SNS's where they differ by at most this, relative to SNS's (daqp's ``1e-6 |dq|^2``
#: moves its answer by about that much).
SAME = 1e-4


def _medians(problem, prepared, rounds: int) -> tuple[float, float, float]:
    """Median times (us) of one problem: greedy, optimal, daqp's call, taken in turns."""
    args = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    clock, times = time.perf_counter_ns, ([], [], [])
    for _ in range(rounds):
        start = clock()
        solve(*args)
        greedy = clock()
        solve(*args, options=OPTIMAL)
        optimal = clock()
        QP.call(*prepared)
        end = clock()
        for samples, value in zip(times, (greedy - start, optimal - greedy, end - optimal), strict=True):
            samples.append(value / 1e3)
    return tuple(float(np.median(samples)) for samples in times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="shifted_n7_m3_c15", choices=sorted(SCENES))
    parser.add_argument("--rounds", type=int, default=50)
    parser.add_argument("--quick", action="store_true", help="the scene's quick version, 5 rounds")
    args = parser.parse_args()
    rounds = 5 if args.quick else args.rounds
    groups = defaultdict(list)
    for problem in SCENES[args.scene](args.quick):
        greedy = solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
        optimal = solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max, options=OPTIMAL)
        prepared = QP.prepare(problem)
        qp = QP.call(*prepared)
        raised, failed = optimal.scale > greedy.scale + 1e-9, qp is None
        same = not failed and np.linalg.norm(qp - optimal.dq) <= SAME * max(np.linalg.norm(optimal.dq), 1e-300)
        groups[greedy.status.value].append((problem, prepared, raised, failed, same))
    print(f"{machine()}; {args.scene}, {rounds} rounds; medians in us")
    print(f"{'status':11} {'count':>5} {'greedy < s*':>11} {'daqp fails':>10} {'daqp = SNS':>10} {'greedy':>8} "
          f"{'optimal':>8} {'daqp call':>9} {'call / optimal':>14}")  # fmt: skip
    for status, members in sorted(groups.items()):
        times = np.array([_medians(problem, prepared, rounds) for problem, prepared, *_ in members])
        greedy, optimal, qp = np.median(times, axis=0)
        below, fails, same = np.sum([member[2:] for member in members], axis=0)
        print(f"{status:11} {len(members):5} {below:11} {fails:10} {same:10} {greedy:8.2f} {optimal:8.2f} {qp:9.2f} "
              f"{qp / optimal:14.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
