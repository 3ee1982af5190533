"""The C kernel's last line of defence: a loop that goes wrong never returns a broken bound (E10, E17).

The test builds its own copy of ``_kernel.c`` with ``SNS_TEST_ALPHA_FACTOR=0.1`` (the row velocities of
every pass under-reported, so that the loop accepts a velocity that breaks the boxes) and calls it
through ctypes; the same build with the factor 1 gives the real answer.
"""

from __future__ import annotations

import ctypes
import shlex
import shutil
import subprocess
import sysconfig
from pathlib import Path

import numpy as np
import pytest

import sns_pin.solver

KERNEL = Path(sns_pin.solver.__file__).parent / "_kernel.c"
COMPILER = shlex.split(sysconfig.get_config_var("CC") or "cc")


class Report(ctypes.Structure):
    """``sns_report`` of ``_kernel.h``."""

    _fields_ = [
        *((name, ctypes.c_int64) for name in ("fault", "fault_argument", "fault_index", "status")),
        *((name, ctypes.c_int64) for name in ("iterations", "task_rank", "count")),
        *((name, ctypes.c_double) for name in ("scale", "max_violation", "task_residual")),
    ]


def kernel_built_with(factor: float, directory: Path):
    """``sns_solve`` of a kernel built with ``SNS_TEST_ALPHA_FACTOR = factor``."""
    if shutil.which(COMPILER[0]) is None:
        pytest.skip(f"no C compiler ({COMPILER[0]}) to build the kernel's test copy")
    library = directory / f"kernel_{factor:g}.so"
    flags = ["-O2", "-shared", "-fPIC", "-ffp-contract=off", f"-DSNS_TEST_ALPHA_FACTOR={factor!r}"]
    subprocess.run([*COMPILER, *flags, "-I", str(KERNEL.parent), str(KERNEL), "-o", str(library), "-lm"], check=True)
    solve = ctypes.CDLL(str(library)).sns_solve
    solve.restype = None
    return solve


def solved(sns_solve, J, xdot, A, b_min, b_max) -> tuple[np.ndarray, Report]:
    J, xdot, A, b_min, b_max = (np.ascontiguousarray(x, dtype=np.float64) for x in (J, xdot, A, b_min, b_max))
    (m, n), c = J.shape, A.shape[0]
    dq, active, report = np.empty(n), np.empty(c, dtype=np.int64), Report()
    pointer = np.ctypeslib.as_ctypes
    sns_solve(
        *(pointer(x) for x in (J, xdot, A, b_min, b_max)),
        *(ctypes.c_int64(size) for size in (m, n, c)),
        *(ctypes.c_double(tol) for tol in (1e-10, 1e-10, 1e-7)),
        pointer(dq),
        pointer(active),
        ctypes.byref(report),
    )
    return dq, report


def test_a_loop_that_breaks_the_boxes_returns_zero_not_its_answer(tmp_path):
    J, xdot, A = [[1.0, 1.0, 1.0]], [1.5], np.eye(3)  # three joints sharing one unit task
    b = np.array([0.2, 0.6, 1.0])
    dq, report = solved(kernel_built_with(0.1, tmp_path), J, xdot, A, -b, b)
    assert report.fault == 0 and report.scale == 0.0 and np.all(dq == 0.0)
    assert report.max_violation == 0.0  # the answer returned is dq = 0, inside every box
    dq, report = solved(kernel_built_with(1.0, tmp_path), J, xdot, A, -b, b)
    assert report.scale == 1.0 and np.all(np.abs(dq) <= b + 1e-12)  # unbroken: the real answer
    np.testing.assert_allclose(dq, [0.2, 0.6, 0.7], atol=1e-12)
