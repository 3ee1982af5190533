r"""A primal active-set method for the small convex problems of the exact solve (:mod:`sns_pin.solver.exact`).

It minimises a separable quadratic over a polyhedron,

.. math::

    \min_z \tfrac12 \sum_{i \in P} (z_i - f_i)^2 \quad \text{s.t.} \quad l \le G z \le u,

from a feasible start, in dimensionless (normalised) coordinates. Each pass
keeps the working rows ``W`` at their current values and takes the step to the
minimiser on that face (the minimum-norm one when the face leaves unpenalised
coordinates free); a row that blocks the step joins ``W``; at the face's
minimiser the multipliers of ``W`` decide: all of the right sign, the point is
optimal (KKT); otherwise the row with the most negative one leaves. A row that
blocks a step is independent of ``W`` (``G_h p != 0`` while ``G_W p = 0``), so
``W`` keeps full row rank. Nocedal and Wright, *Numerical Optimization*,
Algorithm 16.3, with the minimum-norm step for the semidefinite objective.
Where one coordinate is penalised (the scale problem; the relaxed error phase
of a rank-1 task) and the rows are not phase 0's, a face along which it moves
only by the rounding of a nearly dependent ``W`` is no direction (:data:`FACE`):
its step would be as long as that rounding is small.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: A singular value of the working rows below this (relative to the largest) is rank lost.
RANK = 1e-12
#: A step shorter than this (coordinates are of order 1) is no step: the face's minimiser is reached.
STEP = 1e-13
#: Where one coordinate is penalised (the scale problem), the face's basis is off by about ``eps``
#: times the working rows' condition number (at unit length), and a projection of that coordinate on the
#: face below this many times that is rounding, no direction (:func:`_face_noise`): a step along it would be
#: as long as its inverse and carry the working rows off their bounds.
FACE = 64 * np.finfo(float).eps
#: A projection above this is a direction whatever the working rows' condition (the test is not made).
TRUSTED = 1e-6
#: A multiplier below ``-SIGN * |gradient|`` is negative: its row leaves the working set.
SIGN = 1e-10


class Optimum(NamedTuple):
    """End point of :func:`minimise`.

    Attributes:
        z: The point, shape (k,).
        working: The working rows ``(row, side)``, side ``+1`` at the upper bound and ``-1`` at the lower.
        multipliers: ``nu >= 0`` of each working row: ``grad + sum side_h nu_h G_h = 0``.
        converged: False when the pass limit was reached (the point is feasible, not proven optimal).
    """

    z: np.ndarray
    working: tuple[tuple[int, int], ...]
    multipliers: np.ndarray
    converged: bool


def _null_basis(rows: np.ndarray, k: int) -> np.ndarray:
    """Orthonormal basis of ``{p : rows p = 0}``, shape (k, k - rank)."""
    if rows.shape[0] == 0:
        return np.eye(k)
    _, sigma, vt = np.linalg.svd(rows, full_matrices=True)
    rank = int(np.count_nonzero(sigma > RANK * max(1.0, sigma[0])))
    return vt[rank:].T


def _face_noise(rows: np.ndarray, rank: int) -> float:
    """``FACE`` times the condition number of the working ``rows`` at unit length, of their ``rank`` largest
    singular values: below it, a penalised coordinate's projection on their face is rounding."""
    lengths = np.linalg.norm(rows, axis=1)
    sigma = np.linalg.svd(rows[lengths > 0.0] / lengths[lengths > 0.0, None], compute_uv=False)
    return FACE * sigma[0] / sigma[rank - 1] if 0 < rank <= sigma.size and sigma[rank - 1] > 0.0 else 0.0


def least_squares(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Minimum-norm least-squares solution of ``matrix x = rhs``, singular values below ``RANK`` (absolute,
    the matrices here have entries of order 1 at most) dropped."""
    u, sigma, vt = np.linalg.svd(matrix, full_matrices=False)
    keep = sigma > RANK * max(1.0, sigma[0] if sigma.size else 0.0)
    return vt[keep].T @ ((u[:, keep].T @ rhs) / sigma[keep])


def minimise(G, lower, upper, penalised, target, z, working=(), elastic=False) -> Optimum:
    """Minimise ``1/2 sum_{i in penalised} (z_i - target_i)^2`` over ``lower <= G z <= upper`` from a feasible ``z``.

    Args:
        G: Rows, shape (r, k).
        lower, upper: Bounds of ``G z``, shape (r,); infinite = none.
        penalised: Boolean mask of the penalised coordinates, shape (k,).
        target: Their targets ``f``, shape (k,) (read where penalised).
        z: Feasible start, shape (k,).
        working: Rows ``(row, side)`` to start from, at their bounds at ``z`` and independent.
        elastic: The rows are phase 0's, which every ``z`` meets with its violation: a step's rounding breaks
            no bound, and the face test (:data:`FACE`) is not made.
    """
    z = np.array(z, dtype=float)
    k = z.size
    rows = [row for row, _ in working]
    sides = [side for _, side in working]
    single = np.count_nonzero(penalised) == 1 and not elastic
    limit = 50 + 10 * (G.shape[0] + k)
    free = np.ones(G.shape[0], dtype=bool)
    free[rows] = False
    for _ in range(limit):
        basis = _null_basis(G[rows], k)
        step = np.zeros(k)
        if basis.shape[1]:
            projection = basis[penalised]
            size = np.linalg.norm(projection)
            if single and size <= TRUSTED and not size > _face_noise(G[rows], k - basis.shape[1]):
                projection = np.zeros_like(projection)  # rounding: no direction, the face's minimiser is reached
            coefficients = least_squares(projection, (target - z)[penalised])
            step = basis @ coefficients
        if np.linalg.norm(step) <= STEP * max(1.0, np.linalg.norm(z)):
            gradient = np.where(penalised, z - target, 0.0)
            if not rows:
                return Optimum(z, (), np.zeros(0), True)
            signed = least_squares(G[rows].T, -gradient)
            multipliers = signed * np.array(sides, dtype=float)
            worst = int(np.argmin(multipliers))
            if multipliers[worst] >= -SIGN * max(np.linalg.norm(gradient), 1e-300):
                return Optimum(z, tuple(zip(rows, sides, strict=True)), np.maximum(multipliers, 0.0), True)
            free[rows.pop(worst)] = True
            sides.pop(worst)
            continue
        rates = G @ step
        values = G @ z
        # a row of (nearly) zero length is constant: it never blocks
        moving = np.abs(rates) > 1e-13 * np.linalg.norm(step) * np.maximum(np.linalg.norm(G, axis=1), 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            reach = np.where(rates > 0.0, (upper - values) / rates, (lower - values) / rates)
        reach = np.where(free & moving, np.maximum(reach, 0.0), np.inf)
        blocking = int(np.argmin(reach)) if reach.size else -1
        if blocking < 0 or not reach[blocking] < 1.0:
            z = z + step
            continue
        z = z + reach[blocking] * step
        rows.append(blocking)
        sides.append(1 if rates[blocking] > 0.0 else -1)
        free[blocking] = False
    return Optimum(z, tuple(zip(rows, sides, strict=True)), np.zeros(len(rows)), False)
