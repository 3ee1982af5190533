"""Solver figures: bound violations, share of LP-optimal scales, solve time on the planar arm.

    python benchmarks/solver_report.py            # 1,000 random problems per family, 3,000 control steps
    python benchmarks/solver_report.py --quick    # 50 per family, for CI

Bound violations are counted on the random problems whose boxes contain 0
(where the solver promises every bound) with the tests' tolerance. The LP
optimum comes from scipy's HiGHS (``tests/problems.py``). Solve times are
those of ``sns_pin.solve`` alone on the control steps of the planar arm
tracking a target that saturates joint and Cartesian rows.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sns_pin import SNSStatus, solve  # noqa: E402
from sns_pin.controller import Controller  # noqa: E402
from tests.problems import FAMILIES, bound_tolerance, lp_scale, make_problem  # noqa: E402


def optimality(count: int) -> None:
    rows = collections.defaultdict(collections.Counter)
    for seed in range(count):
        family = FAMILIES[seed % len(FAMILIES)]
        problem = make_problem(seed, family)
        result = solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
        row = rows[family]
        row["problems"] += 1
        if problem.zero_in_boxes:
            a_dot = problem.A @ result.dq
            tol = bound_tolerance(problem, dq=result.dq)
            row["violations"] += bool(np.any(a_dot < problem.b_min - tol) or np.any(a_dot > problem.b_max + tol))
        if result.status is SNSStatus.INFEASIBLE:
            row["infeasible"] += 1
            continue
        s_lp = lp_scale(problem, widen=bound_tolerance(problem, 1e-10))
        row["compared"] += 1
        row["optimal"] += abs(result.scale - s_lp) <= 1e-6
        row["scaled"] += result.scale < 1.0
    total = collections.Counter()
    print(f"{'family':16} {'problems':>8} {'violations':>10} {'scale = s_LP':>14} {'scaled':>7} {'infeasible':>10}")
    for family, row in rows.items():
        total.update(row)
        share = row["optimal"] / max(row["compared"], 1)
        print(
            f"{family:16} {row['problems']:8d} {row['violations']:10d} {share:13.1%} {row['scaled']:7d}"
            f" {row['infeasible']:10d}"
        )
    share = total["optimal"] / max(total["compared"], 1)
    print(
        f"{'all':16} {total['problems']:8d} {total['violations']:10d} {share:13.1%} {total['scaled']:7d}"
        f" {total['infeasible']:10d}"
    )


def planar_timing(steps: int) -> None:
    controller = Controller.from_yaml(ROOT / "robots" / "planar_6r.yaml")
    q = np.array([np.pi / 6, -np.pi / 6, -np.pi / 6, np.pi / 3, -np.pi / 6, -np.pi / 6])
    target = np.array([1.2, -1.6])  # m: pushes joint and control-point rows into saturation
    solve_times, step_times, saturations = [], [], []
    for _ in range(steps):
        start = time.perf_counter()
        problem = controller.problem(q)
        xdot = 50.0 * (target - problem.task_position[:2])
        middle = time.perf_counter()
        result = solve(problem.J, xdot, problem.A, problem.b_min, problem.b_max)
        end = time.perf_counter()
        solve_times.append(end - middle)
        step_times.append(end - start)
        saturations.append(len(result.active))
        q = pin.integrate(controller.model, q, result.dq * controller.sampling_time)
    for name, times in (("solve", solve_times), ("whole step", step_times)):
        us = np.array(times) * 1e6
        print(
            f"planar 6R {name:10}: median {np.median(us):7.1f} us  p95 {np.percentile(us, 95):7.1f} us"
            f"  p99 {np.percentile(us, 99):7.1f} us  ({steps} steps, mean {np.mean(saturations):.1f} saturated rows)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sets, for CI")
    args = parser.parse_args()
    optimality((50 if args.quick else 1000) * len(FAMILIES))
    planar_timing(300 if args.quick else 3000)


if __name__ == "__main__":
    main()
