"""The exact solve's two shortcuts in its dense algebra give the factors and solutions computed the long way.

``minimise`` (``_exact.c``) keeps the QR of its working rows from one step to the next: a blocking row is
appended to the factors (``qr_appended``) instead of factoring every row again, unless it is longer than the
first pivot ``R_00`` (a fresh QR would pivot it first, and judge rank relative to it). ``min_norm`` solves a full-rank,
well-conditioned system by a Householder QR (``well_posed``) and leaves the rest to its Jacobi SVD. Both are
probed here against numpy: the null-space projector of the working rows, their rank, and the minimum-norm
least-squares solution with the SVD's cut (singular values below ``1e-12 max(1, sigma_max)`` dropped).
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from sns_pin.solver.active_set import RANK  # _exact.c's: min_norm's SVD drops values below RANK max(1, s_max)
from tests.kernel_copy import probe_built

PROBE = """
static double probe_T[64 * 64], probe_beta[64], probe_diag[64], probe_copy[64 * 64], probe_W[2 * 64 * 64];
static double probe_sigma[64], probe_x[64], probe_y[64];
static idx probe_perm[64];

static algebra probe_algebra(void) {
    algebra a = {.T = probe_T, .beta = probe_beta, .diag = probe_diag, .perm = probe_perm, .copy = probe_copy,
                 .W = probe_W, .sigma = probe_sigma, .x = probe_x, .y = probe_y};
    return a;
}

/* The rank of the rows G[:w] (k long) and the projector on their null space into P (k x k): factored afresh,
 * or (appended) the first w - 1 factored, then row w - 1 appended; -1 where those w - 1 lose rank, -2 where
 * qr_appended refuses row w - 1 (longer than R_00). */
int64_t projector_of(const double *G, int64_t k, int64_t w, int appended, double *P) {
    algebra a = probe_algebra();
    idx rank;
    if (appended) {
        if (qr(&a, G, k, k, NULL, w - 1) != w - 1)
            return -1;
        rank = qr_appended(&a, G, k, k, w - 1, w - 1);
        if (rank < 0)
            return -2;
    } else
        rank = qr(&a, G, k, k, NULL, w);
    for (idx i = 0; i < k; i++) {
        double *x = P + i * k;
        for (idx j = 0; j < k; j++)
            x[j] = i == j ? 1.0 : 0.0;
        reflect(&a, k, rank, x, 1);
        for (idx j = 0; j < rank; j++)
            x[j] = 0.0;
        reflect(&a, k, rank, x, 0);
    }
    return rank;
}

/* min_norm of M (p x d) and rhs into x; returns whether well_posed takes M (then min_norm solved by QR). */
int min_norm_of(const double *M, int64_t p, int64_t d, const double *rhs, double *x) {
    algebra a = probe_algebra();
    min_norm(&a, M, p, d, d, rhs, x);
    if (p > d)
        return 0;
    double scratch[64];
    return well_posed(&a, M, d, p, d, rhs, scratch);
}
"""

DOUBLE_P = ctypes.POINTER(ctypes.c_double)


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    library = probe_built(tmp_path_factory.mktemp("probe"), "exact_algebra", PROBE, source="_exact.c")
    library.projector_of.restype = ctypes.c_int64
    library.projector_of.argtypes = [DOUBLE_P, ctypes.c_int64, ctypes.c_int64, ctypes.c_int, DOUBLE_P]
    library.min_norm_of.restype = ctypes.c_int
    library.min_norm_of.argtypes = [DOUBLE_P, ctypes.c_int64, ctypes.c_int64, DOUBLE_P, DOUBLE_P]
    return library


def _pointer(array: np.ndarray):
    return array.ctypes.data_as(DOUBLE_P)


def _projector(probe, G: np.ndarray, appended: bool) -> tuple[int, np.ndarray]:
    G = np.ascontiguousarray(G, dtype=float)
    w, k = G.shape
    P = np.zeros((k, k))
    rank = probe.projector_of(_pointer(G), k, w, int(appended), _pointer(P))
    return rank, P


def _null_projector(G: np.ndarray) -> np.ndarray:
    _, sigma, vt = np.linalg.svd(G)
    rows = vt[: int(np.count_nonzero(sigma > 1e-10 * sigma[0]))]
    return np.eye(G.shape[1]) - rows.T @ rows


def _min_norm(probe, M: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, bool]:
    M, rhs = np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(rhs, dtype=float)
    x = np.zeros(M.shape[1])
    took = probe.min_norm_of(_pointer(M), M.shape[0], M.shape[1], _pointer(rhs), _pointer(x))
    return x, bool(took)


def _svd_solution(M: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    u, sigma, vt = np.linalg.svd(M, full_matrices=False)
    kept = sigma > RANK * max(1.0, sigma[0])
    return vt[kept].T @ ((u[:, kept].T @ rhs) / sigma[kept])


@pytest.mark.parametrize("seed", range(40))
def test_an_appended_row_gives_the_projector_and_rank_of_factors_made_afresh(probe, seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(2, 9))
    w = int(rng.integers(1, k + 1))
    G = rng.normal(size=(w, k)) * rng.uniform(0.1, 10.0, size=(w, 1))
    if w > 1:  # no longer than the longest of the others, R_00
        G[-1] *= rng.uniform(0.01, 1.0) * np.linalg.norm(G[:-1], axis=1).max() / np.linalg.norm(G[-1])
    appended_rank, appended = _projector(probe, G, appended=True)
    fresh_rank, fresh = _projector(probe, G, appended=False)
    assert appended_rank == fresh_rank == w
    np.testing.assert_allclose(appended, _null_projector(G), atol=1e-12)
    np.testing.assert_allclose(appended, fresh, atol=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_an_appended_row_in_the_span_of_the_others_adds_no_rank(probe, seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(3, 9))
    w = int(rng.integers(2, k + 1))
    G = rng.normal(size=(w, k))
    G[-1] = rng.normal(size=w - 1) @ G[:-1]
    G[-1] *= rng.uniform(0.01, 1.0) * np.linalg.norm(G[:-1], axis=1).max() / np.linalg.norm(G[-1])
    rank, appended = _projector(probe, G, appended=True)
    assert rank == w - 1
    np.testing.assert_allclose(appended, _null_projector(G[:-1]), atol=1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_a_row_longer_than_the_first_pivot_is_factored_afresh(probe, seed):
    """Appended, ``[1e8, 1e-5, 0]`` after ``[1, 0, 0]`` would be independent to ``RANK`` of ``R_00 = 1``; a fresh
    QR pivots it first and finds it dependent to ``RANK`` of its own length."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(2, 9))
    w = int(rng.integers(2, k + 1))
    G = rng.normal(size=(w, k))
    G[-1] *= rng.uniform(1.01, 1e3) * np.linalg.norm(G[:-1], axis=1).max() / np.linalg.norm(G[-1])
    assert _projector(probe, G, appended=True)[0] == -2
    G = np.array([[1.0, 0.0, 0.0], [1e8, 1e-5, 0.0]])
    assert _projector(probe, G, appended=True)[0] == -2
    assert _projector(probe, G, appended=False)[0] == 1


