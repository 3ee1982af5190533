"""The kernel's two builds, portable and x86-64-v3 (``_kernel_x86_64_v3.c``), give the same answers to the bit.

Both are compiled into one test copy (``tests/kernel_copy.py``) and called by name on every problem
family; the extension's entry points run the x86-64-v3 one on a CPU that has the level.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest

from sns_pin.solver import sns
from tests.kernel_copy import built, solved
from tests.problems import FAMILIES, WIDE, make_problem, needs_kernel

FIELDS = ("status", "iterations", "task_rank", "count", "scale", "max_violation", "task_residual")
#: The CPU flags of x86-64-v3 as Linux names them (abm: lzcnt), read apart from the kernel's own check.
X86_64_V3_FLAGS = {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"}


def cpu_has_x86_64_v3() -> bool:
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    flags = next((line.split(":", 1)[1].split() for line in info.splitlines() if line.startswith("flags")), [])
    return set(flags) >= X86_64_V3_FLAGS


@pytest.fixture(scope="module")
def kernel(tmp_path_factory):
    library = built(tmp_path_factory.mktemp("builds"))
    library.sns_build.restype = ctypes.c_char_p
    if not hasattr(library, "sns_solve_x86_64_v3"):
        pytest.skip("this compiler builds no x86-64-v3 kernel (GCC 12 or newer on x86-64 does)")
    if not cpu_has_x86_64_v3():
        pytest.skip("this CPU does not run x86-64-v3 (or its flags cannot be read from /proc/cpuinfo)")
    return library


def assert_same_bits(kernel, p, seed: int) -> None:
    args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
    dq_portable, active_portable, portable = solved(kernel.sns_solve_portable, *args)
    dq_v3, active_v3, v3 = solved(kernel.sns_solve_x86_64_v3, *args)
    assert dq_portable.tobytes() == dq_v3.tobytes(), (p.family, seed)
    assert active_portable.tolist() == active_v3.tolist(), (p.family, seed)
    for field in FIELDS:
        first, second = getattr(portable, field), getattr(v3, field)
        assert first == second or (np.isnan(first) and np.isnan(second)), (p.family, seed, field)


@pytest.mark.parametrize("family", FAMILIES)
def test_both_builds_give_the_same_bits_on_every_family(kernel, family):
    for seed in range(40):
        assert_same_bits(kernel, make_problem(seed, family), seed)


@pytest.mark.parametrize("family", FAMILIES)
def test_both_builds_give_the_same_bits_on_wide_problems(kernel, family):  # sums in four partial sums
    for seed in range(24):
        assert_same_bits(kernel, make_problem(seed, family, joints=WIDE[seed % len(WIDE)]), seed)


@needs_kernel
def test_the_extension_runs_the_build_the_cpu_has(kernel):
    assert kernel.sns_build() == b"x86-64-v3"
    assert sns.KERNEL_BUILD == "x86-64-v3"
