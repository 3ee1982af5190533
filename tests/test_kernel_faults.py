"""The C kernel's last line of defence: a loop that goes wrong never returns a broken bound (E10, E17).

The test builds its own copy of ``_kernel.c`` with ``SNS_TEST_ALPHA_FACTOR=0.1`` (the row velocities of
every pass under-reported, so that the loop accepts a velocity that breaks the boxes) and calls it
through ctypes; the same build with the factor 1 gives the real answer.
"""

from __future__ import annotations

import numpy as np

from tests.kernel_copy import built, solved


def kernel_built_with(factor: float, directory):
    """``sns_solve`` of a kernel copy built with ``SNS_TEST_ALPHA_FACTOR = factor``."""
    return built(directory, f"SNS_TEST_ALPHA_FACTOR={factor!r}").sns_solve


def test_a_loop_that_breaks_the_boxes_returns_zero_not_its_answer(tmp_path):
    J, xdot, A = [[1.0, 1.0, 1.0]], [1.5], np.eye(3)  # three joints sharing one unit task
    b = np.array([0.2, 0.6, 1.0])
    dq, _, report = solved(kernel_built_with(0.1, tmp_path), J, xdot, A, -b, b)
    assert report.fault == 0 and report.scale == 0.0 and np.all(dq == 0.0)
    assert report.max_violation == 0.0  # the answer returned is dq = 0, inside every box
    dq, _, report = solved(kernel_built_with(1.0, tmp_path), J, xdot, A, -b, b)
    assert report.scale == 1.0 and np.all(np.abs(dq) <= b + 1e-12)  # unbroken: the real answer
    np.testing.assert_allclose(dq, [0.2, 0.6, 0.7], atol=1e-12)