def test_a_row_appended_to_a_full_set_adds_no_rank(probe):
    rng = np.random.default_rng(3)
    G = rng.normal(size=(6, 5))
    G[-1] *= 0.5 * np.linalg.norm(G[:-1], axis=1).max() / np.linalg.norm(G[-1])
    rank, appended = _projector(probe, G, appended=True)
    assert rank == 5
    np.testing.assert_allclose(appended, np.zeros((5, 5)), atol=1e-12)


@pytest.mark.parametrize("seed", range(40))
def test_a_well_posed_system_is_solved_by_qr_as_by_the_svd(probe, seed):
    rng = np.random.default_rng(seed)
    d = int(rng.integers(1, 9))
    p = int(rng.integers(1, d + 1))
    M, rhs = rng.normal(size=(p, d)) * rng.uniform(0.01, 100.0), rng.normal(size=p)
    x, took = _min_norm(probe, M, rhs)
    assert took
    expected = _svd_solution(M, rhs)
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-11 * max(1.0, np.linalg.norm(expected)))


@pytest.mark.parametrize("smallest", [0.0, 1e-14, 1e-11])
@pytest.mark.parametrize("seed", range(10))
def test_a_system_near_rank_loss_is_left_to_the_svd(probe, seed, smallest):
    """Rows with a singular value of ``smallest`` (0: dependent rows): the SVD's cut decides, not the QR.

    At ``1e-11`` the SVD keeps that value, and the solution (about 1e11) carries the rounding of ``M`` itself
    amplified by its conditioning (3e11): the two SVDs agree to that, 1e-3 relative.
    """
    rng = np.random.default_rng(seed)
    d = int(rng.integers(2, 9))
    p = int(rng.integers(2, d + 1))
    u, _ = np.linalg.qr(rng.normal(size=(p, p)))
    v, _ = np.linalg.qr(rng.normal(size=(d, p)))
    sigma = np.append(rng.uniform(1.0, 3.0, size=p - 1), smallest)
    M, rhs = (u * sigma) @ v.T, rng.normal(size=p)
    x, took = _min_norm(probe, M, rhs)
    assert not took
    expected = _svd_solution(M, rhs)
    assert np.all(np.isfinite(x))
    tolerance = 1e-3 if smallest > RANK * 3.0 else 1e-9
    np.testing.assert_allclose(x, expected, rtol=0, atol=tolerance * max(1.0, np.linalg.norm(expected)))


@pytest.mark.parametrize("seed", range(10))
def test_an_overdetermined_system_is_solved_by_the_svd(probe, seed):
    rng = np.random.default_rng(seed)
    d = int(rng.integers(1, 6))
    p = int(rng.integers(d + 1, 9))
    M, rhs = rng.normal(size=(p, d)), rng.normal(size=p)
    x, took = _min_norm(probe, M, rhs)
    assert not took
    np.testing.assert_allclose(x, np.linalg.lstsq(M, rhs, rcond=None)[0], atol=1e-11)
