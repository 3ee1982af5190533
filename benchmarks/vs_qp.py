"""SNS against the QP solvers a user would otherwise call, interleaved in one process.

    python benchmarks/vs_qp.py                      # every scene, prints a table
    python benchmarks/vs_qp.py --quick              # small scenes (CI)
    python benchmarks/vs_qp.py --json run.json      # also save the figures
    python benchmarks/vs_qp.py --compare a.json b.json   # median ratios b / a, per scene and method

Times are per solve in microseconds (median, p95, p99, max) over every problem
of a scene and ``--rounds`` rounds; in each round the methods take turns on
each problem in a shuffled order, so that a noisy machine hurts them alike.
The QP matrices ``H = J^T J + eps I``, ``f = -J^T xdot`` are built outside
the timed region. ``dir. err.`` is the largest angle (degrees) between ``J dq`` and ``xdot``
over the problems whose task SNS had to scale: SNS keeps it 0 by construction.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from qp_baselines import DIRECT, VIA_QPSOLVERS, qp_matrices
from scenes import SCENES

from sns_pin import solve


def sns_method(problem):
    return solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)


def direction_error(J, dq, xdot) -> float:
    achieved = J @ dq
    norm = np.linalg.norm(achieved) * np.linalg.norm(xdot)
    if norm == 0.0:
        return 0.0
    return float(np.degrees(np.arccos(np.clip(achieved @ xdot / norm, -1.0, 1.0))))


def run_scene(problems, rounds: int, rng) -> dict:
    methods = ["sns", *DIRECT, *VIA_QPSOLVERS]
    times = {name: [] for name in methods}
    iterations = []
    worst_angle = {name: 0.0 for name in methods if name != "sns"}
    failures = {name: 0 for name in methods if name != "sns"}
    qps = {**DIRECT, **VIA_QPSOLVERS}
    for round_index in range(rounds):
        for problem in problems:
            reference = sns_method(problem)
            matrices = qp_matrices(problem)  # built outside the timing: the QPs get H, f for free
            for name in rng.permutation(methods):
                start = time.perf_counter()
                answer = sns_method(problem) if name == "sns" else qps[name](*matrices)
                times[name].append(time.perf_counter() - start)
                if round_index or name == "sns":
                    continue
                if answer is None:
                    failures[name] += 1
                elif reference.scale < 1.0:
                    worst_angle[name] = max(worst_angle[name], direction_error(problem.J, answer, problem.xdot))
            if not round_index:
                iterations.append(reference.iterations)
    stats = {}
    for name, values in times.items():
        us = np.array(values) * 1e6
        stats[name] = {
            "median": float(np.median(us)),
            "p95": float(np.percentile(us, 95)),
            "p99": float(np.percentile(us, 99)),
            "max": float(us.max()),
        }
        if name != "sns":
            stats[name]["direction_error_deg"] = worst_angle[name]
            stats[name]["failures"] = failures[name]
    stats["sns"]["iterations_median"] = float(np.median(iterations))
    return stats


def print_scene(name: str, count: int, stats: dict) -> None:
    fastest = min(DIRECT, key=lambda m: stats[m]["median"])
    ratio = stats[fastest]["median"] / stats["sns"]["median"]
    print(
        f"\n{name}: {count} problems, SNS median {stats['sns']['iterations_median']:.0f} iterations;"
        f" fastest direct QP: {fastest}, median ratio QP/SNS = {ratio:.2f}"
    )
    print(f"  {'method':22} {'median':>9} {'p95':>9} {'p99':>9} {'max':>9}  {'dir. err.':>9}")
    for method, row in stats.items():
        angle = f"{row['direction_error_deg']:9.3f}" if "direction_error_deg" in row else f"{0.0:9.3f}"
        print(f"  {method:22} {row['median']:9.1f} {row['p95']:9.1f} {row['p99']:9.1f} {row['max']:9.1f}  {angle}")


def compare(first: str, second: str) -> None:
    a, b = (json.loads(Path(path).read_text()) for path in (first, second))
    print(f"median ratios {second} / {first}")
    for scene, methods in b["scenes"].items():
        if scene not in a["scenes"]:
            continue
        ratios = "  ".join(
            f"{m}={methods[m]['median'] / a['scenes'][scene][m]['median']:.2f}"
            for m in methods
            if m in a["scenes"][scene]
        )
        print(f"  {scene:24} {ratios}")


def main() -> None:
    parser = argparse.ArgumentParser(description="SNS against QP solvers")
    parser.add_argument("--quick", action="store_true", help="small scenes, one round (CI)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--scenes", nargs="*", default=list(SCENES), choices=list(SCENES))
    parser.add_argument("--json", help="save the figures to this file")
    parser.add_argument("--compare", nargs=2, metavar=("A.json", "B.json"))
    args = parser.parse_args()
    if args.compare:
        compare(*args.compare)
        return
    rng = np.random.default_rng(0)
    rounds = 1 if args.quick else args.rounds
    print(
        f"machine: {platform.processor() or platform.machine()}, {platform.python_implementation()}"
        f" {platform.python_version()}, numpy {np.__version__}; times in microseconds"
    )
    report = {"machine": platform.platform(), "python": platform.python_version(), "scenes": {}}
    for name in args.scenes:
        problems = SCENES[name](args.quick)
        stats = run_scene(problems, rounds, rng)
        report["scenes"][name] = stats
        print_scene(name, len(problems), stats)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
