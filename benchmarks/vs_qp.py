"""SNS against the QP solvers a user would otherwise call, interleaved in one process.

    python benchmarks/vs_qp.py                      # every scene, prints a table
    python benchmarks/vs_qp.py --quick              # small scenes, one round (CI)
    python benchmarks/vs_qp.py --json run.json      # also save the figures
    python benchmarks/vs_qp.py --plot rows.png      # also: solve time against the number of rows
    python benchmarks/vs_qp.py --compare a.json b.json   # median ratios b / a, per scene and method

Times are per solve in microseconds (median, p95, p99, max) over every problem
of a scene and ``--rounds`` rounds; in each round the methods take turns, in a
shuffled order, on each block of ``--block`` problems, so that a noisy machine
hurts them alike. With ``--block 1`` (the default) every call comes after eleven
other solvers have run: caches are cold, as for a solver called once in a
busy loop. With ``--block 100`` each method runs a hundred problems in a row,
as in a tight control loop; since the VM's speed can change between two such
turns, SNS then also runs a turn right next to each direct QP method's, and the
ratio is taken between neighbours (``schedule``); a turn's first call, which
follows another method, is left out (SNS has more turns than the others, and
cold calls are what ``--block 1`` measures). The cold calls of ``--block 1``
are not all equally cold: five of the twelve methods run daqp's code, which so
stays warmer than SNS's (``--methods`` can leave four of them out).
``--evict MB`` reads a buffer of that many megabytes before every timed call,
so that each method starts from caches emptied of its own code and data (32 MB
clears this machine's 2 MB L2 many times over; its 300 MB L3 keeps some of
everyone's, more often daqp's: each direct method then also runs alone with
SNS, the two taking turns on each problem, and its ratio is from that run).

Every method starts from the inputs SNS gets, ``(J, xdot, A, b_min, b_max)``:
a QP row includes building ``H = J^T J + eps I``, ``f = -J^T xdot`` and the
solver's form of the constraints, as a user must each step. ``(call)`` rows
time the solver call alone, on matrices built beforehand. ``dir. err.`` is the
largest angle (degrees) between ``J dq`` and ``xdot`` over the problems whose
task SNS had to scale: SNS keeps it 0 by construction.

Every problem is also solved by the numpy reference's greedy loop
(``sns_pin.solver.reference.greedy``): the run fails (exit status 1) if the
kernel's ``dq`` or scale differ by more than 1e-9, or a decision (status,
active set, passes) differs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from qp_baselines import DIRECT, VIA_QPSOLVERS
from scenes import SCENES, random_problems
from timing import figures, machine, schedule

from sns_pin import SNSOptions, solve
from sns_pin.solver import reference
from sns_pin.solver.sns import _c_solve as greedy_kernel  # the C loop alone (9 arguments)

IDENTICAL = 1e-9
OPTIMAL = SNSOptions(optimal=True)
#: Every method: SNS (greedy, then optimal), each QP from the inputs (directly, then through qpsolvers), each
#: direct solver's call alone.
METHODS = ["sns", "sns[optimal]", *DIRECT, *VIA_QPSOLVERS, *(f"{name} (call)" for name in DIRECT)]


def sns(problem, options: SNSOptions | None = None):
    return solve(problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max, options=options)


def direction_error(J, dq, xdot) -> float:
    achieved = J @ dq
    norm = np.linalg.norm(achieved) * np.linalg.norm(xdot)
    if norm == 0.0:
        return 0.0
    return float(np.degrees(np.arccos(np.clip(achieved @ xdot / norm, -1.0, 1.0))))


def difference(problem) -> tuple[float, bool]:
    """Largest |kernel - reference| over dq and scale of the greedy loop, and whether a decision differs.

    The loop alone on both sides (``greedy_kernel``, ``reference.greedy``): where the exact solve follows, C and
    numpy finish it each their own way (``tests/test_exact_kernel.py`` holds those together).
    """
    args = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
    fast, slow = greedy_kernel(*args, 1e-10, 1e-10, 1e-7, 0.0), reference.greedy(*args)
    gap = max(float(np.abs(fast.dq - slow.dq).max()), abs(fast.scale - slow.scale))
    decided = (fast.status, fast.active, fast.iterations) == (slow.status, slow.active, slow.iterations)
    return gap, not decided


def run_scene(problems, rounds: int, rng, methods=None, block: int = 1, evict: np.ndarray | None = None) -> dict:
    """Times of every method (``METHODS`` unless given) on every problem; ``block`` problems per turn of a method.

    ``evict``: a buffer read before every timed call (caches emptied), or None. With ``block`` > 1 a turn's
    first call is not counted: it comes after other methods, a cold call, which ``block`` 1 times.

    Each direct QP method also gets figures against SNS timed next to it: ``paired_median`` and the other
    figures of its calls there, ``paired_sns_median`` and so on of those SNS calls, and ``paired_ratio``,
    the ratio of the two medians. With ``block`` > 1 they come from the SNS turns of ``schedule``. With
    ``evict`` and ``block`` 1, from a run of its own per method, after the shared one, in which only SNS and
    that method take turns on each problem: in the shared run five of the twelve methods run daqp's code, so
    what an eviction leaves in the caches is more often daqp's than SNS's.
    """
    qps = {**DIRECT, **VIA_QPSOLVERS}
    methods = ["sns", *(name for name in (methods or METHODS) if name != "sns")]
    qp_names = [name for name in methods if name in qps]
    calls = [name for name in methods if name.endswith(" (call)")]
    direct = [name for name in qp_names if name in DIRECT] + [name for name in methods if name == "sns[optimal]"]
    called = [name.removesuffix(" (call)") for name in calls]
    times = {name: [] for name in methods}
    paired = {name: ([], []) for name in direct + calls}  # its times, and those of the SNS calls next to it
    answers = {name: [None] * len(problems) for name in qp_names}

    def timed(name: str, problem, prepared: dict, slot: int | None = None) -> float:
        """One call's time in s; a QP's answer kept in answers[name][slot] when a slot is given."""
        if evict is not None:
            evict.sum()
        if name == "sns":
            start = time.perf_counter()
            sns(problem)
        elif name == "sns[optimal]":
            start = time.perf_counter()
            sns(problem, OPTIMAL)
        elif name in qps:
            start = time.perf_counter()
            answer = qps[name].call(*qps[name].prepare(problem))
            if slot is not None:
                answers[name][slot] = answer
        else:
            solver = name.removesuffix(" (call)")
            start = time.perf_counter()
            DIRECT[solver].call(*prepared[solver])
        return time.perf_counter() - start

    for round_index in range(rounds):
        for first in range(0, len(problems), block):
            chunk = problems[first : first + block]
            # a call's matrices: for the chunk (one call per turn), else right before its turn (as warm as SNS's inputs)
            prepared = [{name: DIRECT[name].prepare(p) for name in called} if block == 1 else {} for p in chunk]
            turns, partners = schedule(methods, direct + calls, block, rng)
            counted = []
            for name in turns:
                if block > 1 and name in calls:
                    solver = name.removesuffix(" (call)")
                    for index, problem in enumerate(chunk):
                        prepared[index][solver] = DIRECT[solver].prepare(problem)
                turn = [
                    timed(name, problem, ready, None if round_index else first + index)
                    for index, (problem, ready) in enumerate(zip(chunk, prepared, strict=True))
                ]
                counted.append(turn[1:] if block > 1 else turn)  # in the loop, a turn's first call is a cold one
                times[name] += counted[-1]
            for index, partner in partners.items():
                paired[turns[index]][0].extend(counted[index])
                paired[turns[index]][1].extend(counted[partner])
    if evict is not None and block == 1:
        for name in rng.permutation(direct + calls):
            solver = name.removesuffix(" (call)")
            for _ in range(rounds):
                for problem in problems:
                    ready = {solver: DIRECT[solver].prepare(problem)} if solver != name else {}
                    for who in rng.permutation([name, "sns"]):
                        paired[name][who == "sns"].append(timed(who, problem, ready))
    stats = {name: figures(values) for name, values in times.items()}
    for name, (own, next_to) in paired.items():
        if own:
            for key, value in figures(own).items():
                stats[name][f"paired_{key}"] = value
            for key, value in figures(next_to).items():
                stats[name][f"paired_sns_{key}"] = value
            stats[name]["paired_ratio"] = stats[name]["paired_median"] / stats[name]["paired_sns_median"]
    iterations, gap, mismatches = [], 0.0, 0
    worst_angle = dict.fromkeys(qp_names, 0.0)
    failures = dict.fromkeys(qp_names, 0)
    for index, problem in enumerate(problems):
        expected = sns(problem)
        iterations.append(expected.iterations)
        problem_gap, differs = difference(problem)
        gap, mismatches = max(gap, problem_gap), mismatches + differs
        for name in qp_names:
            answer = answers[name][index]
            if answer is None:
                failures[name] += 1
            elif expected.scale < 1.0:
                worst_angle[name] = max(worst_angle[name], direction_error(problem.J, answer, problem.xdot))
    for name in qp_names:
        stats[name]["direction_error_deg"] = worst_angle[name]
        stats[name]["failures"] = failures[name]
    stats["sns"]["iterations_median"] = float(np.median(iterations))
    stats["sns"]["max_difference_to_reference"] = gap
    stats["sns"]["decisions_differing_from_reference"] = mismatches
    stats["rows"] = int(problems[0].A.shape[0])
    return stats


def verdict(stats: dict, suffix: str) -> tuple[str, float, bool] | None:
    """The fastest direct QP among the rows ending in ``suffix``; its median over SNS's; p99 of SNS no slower.

    With paired figures (``run_scene``) the fastest is the one of the lowest paired ratio, against the SNS
    calls timed next to it; else the one of the lowest median, against every SNS call. None: no such method.
    """
    names = [f"{name}{suffix}" for name in DIRECT if f"{name}{suffix}" in stats]  # SNS's optimal mode is no QP
    if not names:
        return None
    if all("paired_ratio" in stats[m] for m in names):
        fastest = min(names, key=lambda m: stats[m]["paired_ratio"])
        row = stats[fastest]
        return fastest, row["paired_ratio"], row["paired_sns_p99"] <= row["paired_p99"]
    fastest = min(names, key=lambda m: stats[m]["median"])
    return fastest, stats[fastest]["median"] / stats["sns"]["median"], stats["sns"]["p99"] <= stats[fastest]["p99"]


def print_scene(name: str, count: int, stats: dict) -> None:
    sns_row = stats["sns"]
    print(
        f"\n{name}: {count} problems, {stats['rows']} rows, SNS median {sns_row['iterations_median']:.0f} passes;"
        f" kernel vs reference: max difference {sns_row['max_difference_to_reference']:.1e},"
        f" {sns_row['decisions_differing_from_reference']} decisions differ"
    )
    print(f"  {'method':22} {'median':>9} {'p95':>9} {'p99':>9} {'max':>9}  {'dir. err.':>9}")
    for method, row in stats.items():
        if method == "rows":
            continue
        angle = f"{row.get('direction_error_deg', 0.0):9.3f}" if "(call)" not in method else ""
        print(f"  {method:22} {row['median']:9.1f} {row['p95']:9.1f} {row['p99']:9.1f} {row['max']:9.1f}  {angle}")
    for label, suffix in (("from the inputs", ""), ("solver call only", " (call)")):
        judged = verdict(stats, suffix)
        if judged is None:
            continue
        fastest, ratio, p99 = judged
        how = "against the SNS calls next to it" if "paired_ratio" in stats[fastest] else "of the medians"
        print(f"  fastest direct QP, {label}: {fastest}: QP/SNS = {ratio:.2f} ({how}), SNS p99 no slower: {p99}")
        if "sns[optimal]" in stats:
            print(f"    ... QP/SNS[optimal] = {ratio / optimal_ratio(stats):.2f}")
    if "sns[optimal]" in stats:
        print(f"  optimal mode: {optimal_ratio(stats):.2f} x the greedy mode's median")


def optimal_ratio(stats: dict) -> float:
    """The optimal mode's median over the greedy mode's: against the SNS calls next to it where paired."""
    row = stats["sns[optimal]"]
    return row["paired_ratio"] if "paired_ratio" in row else row["median"] / stats["sns"]["median"]


def print_summary(report: dict) -> None:
    """Per scene: SNS; the fastest direct QP from the inputs and by its call alone, with the ratio of the
    verdict (where paired: that QP's median and p99, then those of the SNS calls next to it)."""
    print(
        "\n| scene | rows | SNS median / p99 | fastest QP from inputs: median / p99 | ratio | QP call only | ratio"
        " | optimal / greedy |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, stats in report["scenes"].items():
        s = stats["sns"]
        cells = [name, str(stats["rows"]), f"{s['median']:.1f} / {s['p99']:.1f}"]
        for suffix in ("", " (call)"):
            judged = verdict(stats, suffix)
            if judged is None:
                cells += ["-", "-"]
                continue
            fastest, ratio, _ = judged
            row, solver = stats[fastest], fastest.removesuffix(" (call)")
            if "paired_ratio" in row:
                cell = (
                    f"{solver} {row['paired_median']:.1f} / {row['paired_p99']:.1f},"
                    f" SNS next to it {row['paired_sns_median']:.1f} / {row['paired_sns_p99']:.1f}"
                )
            else:
                cell = f"{solver} {row['median']:.1f} / {row['p99']:.1f}"
            cells += [cell, f"{ratio:.2f}"]
        cells.append(f"{optimal_ratio(stats):.2f}" if "sns[optimal]" in stats else "-")
        print("| " + " | ".join(cells) + " |")


def plot_rows(path: str, quick: bool, rng, block: int, evict: np.ndarray | None) -> None:
    """Median solve time against the number of rows c (log-log), n = 7 and n = 30, m = 6."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8, 4.5), layout="constrained")
    axes = figure.subplots(1, 2, sharey=True)
    for ax, n, extras in ((axes[0], 7, (0, 8, 14, 30, 60, 100)), (axes[1], 30, (0, 20, 40, 80, 150))):
        medians: dict[str, list[float]] = {}
        rows = [n + extra for extra in extras]
        for extra in extras:
            problems = random_problems(n=n, m=6, extra=extra, count=10 if quick else 60, seed=n + extra)
            methods = ["sns", *DIRECT, *(f"{name} (call)" for name in DIRECT)]
            stats = run_scene(problems, 1 if quick else 2, rng, methods, block=block, evict=evict)
            # daqp[bounds] by its call alone: from the inputs, its time is mostly numpy finding the joint rows
            for method in (
                "sns",
                *(name for name in DIRECT if name != "daqp[bounds]"),
                "daqp (call)",
                "daqp[bounds] (call)",
            ):
                medians.setdefault(method, []).append(stats[method]["median"])
        for method, values in medians.items():
            label = method if method == "sns" or "(call)" in method else f"{method} (with H, f)"
            ax.loglog(rows, values, "o-" if method == "sns" else ".--", label=label)
        ax.set(title=f"n = {n} joints, m = 6", xlabel="rows of A (c)")
        ax.set_xticks(rows, [str(r) for r in rows], minor=False)
        ax.set_xticks([], minor=True)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("median solve time (µs)")
    axes[0].legend()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    print(f"\nplot: {path}")


def compare(first: str, second: str) -> None:
    a, b = (json.loads(Path(path).read_text()) for path in (first, second))
    print(f"median ratios {second} / {first}")
    for scene, methods in b["scenes"].items():
        if scene not in a["scenes"]:
            continue
        ratios = "  ".join(
            f"{m}={methods[m]['median'] / a['scenes'][scene][m]['median']:.2f}"
            for m in methods
            if m != "rows" and m in a["scenes"][scene]
        )
        print(f"  {scene:24} {ratios}")


def main() -> None:
    parser = argparse.ArgumentParser(description="SNS against QP solvers")
    parser.add_argument("--quick", action="store_true", help="small scenes, one round (CI)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument(
        "--block",
        type=int,
        default=1,
        help="problems per turn of a method: 1 (default) makes every call a cold one, after eleven other"
        " solvers; 100 times each method as a loop calling it step after step",
    )
    parser.add_argument(
        "--evict",
        type=float,
        default=0.0,
        metavar="MB",
        help="read a buffer of MB megabytes before every timed call (0, the default: never)",
    )
    parser.add_argument("--scenes", nargs="*", default=list(SCENES), choices=list(SCENES))
    parser.add_argument(
        "--methods",
        nargs="*",
        default=METHODS,
        choices=METHODS,
        metavar="METHOD",
        help=f"the methods to time (SNS always): {', '.join(METHODS[1:])}",
    )
    parser.add_argument("--json", help="save the figures to this file")
    parser.add_argument("--plot", help="save the time-against-rows plot to this PNG")
    parser.add_argument("--compare", nargs=2, metavar=("A.json", "B.json"))
    args = parser.parse_args()
    if args.compare:
        compare(*args.compare)
        return
    rng = np.random.default_rng(0)
    rounds = 1 if args.quick else args.rounds
    evict = np.ones(int(args.evict * 2**20) // 8) if args.evict > 0 else None
    emptied = f"a {args.evict:g} MB read" if evict is not None else "no"
    print(f"machine: {machine()}; times in microseconds; {args.block} problem(s) per turn of a method;")
    print(f"caches emptied before every call: {emptied}")
    report = {
        "machine": machine(),
        "rounds": rounds,
        "block": args.block,
        "evict_mb": args.evict,
        "methods": ["sns", *(name for name in args.methods if name != "sns")],
        "quick": args.quick,
        "scenes": {},
    }
    for name in args.scenes:
        problems = SCENES[name](args.quick)
        stats = run_scene(problems, rounds, rng, args.methods, block=args.block, evict=evict)
        report["scenes"][name] = stats
        print_scene(name, len(problems), stats)
    print_summary(report)
    if args.plot:
        plot_rows(args.plot, args.quick, rng, args.block, evict)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=1))
    broken = [
        name
        for name, stats in report["scenes"].items()
        if stats["sns"]["max_difference_to_reference"] > IDENTICAL or stats["sns"]["decisions_differing_from_reference"]
    ]
    if broken:
        print(f"\nkernel and reference disagree on: {', '.join(broken)}")
        sys.exit(1)


if __name__ == "__main__":
    main()
