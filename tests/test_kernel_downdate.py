"""The kernel's downdated QR gives the answers of factors computed afresh, at every number of joints.

From its second pass on, the kernel does not factor ``M^T = (J Z)^T`` again: it downdates
the triangle, ``R'^T R' = R^T R - g g^T`` with ``g`` the column that the saturation took from ``M``, and
applies ``M^#`` by the semi-normal equations. It factors afresh when the downdate would lose accuracy
(``1 - |R^{-T} g|^2 < DOWNDATE_LEAST``) or ``M`` is ill-conditioned (``DOWNDATE_CONDITION``). A test copy
built with ``-DDOWNDATE_LEAST=2`` never downdates: both must take the same decisions, and give the same
velocities to rounding.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tests.kernel_copy import built, probe_built, solved
from tests.problems import FAMILIES, WIDE, make_problem

#: The kernel's refusal bound on 1 - |R^{-T} g|^2 (DOWNDATE_LEAST in _kernel.c).
LEAST = 1e-3

#: downdated on an R of m x m (m <= 8) and a g of m: R^{-1} first, as the kernel has it from the pass before.
PROBE = """
int downdate_of(double *R, int64_t m, const double *g) {
    double R_inv[64], vm[VM_ROWS * 8];
    certified_inverse(R, m, R_inv, 0.0);
    return downdated(R, R_inv, m, g, 1, vm);
}
"""


@pytest.fixture(scope="module")
def downdate_of(tmp_path_factory):
    function = probe_built(tmp_path_factory.mktemp("probe"), "downdated", PROBE).downdate_of
    function.restype = ctypes.c_int
    function.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.c_int64, ctypes.POINTER(ctypes.c_double)]
    return function


def pointer(array: np.ndarray):
    return array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


@settings(max_examples=500, deadline=None, derandomize=True)
@given(st.integers(1, 6), st.integers(0, 2**32 - 1), st.floats(0.0, 1.2))
def test_downdated_triangle_factors_the_gram_matrix_less_g_g(downdate_of, m, seed, radius):
    rng = np.random.default_rng(seed)
    R = np.triu(rng.normal(size=(m, m)))
    R[np.diag_indices(m)] = rng.uniform(0.5, 2.0, size=m) * rng.choice([-1.0, 1.0], size=m)
    direction = rng.normal(size=m)
    a = radius * direction / np.linalg.norm(direction)  # g = R^T a: |R^{-T} g| = radius
    g = R.T @ a
    assume(abs(1.0 - radius**2 - LEAST) > 1e-9)  # not on the refusal bound itself
    downdated = R.copy()
    accepted = downdate_of(pointer(downdated), m, pointer(g))
    if 1.0 - radius**2 < LEAST:
        assert accepted == 0
        np.testing.assert_array_equal(downdated, R)  # refused: R unchanged
        return
    assert accepted == 1
    np.testing.assert_array_equal(np.tril(downdated, -1), np.tril(R, -1))  # the strict lower part is not touched
    factor = np.triu(downdated)
    allowance = 1e-12 * np.abs(R).max() ** 2 / (1.0 - radius**2)  # rounding, amplified as the downdate nears rank loss
    np.testing.assert_allclose(factor.T @ factor, R.T @ R - np.outer(g, g), rtol=0.0, atol=allowance)


#: Boxes below the rounding of A dq (tests/test_kernel.py): rounding picks between equally valid answers there.
HELD_FAMILIES = tuple(family for family in FAMILIES if family != "tiny_boxes")
#: The families' own sizes (2 to 9 joints: the explicit basis up to 7) and the wide ones (the basis as reflectors).
SIZES = (None, *WIDE)


@pytest.fixture(scope="module")
def kernels(tmp_path_factory):
    """``sns_solve`` of the kernel and of a copy that never downdates (``DOWNDATE_LEAST=2``)."""
    directory = tmp_path_factory.mktemp("downdate")
    return built(directory).sns_solve, built(directory, "DOWNDATE_LEAST=2").sns_solve


def test_downdates_give_the_answers_of_factors_computed_afresh(kernels):
    downdating, afresh = kernels
    rounding_apart = 0
    for family in HELD_FAMILIES:
        for seed in range(48):
            p = make_problem(seed, family, joints=SIZES[seed % len(SIZES)])
            args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
            (dq, active, report), (dq_afresh, active_afresh, fresh) = solved(downdating, *args), solved(afresh, *args)
            assert (report.status, report.iterations, active.tolist()) == (
                fresh.status,
                fresh.iterations,
                active_afresh.tolist(),
            ), (family, seed)
            assert abs(report.scale - fresh.scale) <= 1e-9, (family, seed)
            np.testing.assert_allclose(dq, dq_afresh, rtol=0.0, atol=1e-9 * max(1.0, np.abs(dq_afresh).max()))
            rounding_apart += dq.tobytes() != dq_afresh.tobytes()
    assert rounding_apart >= 100  # the downdates ran: their rounding differs from that of fresh factors


def saturating_arm(rng: np.random.Generator):
    """n = 7, 30 or 41 joints, m = 2..6 task rows with J conditioned 1..1e2, joint limits (and 3 Cartesian rows
    in half of them) a fraction of |J^# xdot|: the joints saturate one by one, up to n - m downdates in a row."""
    n, m = int(rng.choice([7, 30, 41])), int(rng.integers(2, 7))
    left, right = np.linalg.qr(rng.normal(size=(m, m)))[0], np.linalg.qr(rng.normal(size=(n, m)))[0]
    J = left @ np.diag(np.geomspace(1.0, 10.0 ** -rng.uniform(0, 2), m)) @ right.T
    xdot = rng.normal(size=m)
    A = np.vstack([np.eye(n)] + ([rng.normal(size=(3, n))] if rng.random() < 0.5 else []))
    limit = np.abs(np.linalg.pinv(J) @ xdot).max() * 10.0 ** rng.uniform(-2.5, -0.5)
    b = limit * rng.uniform(0.5, 1.5, size=A.shape[0])
    return J, xdot, A, -b, b


def test_long_chains_of_downdates_stay_close_to_fresh_factors(kernels):
    # The semi-normal equations lose accuracy as the square of J Z's condition: with DOWNDATE_CONDITION at 1e4
    # these came out up to 2e-8 apart (relative), at 1e3 2e-11, at 3e2 (the kernel's) 7e-12.
    downdating, afresh = kernels
    rng, rounding_apart = np.random.default_rng(7), 0
    for case in range(300):
        args = saturating_arm(rng)
        (dq, active, report), (dq_afresh, active_afresh, fresh) = solved(downdating, *args), solved(afresh, *args)
        assert (report.iterations, active.tolist()) == (fresh.iterations, active_afresh.tolist()), case
        assert np.abs(dq - dq_afresh).max() <= 1e-10 * np.abs(dq_afresh).max(), case
        rounding_apart += dq.tobytes() != dq_afresh.tobytes()
    assert rounding_apart >= 20  # the downdates ran (on about 1 in 10: the others' J Z is too ill-conditioned)
