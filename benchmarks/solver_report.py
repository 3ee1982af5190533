"""Solver figures: bound violations, share of LP-optimal scales, solve time on the planar arm.

    python benchmarks/solver_report.py            # 1,000 random problems per family, 3,000 control steps
    python benchmarks/solver_report.py --quick    # 50 per family, for CI

Both modes run on every problem of every family (``tests/problems.py``: the
test families, the new users' and the boxes without 0). A violation is a
bound broken beyond the tests' tolerance by an answer not reported
INFEASIBLE, or INFEASIBLE where the boxes intersect (HiGHS). ``greedy = s*``
is the share of problems where the greedy scale is the optimal mode's (the
LP optimum: ``opt. = s_LP`` checks it against HiGHS at tight tolerances);
the gaps are ``s* - s_greedy`` where it is not. Solve times are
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

from sns_pin import SNSOptions, SNSStatus, solve  # noqa: E402
from sns_pin.controller import Controller  # noqa: E402
from tests.problems import (  # noqa: E402
    BOX_FAMILIES,
    FAMILIES,
    USER_FAMILIES,
    bound_tolerance,
    box_violation,
    lp_scale,
    make_problem,
)


def _violates(problem, result) -> bool:
    """A bound broken beyond the tests' tolerance by an answer that claims none (status not INFEASIBLE)."""
    if result.status is SNSStatus.INFEASIBLE:
        return box_violation(problem) == 0.0  # INFEASIBLE where the boxes intersect: counted as a violation
    a_dot = problem.A @ result.dq
    tol = bound_tolerance(problem, dq=result.dq)
    return bool(np.any(a_dot < problem.b_min - tol) or np.any(a_dot > problem.b_max + tol))


def share(row: collections.Counter, key: str) -> str:
    """``row[key]`` over the problems compared, as a percentage 11 wide; ``-`` where none was (SINGULAR)."""
    return f"{row[key] / row['compared']:11.1%}" if row["compared"] else f"{'-':>11}"


def optimality(count: int) -> None:
    """Per family: violations of both modes, the share of greedy scales at the LP optimum, the gaps."""
    optimal = SNSOptions(optimal=True)
    header = (
        f"{'family':14} {'problems':>8} {'violations':>10} {'opt. viol.':>10} {'greedy = s*':>11}"
        f" {'gap median':>10} {'gap max':>8} {'opt. = s_LP':>11} {'relaxed':>7} {'infeas.':>7}"
    )
    print(header)
    total = collections.Counter()
    for family in FAMILIES + USER_FAMILIES + BOX_FAMILIES:
        row, gaps = collections.Counter(), []
        for seed in range(count):
            problem = make_problem(seed, family)
            args = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
            greedy, best = solve(*args), solve(*args, options=optimal)
            row["problems"] += 1
            row["violations"] += _violates(problem, greedy)
            row["optimal violations"] += _violates(problem, best)
            row["relaxed"] += best.status is SNSStatus.RELAXED
            row["infeasible"] += best.status is SNSStatus.INFEASIBLE
            if best.status not in (SNSStatus.OK, SNSStatus.SCALED):
                continue
            s_lp = lp_scale(problem, tight=True)
            row["compared"] += 1
            row["meets LP"] += s_lp is not None and abs(best.scale - s_lp) <= 1e-9 * s_lp + 1e-9
            gap = best.scale - greedy.scale if greedy.status in (SNSStatus.OK, SNSStatus.SCALED) else best.scale
            row["greedy optimal"] += gap <= 1e-9 * best.scale + 1e-12
            if gap > 1e-9 * best.scale + 1e-12:
                gaps.append(gap)
        total.update(row)
        median = f"{np.median(gaps):10.3f}" if gaps else f"{'-':>10}"
        largest = f"{np.max(gaps):8.3f}" if gaps else f"{'-':>8}"
        print(
            f"{family:14} {row['problems']:8d} {row['violations']:10d} {row['optimal violations']:10d}"
            f" {share(row, 'greedy optimal')} {median} {largest} {share(row, 'meets LP')}"
            f" {row['relaxed']:7d} {row['infeasible']:7d}"
        )
    print(
        f"{'all':14} {total['problems']:8d} {total['violations']:10d} {total['optimal violations']:10d}"
        f" {share(total, 'greedy optimal')} {'':10} {'':8} {share(total, 'meets LP')}"
        f" {total['relaxed']:7d} {total['infeasible']:7d}"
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
    optimality(50 if args.quick else 1000)
    planar_timing(300 if args.quick else 3000)


if __name__ == "__main__":
    main()
