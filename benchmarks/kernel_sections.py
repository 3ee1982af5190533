"""Where the C kernel's time goes, section by section of one solve (x86-64 only).

    python benchmarks/kernel_sections.py            # planar6r, random_n7_m6_c15, random_n7_m3_c21, random_n30_m6_c70
    python benchmarks/kernel_sections.py --quick    # fewer problems (CI)

Builds a copy of ``sns_pin/solver/_kernel.c`` (both builds, with setup.py's
flags, as the extension) with a time-stamp-counter read
(``__rdtsc``) before each of the statements in ``SECTIONS``, calls it through
ctypes on every problem of a scene and prints, in µs per solve, the time each
section ran: from its statement until the next read (the next statement of
the list, or a later one where the code jumps ahead or leaves the loop),
summed over the passes. The reads cost a few ns each, so the total is a little
above the kernel's own time. A statement that is no longer in the kernel stops
the script with its name: keep ``SECTIONS`` in step with the kernel.
"""

from __future__ import annotations

import argparse
import ctypes
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scenes import SCENES

from tests.kernel_copy import COMPILER, SOURCES, built, solved

#: (first statement of the section, as it starts a line of _kernel.c; its name). The first opens the solve.
SECTIONS = (
    ("fault_t fault = value_fault(", "value scan, work arrays, identity basis"),
    ("rows_into(A, c, n, unit_v, norm_v);", "row norms and joint rows"),
    ("int certified = downdate", "QR downdated from the last pass, certificate"),
    ("columns_into(M, m, n, first, G);", "QR of (J Z)^T afresh, certificate (SVD if in doubt)"),
    ("if (iterations == 1) {", "first pass: task rank"),
    ("/* d_task = (J Z)^# xdot", "J dq_N"),
    ("apply_pinv(vm, m", "pseudo-inverse applied"),
    ("in_basis(B, product, n, first, vn);", "d_task, d_null in the basis"),
    ("row_values(A, c, n, vi, vn, vc, first == 0);", "alpha = A d_task, beta = A d_null"),
    ("if (iterations == 1) { /* E17", "first pass: row tolerances"),
    ("double noise = NOISE", "scale intervals, exact-bound scales (E4-E8, E17)"),
    ("idx critical = -1;", "most critical row"),
    ("if (highest >= lowest) {", "candidate velocity kept (E6)"),
    ("idx h = critical, unit = unit_v[h];", "Z^T A_h"),
    ("double size = length(y, k);", "dependence test, bound crossed (E11, E14)"),
    ("saturate_basis(B, product, M, m, n, first, vn, size);", "basis and J Z reflected"),
    ("const double *z0 = B + first * n;", "step to the bound, next pass's first checks"),
    ("idx count = first;", "candidates checked (E10), final check, report"),
)
#: The statement that ends a solve (its work arrays freed), where the last section stops.
END = "if (!on_stack)"
PROBES = """
#include <x86intrin.h>
static unsigned long long sns_ticks[64], sns_last;
static int sns_section = 63; /* before a solve: not counted */
unsigned long long *SNS_NAME(sns_sections)(void) { return sns_ticks; }
unsigned long long SNS_NAME(sns_now)(void) { return __rdtsc(); }
#define SNS_PROBE(section) do { unsigned long long now_ = __rdtsc(); sns_ticks[sns_section] += now_ - sns_last; \\
    sns_last = now_; sns_section = section; } while (0)
"""


def probed_source(directory: Path) -> None:
    """The kernel's three files in ``directory``, ``_kernel.c`` with a probe before each statement of SECTIONS."""
    lines, placed, ended = (SOURCES / "_kernel.c").read_text().splitlines(), 0, False
    out = []
    for line in lines:
        if placed < len(SECTIONS) and line.strip().startswith(SECTIONS[placed][0]):
            out.append(f"    SNS_PROBE({placed});")  # the time since the last probe goes to the section it opened
            placed += 1
        elif line.strip() == END:
            out.append("    SNS_PROBE(63);")  # the end of the solve
            ended = True
        out.append(line)
    if placed < len(SECTIONS):
        sys.exit(f"kernel_sections.py: no statement '{SECTIONS[placed][0]}' in _kernel.c after the one before it")
    if not ended:
        sys.exit(f"kernel_sections.py: no statement '{END}' (the solve's end) in _kernel.c")
    naming = "#define SNS_NAME(name) name##_portable\n#endif\n"  # the probes' names need SNS_NAME
    text = "\n".join(out).replace(naming, naming + PROBES, 1)
    (directory / "_kernel.c").write_text(text)
    for name in ("_kernel.h", "_kernel_x86_64_v3.c"):
        shutil.copy(SOURCES / name, directory / name)


def ticks_per_us(read) -> float:
    """The time-stamp counter's rate, against perf_counter over 0.1 s."""
    start, first = time.perf_counter(), read()
    while time.perf_counter() - start < 0.1:
        pass
    return (read() - first) / (time.perf_counter() - start) / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description="the C kernel's time, section by section")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument(
        "--scenes", nargs="*", default=["planar6r", "random_n7_m6_c15", "random_n7_m3_c21", "random_n30_m6_c70"]
    )
    args = parser.parse_args()
    if platform.machine() not in ("x86_64", "AMD64") or shutil.which(COMPILER[0]) is None:
        sys.exit("kernel_sections.py needs x86-64 (its time-stamp counter) and a C compiler")
    with tempfile.TemporaryDirectory() as folder:
        directory = Path(folder)
        probed_source(directory)
        kernel = built(directory, sources=directory)
    kernel.sns_build.restype = ctypes.c_char_p
    build = kernel.sns_build().decode()
    suffix = "x86_64_v3" if build == "x86-64-v3" else "portable"
    sections, now = getattr(kernel, f"sns_sections_{suffix}"), getattr(kernel, f"sns_now_{suffix}")
    sections.restype, now.restype = ctypes.POINTER(ctypes.c_ulonglong * 64), ctypes.c_ulonglong
    counters, rate = sections().contents, ticks_per_us(now)
    print(f"kernel build: {build}; time-stamp counter: {rate:.0f} ticks per us; times in us per solve")
    for name in args.scenes:
        problems = SCENES[name](args.quick)[: 20 if args.quick else 300]
        rounds = 2 if args.quick else 20
        for p in problems:  # warm-up
            solved(kernel.sns_solve, p.J, p.xdot, p.A, p.b_min, p.b_max)
        ctypes.memset(counters, 0, ctypes.sizeof(counters))
        passes = sum(
            solved(kernel.sns_solve, p.J, p.xdot, p.A, p.b_min, p.b_max)[2].iterations
            for _ in range(rounds)
            for p in problems
        )
        solves = rounds * len(problems)
        spent = np.array(counters[: len(SECTIONS)], dtype=float) / rate / solves
        print(f"\n{name}: {len(problems)} problems, {passes / solves:.2f} passes per solve")
        for (_, label), value in zip(SECTIONS, spent, strict=True):
            print(f"  {label:52} {value:7.3f} {100 * value / spent.sum():5.1f}%")
        print(f"  {'kernel, in all':52} {spent.sum():7.3f}")


if __name__ == "__main__":
    main()
