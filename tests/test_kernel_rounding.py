"""The kernel's rounding, pinned by a fingerprint of its answers' bits.

A change meant to keep every bit (the same operations in the same order, run
faster) must leave ``GOLDEN`` as it is. A change of rounding must say so by
updating it, after ``tests/test_kernel.py`` has held the new answers to the
numpy reference.
"""

from __future__ import annotations

import hashlib
import random
import struct
from collections import Counter

import numpy as np

from sns_pin.solver import solve
from tests.problems import needs_kernel

pytestmark = needs_kernel  # without the C kernel, solve is the reference

#: The generic body (2-5 joints), the n = 6 and n = 7 bodies, the product form from 8 joints.
JOINTS = (2, 3, 5, 6, 7, 8, 11, 16, 30, 41)
#: SHA-256 of the answers to rounding_problems() (kernel of 7d68021: the QR downdated at every size).
GOLDEN = "56c4d7255dff4aa569f1d4652f7eba99bd6328ac5b23a6818702610250517ff3"


def rounding_problems(count: int = 400):
    """Problems drawn with Python's ``random.random``, whose stream the language keeps
    from version to version (numpy's generators may change theirs): joint rows, random
    rows, a row whose squares sum to exactly 1 without being a joint row, boxes of
    0.02-1 (some rows locked at 0, some without a bound)."""
    draw = random.Random(2026).random

    def uniform(*shape):
        return np.array([2.0 * draw() - 1.0 for _ in range(int(np.prod(shape)))]).reshape(shape)

    for index in range(count):
        n = JOINTS[index % len(JOINTS)]
        m = 1 + int(draw() * min(n, 6))
        J, xdot = uniform(m, n), uniform(m)
        A = np.vstack([np.eye(n), uniform(int(draw() * 2 * n), n), np.zeros((1, n))])
        A[-1, -2:] = (0.6, 0.8)  # squares sum to exactly 1; not e_j
        b_max = np.array([0.02 + draw() for _ in A])
        b_min = -np.array([0.02 + draw() for _ in A])
        for h in range(len(A)):
            kind = draw()
            if kind < 0.05:
                b_min[h] = b_max[h] = 0.0
            elif kind < 0.1:
                b_max[h] = np.inf
        yield J, xdot, A, b_min, b_max


def test_the_kernels_rounding_is_pinned():
    digest, statuses, passes = hashlib.sha256(), Counter(), Counter()
    for problem in rounding_problems():
        result = solve(*problem)
        digest.update(result.dq.astype("<f8").tobytes())
        digest.update(struct.pack("<3d", result.scale, result.max_violation, result.task_residual))
        digest.update(repr((result.status.value, result.active, result.iterations, result.task_rank)).encode())
        statuses[result.status.value] += 1
        passes[min(result.iterations, 4)] += 1
    # the set exercises the loop: every ending, one to many passes
    assert statuses["ok"] >= 40 and statuses["scaled"] >= 40, statuses
    assert passes[1] >= 10 and passes[4] >= 100, passes
    assert digest.hexdigest() == GOLDEN, (
        "the kernel's answers changed in their bits: if the change is meant to round differently, check it "
        "against the reference (tests/test_kernel.py) and set GOLDEN to " + digest.hexdigest()
    )
