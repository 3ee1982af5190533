"""Where a solve's time goes: the numpy reference (cProfile) and the C kernel (by measurement).

    python benchmarks/profile_solve.py                 # planar6r, random_n7_m6_c15 and random_n30_m6_c70
    python benchmarks/profile_solve.py --quick         # fewer problems (CI)

cProfile sees the C kernel as one call, so its time is split by measurement,
interleaved per problem (all but ``converted``, timed apart: its list
conversions would cool the caches of the others):

* ``solve``: the public entry (the C entry's own function when the kernel was
  built);
* ``C entry``: ``sns_pin.solver._entry.solve_arrays``, the same solve on the
  arrays and tolerances alone;
* ``converted``: ``solve`` on lists, which converts them first;
* ``entry floor``: the C entry on arguments it refuses at once (the cost of a
  call from Python that does no work);
* ``kernel``: the C entry minus its floor, fitted as ``fixed + per_pass *
  passes`` over the problems.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

import numpy as np
from scenes import SCENES
from timing import machine

from sns_pin import solve
from sns_pin.solver import reference, sns
from sns_pin.solver.result import DEFAULT_OPTIONS

TOLERANCES = (DEFAULT_OPTIONS.bound_tol, DEFAULT_OPTIONS.rank_tol, DEFAULT_OPTIONS.dependence_tol)


def reference_profile(problems, top: int = 10) -> str:
    profile = cProfile.Profile()
    profile.enable()
    for p in problems:
        reference.solve(p.J, p.xdot, p.A, p.b_min, p.b_max)
    profile.disable()
    out = io.StringIO()
    pstats.Stats(profile, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def timed(problems, rounds: int) -> tuple[dict[str, float], np.ndarray, np.ndarray]:
    """Median us per way of calling, interleaved; and the C entry's median time and passes per problem."""
    entry = sns._c_solve
    calls = {
        "solve": lambda p, _: solve(p.J, p.xdot, p.A, p.b_min, p.b_max),
        "C entry": lambda p, _: entry(p.J, p.xdot, p.A, p.b_min, p.b_max, *TOLERANCES),
        "entry floor": lambda p, _: entry(None, None, None, None, None, *TOLERANCES),
        "converted": lambda p, lists: solve(*lists),
    }
    if entry is None:  # no C kernel: solve is the reference
        calls = {"solve": calls["solve"], "converted": calls["converted"]}
    times = {name: [[] for _ in problems] for name in calls}
    lists = [[a.tolist() for a in (p.J, p.xdot, p.A, p.b_min, p.b_max)] for p in problems]
    for group in ([name for name in calls if name != "converted"], ["converted"]):
        for _ in range(rounds):
            for index, p in enumerate(problems):
                for name in group:
                    start = time.perf_counter()
                    calls[name](p, lists[index])
                    times[name][index].append(time.perf_counter() - start)
    medians = {name: float(np.median(np.concatenate(values)) * 1e6) for name, values in times.items()}
    per_problem = np.array([np.median(t) for t in times.get("C entry", times["solve"])]) * 1e6
    passes = np.array([solve(p.J, p.xdot, p.A, p.b_min, p.b_max).iterations for p in problems], dtype=float)
    return medians, per_problem, passes


def main() -> None:
    parser = argparse.ArgumentParser(description="profile of sns_pin.solve")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--scenes", nargs="*", default=["planar6r", "random_n7_m6_c15", "random_n30_m6_c70"])
    args = parser.parse_args()
    print(f"machine: {machine()}; times in microseconds")
    for name in args.scenes:
        problems = SCENES[name](True)
        if args.quick:
            problems = problems[:20]
        print(f"\n== {name}: {len(problems)} problems ==")
        print("numpy reference, cProfile (tottime):")
        print(reference_profile(problems))
        medians, per_problem, passes = timed(problems, 3 if args.quick else 15)
        print("median per solve:" if sns.C_KERNEL else "median per solve (no C kernel: the reference):")
        for label, value in medians.items():
            print(f"  {label:<14s}{value:8.2f}")
        if sns.C_KERNEL:
            work = per_problem - medians["entry floor"]
            per_pass, fixed = np.polyfit(passes, work, 1) if len(set(passes)) > 1 else (0.0, work.mean())
            print(f"  {'kernel':<14s}{np.median(work):8.2f}  = {fixed:.2f} fixed + {per_pass:.2f} per pass")


if __name__ == "__main__":
    main()
