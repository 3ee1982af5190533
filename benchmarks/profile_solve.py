"""Where a solve's time goes: the numpy reference (cProfile) and the compiled kernel (by stage).

    python benchmarks/profile_solve.py                 # planar6r and random_n7_m6_c15 scenes
    python benchmarks/profile_solve.py --quick         # fewer problems (CI)

For the kernel, cProfile sees one call, so the time is split by measurement:

* ``call floor``: a compiled function with the kernel's signature that does
  nothing (numba's dispatch and the boxing of the result);
* ``kernel``: ``solve_kernel`` called from Python; ``numba path``: ``solve``
  through numba's dispatcher (what it is without the C entry); ``solve``: the
  public entry, through the C entry when it was built; all interleaved;
* ``compute``: the kernel called from compiled code, no Python at all,
  fitted as ``fixed + per_pass * passes`` over the problems.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

import numba as nb
import numpy as np
from scenes import SCENES
from timing import machine

from sns_pin import solve
from sns_pin.solver import reference, sns
from sns_pin.solver.kernel import SIGNATURE, solve_kernel

TOLERANCES = (1e-10, 1e-10, 1e-7)


@nb.njit([SIGNATURE], cache=True)
def _floor(J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol):
    return np.zeros(J.shape[1]), 1.0, 0, 1, J.shape[0], 0.0, 0.0, 0, 0, 0


@nb.njit(cache=True)
def _repeat(J, xdot, A, b_min, b_max, repeats):
    passes = 0
    for _ in range(repeats):
        passes = solve_kernel(J, xdot, A, b_min, b_max, 1e-10, 1e-10, 1e-7)[3]
    return passes


def reference_profile(problems, top: int = 10) -> str:
    profile = cProfile.Profile()
    profile.enable()
    for p in problems:
        reference.solve(p.J, p.xdot, p.A, p.b_min, p.b_max)
    profile.disable()
    out = io.StringIO()
    pstats.Stats(profile, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def python_side(problems, rounds: int) -> dict[str, float]:
    """Median us of the floor, the raw kernel and ``solve``, interleaved per problem."""
    calls = {
        "call floor": lambda p: _floor(p.J, p.xdot, p.A, p.b_min, p.b_max, *TOLERANCES),
        "kernel": lambda p: solve_kernel(p.J, p.xdot, p.A, p.b_min, p.b_max, *TOLERANCES),
        "numba path": lambda p: sns._through_numba(p.J, p.xdot, p.A, p.b_min, p.b_max, sns.DEFAULT_OPTIONS),
        "solve": lambda p: solve(p.J, p.xdot, p.A, p.b_min, p.b_max),
    }
    times = {name: [] for name in calls}
    for _ in range(rounds):
        for p in problems:
            for name, call in calls.items():
                start = time.perf_counter()
                call(p)
                times[name].append(time.perf_counter() - start)
    return {name: float(np.median(values) * 1e6) for name, values in times.items()}


def compute(problems, repeats: int = 50) -> tuple[float, float, float]:
    """``(fixed, per_pass, median)`` in us of the kernel called from compiled code."""
    passes, seconds = [], []
    for p in problems:
        args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
        count = _repeat(*args, 1)
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            _repeat(*args, repeats)
            best = min(best, (time.perf_counter() - start) / repeats)
        passes.append(count)
        seconds.append(best)
    us = np.array(seconds) * 1e6
    per_pass, fixed = np.polyfit(np.array(passes, dtype=float), us, 1) if len(set(passes)) > 1 else (0.0, us.mean())
    return float(fixed), float(per_pass), float(np.median(us))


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
        side = python_side(problems, 1 if args.quick else 5)
        fixed, per_pass, median = compute(problems)
        print("compiled kernel, median per solve:")
        label = "solve (public, C entry)" if sns.C_ENTRY else "solve (public, no C entry)"
        print(f"  {label:<27s}{side['solve']:8.2f}")
        print(f"  solve through numba        {side['numba path']:8.2f}")
        print(f"  kernel called from Python  {side['kernel']:8.2f}")
        print(f"  call floor (dispatch, box) {side['call floor']:8.2f}")
        print(f"  compute (no Python)        {median:8.2f}  = {fixed:.2f} fixed + {per_pass:.2f} per pass")


if __name__ == "__main__":
    main()
