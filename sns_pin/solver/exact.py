r"""The exact solve: the optimal scale, the minimum-norm velocity, and an answer for any box.

:func:`sns_pin.solve` hands a problem here when ``SNSOptions(optimal=True)``
asks for the optimum, when the greedy loop found no velocity inside the boxes
(possible only when ``0`` lies outside some box), or when its answer misses the
task-direction promise. With ``d_0 = J^# xdot`` and ``N`` an orthonormal basis
of ``null(J)``, every ``dq = s d_0 + N w`` keeps the direction, and the solve
works in ``(s, w)``:

1. **Scale.** ``s* = max s`` over ``b_min <= A dq <= b_max``, ``0 <= s <= 1``,
   as ``min (s - 1)^2`` (the same optimum) by the active-set method of
   :mod:`sns_pin.solver.active_set`, warm-started at the greedy answer and its
   saturated rows.
2. **Norm.** With ``s = s*`` fixed, ``min |w|^2`` over the boxes: ``|dq|^2 =
   s*^2 |d_0|^2 + |w|^2``, so this is the minimum-norm velocity reaching ``s*``.
3. **Boxes without 0.** Where no start is known, a phase 0 minimises the
   largest violation ``t`` of the rows (in their own units, as
   ``max_violation`` reports it; per unit row first where their lengths
   spread beyond ``SPREAD``) over all of ``dq``: where ``t* > 0`` the
   boxes are empty, the status is INFEASIBLE and ``dq`` minimises ``t``, then
   ``|dq|``. Otherwise phase 0 is run again over ``(s, w)``: ``t* = 0`` gives
   the start; where no ``(s, w)`` has ``t = 0`` the task's direction cannot be
   kept, the status is RELAXED and ``dq`` minimises ``|J dq - xdot|`` inside
   the boxes, then ``|dq|``.

The multipliers of steps 1 and 2 are the result's :class:`Multipliers`;
:func:`sns_pin.certificate` checks them.
"""

from __future__ import annotations

import math

import numpy as np

from sns_pin.solver.active_set import STEP, Optimum, least_squares, minimise
from sns_pin.solver.numerics import (
    CERTIFIED,
    CERTIFIED_RANK,
    at_upper,
    length,
    misses_direction,
    row_lengths,
    row_tolerances,
)
from sns_pin.solver.result import Multipliers, SNSOptions, SNSResult, SNSStatus

#: A bound this far from 0 (in units of the problem's size ``kappa``) is beyond reach: |dq| would exceed it.
UNREACHABLE = 1e100
#: A scale within this of 1 is 1: the rest is the rounding of the steps (the direction holds to 1e-9).
FULL = 1e-12
#: A phase-0 distance below this (in units of the problem's size) is no distance: a start is found.
FEASIBLE = 1e-14
#: Nor is one below this times ``max(1, |(z, t)|)``, phase 0's end point, where that leaves every row within its
#: slack: the active-set method takes no step shorter than ``STEP max(1, |z|)``, so phase 0 resolves its
#: distance to about that, and below it ``t`` can be rounding (an equality row, dependent rows at a vertex).
RESOLVED = 2.0 * STEP
#: Where the rows' lengths spread wider than this (longest over shortest), phase 0 first measures the violation
#: per unit row: in the rows' own units its elastic column would span as many orders, and its rounding would
#: decide whether the boxes meet. Where that says they do not, phase 0 runs again in the rows' own units, whose
#: least violation an INFEASIBLE answer returns (and which may find that they meet after all).
SPREAD = 1e6
#: A row whose singular value added to the chosen rows' is below this is dependent on them (:meth:`_at_bounds`).
INDEPENDENT = 1e-10
#: A ``J`` whose largest entry is below this is rescaled by a power of two first (:func:`solve`).
TINY_TASK = 1e-100


class _Exact:
    """One exact solve, in coordinates normalised by the problem's size ``kappa``."""

    def __init__(self, J, xdot, A, b_min, b_max, options: SNSOptions) -> None:
        self.J, self.xdot, self.A, self.b_min, self.b_max = J, xdot, A, b_min, b_max
        m, n = J.shape
        u, sigma, vt = np.linalg.svd(J, full_matrices=True)
        rank = int(np.count_nonzero(sigma > options.rank_tol * sigma[0])) if sigma[0] > 0 else 0
        self.rank = rank
        self.U, self.sigma, self.V = u[:, :rank], sigma[:rank], vt[:rank].T
        self.N = vt[rank:].T  # null(J)
        task = self.U @ (self.U.T @ xdot)
        outside = np.linalg.norm(xdot - task)
        self.singular = rank < m and bool(outside > options.rank_tol * max(np.linalg.norm(xdot), 1e-300))
        self.task = task if rank < m else xdot
        self.d0 = self.V @ ((self.U.T @ self.task) / self.sigma)
        norms = row_lengths(A)
        self.norms = norms
        tol = row_tolerances(A, b_min, b_max, length(self.d0), options.bound_tol)
        self.tol = tol
        sizes = [length(self.d0)]
        with np.errstate(divide="ignore", invalid="ignore"):
            reach = np.abs(np.concatenate([b_min, b_max]) / np.concatenate([norms, norms]))
        reach = reach[np.isfinite(reach) & (reach > 0.0)]
        if reach.size:
            sizes.append(float(np.median(reach)))
        self.kappa = max(sizes) if max(sizes) > 0.0 else 1.0
        # A row that cannot move is constant: a zero row, or one whose box lies beyond UNREACHABLE kappa
        # from 0 in the units of dq (meeting it would take such a velocity): it is inside its box or not.
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            beyond = np.maximum(np.maximum(b_min, -b_max), 0.0) / (norms * self.kappa)
        self.rows = np.flatnonzero((norms > 0.0) & (beyond <= UNREACHABLE))
        hat = A[self.rows] / norms[self.rows, None]
        scale = norms[self.rows] * self.kappa
        self.hat = hat  # unit rows
        with np.errstate(over="ignore"):
            lower, upper = b_min[self.rows] / scale, b_max[self.rows] / scale  # the exact bounds (E17)
        self.lower = np.where(lower < -UNREACHABLE, -np.inf, lower)  # beyond reach: no bound
        self.upper = np.where(upper > UNREACHABLE, np.inf, upper)
        self.slack = tol[self.rows] / 2 / scale  # a start may lie this far outside
        kept = norms[self.rows]
        self.own_units = bool(kept.size == 0 or kept.max() <= SPREAD * kept.min())  # phase 0's measure (SPREAD)
        constant = np.ones(A.shape[0], dtype=bool)
        constant[self.rows] = False
        self.constant_out = constant & ((b_min - tol > 0.0) | (b_max + tol < 0.0))

    # -- the problems, in (s, w), (w) and (dq, t) ----------------------------------------------------------------
    def _scale_rows(self):
        """Rows of ``(s, w)``: the boxes, then ``0 <= s <= 1`` (last row)."""
        d = self.d0 / self.kappa
        G = np.hstack([(self.hat @ d)[:, None], self.hat @ self.N])
        e_s = np.zeros((1, G.shape[1]))
        e_s[0, 0] = 1.0
        return np.vstack([G, e_s]), np.append(self.lower, 0.0), np.append(self.upper, 1.0)

    def _elastic(self, G, lower, upper):
        """Rows of ``(z, t)``: ``G z - w t <= upper``, ``G z + w t >= lower``, ``t >= 0`` (last row).

        ``w_h`` (:meth:`_weights`) makes ``t`` a violation in the rows' own units (a row's normalised excess is
        its violation over ``|A_h| kappa``), the same for every row, or per unit row (``w_h = 1``) where their
        lengths spread beyond SPREAD; the row ``0 <= s <= 1`` of the scale problem has 1.
        """
        k = G.shape[1]
        column = self._weights(G.shape[0])[:, None]
        rows = np.vstack([np.hstack([G, -column]), np.hstack([G, column]), np.eye(k + 1)[k:]])
        lo = np.concatenate([np.full(G.shape[0], -np.inf), lower, [0.0]])
        hi = np.concatenate([upper, np.full(G.shape[0], np.inf), [np.inf]])
        return rows, lo, hi

    def _weights(self, count: int) -> np.ndarray:
        """``w_h = median |A| / |A_h|`` of the box rows (a violation in their own units) where ``own_units``,
        else 1 (per unit row); 1 for a row beyond them (``0 <= s <= 1``)."""
        norms = self.norms[self.rows]
        weights = np.median(norms) / norms if self.own_units and norms.size else np.ones(norms.size)
        return np.concatenate([weights, np.ones(count - weights.size)])

    def _widening(self) -> float:
        """How far widening the boxes by their slacks can lower phase 0's distance, at most: ``max_h slack_h /
        w_h`` (a point within ``t`` plus that of the boxes is within ``t`` of the widened ones)."""
        weights = self._weights(self.slack.size)
        return float(np.max(self.slack / weights, initial=0.0))

    def _none(self, end_point: np.ndarray) -> float:
        """The phase-0 distance below which there is none, phase 0 ending at ``end_point`` ``(z, t)``: FEASIBLE,
        or up to RESOLVED ``max(1, |(z, t)|)`` as long as ``t`` leaves every row within its slack (a row's
        violation is ``w_h t``)."""
        narrowest = float(np.min(self.slack / self._weights(self.slack.size), initial=np.inf))
        return max(FEASIBLE, min(RESOLVED * max(1.0, length(end_point)), narrowest))

    def _empty(self, distance: float, none: float) -> bool:
        """Whether the boxes hold no point even to their tolerance, where phase 0 over them ended at ``distance``:
        not at ``none`` or below, yes beyond what widening can close, else by phase 0 over the widened boxes."""
        if not distance > none:
            return False
        if distance > 2.0 * (none + self._widening()):
            return True
        _, widened, widened_none = self._phase_zero(self.hat, self.lower, self.upper, widened=True)
        return widened > widened_none

    def _phase_zero(self, G, lower, upper, widened: bool = False) -> tuple[np.ndarray, float, float]:
        """Point of ``G z`` whose largest violation ``t`` is smallest, from ``z = 0``: ``(z, t*, none)``, ``none``
        the distance below which ``t*`` is none (:meth:`_none`).

        ``widened``: of the boxes each widened by half its tolerance (as a start may lie), so that ``t* = 0``
        wherever some point is inside them to the promised tolerance: a box that excludes 0 by less than its
        tolerance is no empty box. Only that test is widened, where the exact boxes seem empty; the starts
        of the later phases come from the exact boxes (a scale must not rise beyond the LP's by the
        tolerance). The violation is in the rows' units or per unit row (``own_units``, :meth:`_weights`).
        """
        k = G.shape[1]
        if widened:
            slack = np.concatenate([self.slack, np.zeros(G.shape[0] - self.slack.size)])
            lower, upper = lower - slack, upper + slack
        rows, lo, hi = self._elastic(G, lower, upper)
        weights = self._weights(G.shape[0])
        start = np.zeros(k + 1)
        start[k] = max(float(np.max(np.maximum(lower, -upper) / weights, initial=0.0)), 0.0)
        penalised = np.zeros(k + 1, dtype=bool)
        penalised[k] = True
        end = minimise(rows, lo, hi, penalised, np.zeros(k + 1), start, elastic=True)
        return end.z[:k], max(float(end.z[k]), 0.0), self._none(end.z)

    # -- the solve ------------------------------------------------------------------------------------------------
    def run(self, greedy: SNSResult | None) -> SNSResult:
        if self.constant_out.any():
            self.own_units = True
            return self._infeasible(*self._phase_zero(self.hat, self.lower, self.upper)[:2])
        certified = self._certified(greedy)
        if certified is not None:
            return certified
        G, lower, upper = self._scale_rows()
        start, working = self._start(greedy, G, lower, upper)
        if start is None:  # the boxes first: where they hold no dq at all, no (s, w) needs looking for
            z, distance, none = self._phase_zero(self.hat, self.lower, self.upper)
            empty = self._empty(distance, none)  # even to the promised tolerance
            if empty and not self.own_units:  # again in the rows' own units (SPREAD)
                self.own_units = True
                z, distance, none = self._phase_zero(self.hat, self.lower, self.upper)
                empty = self._empty(distance, none)
                self.own_units = empty  # they meet after all: the later phases per unit row, as without a rerun
            if empty:
                return self._infeasible(z, distance)
            start, distance, none = self._phase_zero(G, lower, upper)
            if distance > none:
                return self._relaxed(z)
            start[0] = min(max(start[0], 0.0), 1.0)
        penalised = np.zeros(G.shape[1], dtype=bool)
        penalised[0] = True
        target = np.zeros(G.shape[1])
        target[0] = 1.0
        scale_end = minimise(G, lower, upper, penalised, target, start, working)
        s = min(max(float(scale_end.z[0]), 0.0), 1.0)
        if s > 1.0 - FULL:
            s = 1.0
        norm_end = self._least_norm(s, scale_end)
        dq = self.kappa * (s * self.d0 / self.kappa + self.N @ norm_end.z)
        multipliers = self._multipliers(s, scale_end, norm_end, dq) if scale_end.converged else None
        limiting = (
            tuple(
                int(self.rows[h])
                for (h, _), nu in zip(scale_end.working, scale_end.multipliers, strict=True)
                if h < self.rows.size and nu > 0.0
            )
            if s < 1.0
            else ()
        )
        active = tuple(int(self.rows[h]) for h, _ in norm_end.working)
        status = SNSStatus.SINGULAR if self.singular else SNSStatus.OK if s == 1.0 else SNSStatus.SCALED
        return self._result(dq, s, status, active, limiting, multipliers, scale_end, norm_end)

    def _certified(self, greedy: SNSResult | None) -> SNSResult | None:
        """The greedy answer itself, with its multipliers, when they prove it optimal (most problems); else None.

        With ``S`` the greedy answer's saturated rows (at their bounds) and, for a scaled answer, ``k`` its
        limiting row: ``dq`` is optimal for the norm when the rows of ``K = [J; A_S]`` are independent and
        ``dq = J^T lam + A_S^T mu_S`` with ``mu_h <= 0`` at an upper bound and ``>= 0`` at a lower one; the
        scale is optimal when ``A_k = K^T z`` (the one dependency of ``[K; A_k]``), which gives
        ``J^T y + A_W^T v = 0`` with ``v_k = -1`` before scaling to ``-xdot^T y = 1``, and each ``v_h``
        leans on its row's own bound (``>= 0`` at an upper bound, ``<= 0`` at a lower one). Anything else
        (ranks lost, ``A_k`` off the rows' span, a wrong sign) goes to the active-set method. The rows are
        taken at unit length (``K_hat``); ``J``'s rows too. An answer that breaks the direction promise is
        not certified. The C kernel finds the same multipliers from the factors of the pass that gave its
        answer (``prove`` in ``_kernel.c``; docs/solver.md), where this takes an SVD of ``K_hat``.
        """
        if greedy is None or greedy.status not in (SNSStatus.OK, SNSStatus.SCALED):
            return None
        scaled = greedy.status is SNSStatus.SCALED
        if scaled and not greedy.limiting:
            return None
        dq, rows = np.asarray(greedy.dq), list(greedy.active) + (list(greedy.limiting) if scaled else [])
        if len(set(rows)) < len(rows) or not np.all(self.norms[rows] > 0.0):
            return None
        if misses_direction(self.J, self.xdot, dq, greedy.scale, greedy.task_residual):
            return None  # an answer off the task's direction is solved again
        values = self.A[rows] @ dq
        near = CERTIFIED * (np.abs(values) + self.norms[rows] * length(dq))
        upper, lower = np.abs(values - self.b_max[rows]) <= near, np.abs(values - self.b_min[rows]) <= near
        if not np.all(upper | lower):
            return None
        sides = np.where(upper, 1.0, -1.0)
        m, saturated, c = self.J.shape[0], len(greedy.active), self.A.shape[0]
        K = np.vstack([self.J, self.A[rows[:saturated]]])
        lengths = row_lengths(K)
        u, sigma, vt = np.linalg.svd((K / lengths[:, None]).T, full_matrices=False)  # K_hat^T = U S V^T
        if not (sigma.size == K.shape[0] and sigma[-1] > CERTIFIED_RANK * sigma[0]):
            return None  # dependent rows (or more rows than coordinates): the multipliers would not be unique

        def solved(x):  # K_hat^T w = x in the least-squares sense, and its residual
            w = vt.T @ ((u.T @ x) / sigma)
            return w, float(np.linalg.norm(x - u @ (u.T @ x)))

        # the norm: dq in the row space of K, with multipliers of the right signs
        coefficients, residual = solved(dq)
        coefficients = coefficients / lengths
        if not residual <= CERTIFIED * length(dq):
            return None  # dq is not the minimum-norm velocity of its saturated rows
        lam, mu_s = coefficients[:m], coefficients[m:]
        if np.any(mu_s * sides[:saturated] > CERTIFIED * np.abs(coefficients).max(initial=0.0)):
            return None
        mu = np.zeros(c)
        mu[rows[:saturated]] = np.where(mu_s * sides[:saturated] > 0.0, 0.0, mu_s)
        size = length(dq)
        if not np.linalg.norm(dq - self.J.T @ lam - self.A.T @ mu) <= CERTIFIED * size:
            return None  # a multiplier zeroed for its sign was needed
        v, y, t = np.zeros(c), np.zeros(m), 1.0
        if scaled:  # the scale: A_k in the span of K's rows, the dependency leaning on the rows' bounds
            k = rows[-1]
            z, residual = solved(self.A[k] / self.norms[k])
            if not residual <= CERTIFIED_RANK:
                return None
            z = np.append(z / lengths, -1.0 / self.norms[k])  # sum z_i K_i - A_k = 0
            along = -float(self.xdot @ z[:m])
            if not abs(along) > 0.0:
                return None
            y, v_w = z[:m] / along, z[m:] / along
            if np.any(v_w * sides < -CERTIFIED * np.abs(v_w).max(initial=0.0)):
                return None
            most = np.abs(v_w).max(initial=0.0)
            v[rows] = np.where((v_w * sides < 0.0) | (np.abs(v_w) <= CERTIFIED * most), 0.0, v_w)  # rounding: 0
            if not np.linalg.norm(self.J.T @ y + self.A.T @ v) * size <= CERTIFIED_RANK:
                return None  # J^T y + A^T v = 0 is not held well enough once those are 0
            t = 0.0
        limiting = tuple(int(h) for h in rows if v[h] != 0.0) if scaled else ()
        return greedy._replace(multipliers=Multipliers.of(y, v, t, lam, mu), limiting=limiting)

    def _start(self, greedy, G, lower, upper):
        """The greedy answer as ``(s, w)`` and its saturated rows at their bounds, or ``(None, ())``."""
        if greedy is not None and greedy.status in (SNSStatus.OK, SNSStatus.SCALED, SNSStatus.SINGULAR):
            s = greedy.scale
            if self.singular:  # the greedy scale of the achievable part is not reported: take the dq's own
                s = min(max(self.d0 @ greedy.dq / max(self.d0 @ self.d0, 1e-300), 0.0), 1.0)
            z = np.concatenate([[s], self.N.T @ greedy.dq / self.kappa])
            if self._inside(G, lower, upper, z):
                position = {int(h): i for i, h in enumerate(self.rows)}
                saturated = [position[h] for h in greedy.active + greedy.limiting if h in position]
                return z, self._at_bounds(G, lower, upper, z, saturated)
        z = np.zeros(G.shape[1])
        if self._inside(G, lower, upper, z):
            return z, ()
        return None, ()

    def _inside(self, G, lower, upper, z) -> bool:
        """Whether ``G z`` lies in the boxes, each widened by half its tolerance (the last row: ``0 <= s <= 1``)."""
        values = G @ z
        slack = np.append(self.slack, 0.0) + 1e-15 * (1.0 + np.abs(G) @ np.abs(z))
        return bool(np.all(values >= lower - slack) and np.all(values <= upper + slack))

    @staticmethod
    def _at_bounds(G, lower, upper, z, rows):
        """Of ``rows`` (indices of ``G``), those at a bound at ``z`` and independent of the ones before, with sides.

        ``G``'s rows are at most of unit length: a row that adds less than ``INDEPENDENT`` to the rank is dependent
        (a row of ``A`` in the task's row space is constant in ``w``).
        """
        values = G @ z
        chosen, sides = [], []
        for h in dict.fromkeys(rows):
            near = 1e-12 * (1.0 + abs(values[h]))
            side = 1 if abs(values[h] - upper[h]) <= near else -1 if abs(values[h] - lower[h]) <= near else 0
            if side == 0 or h in chosen:
                continue
            if np.linalg.matrix_rank(G[chosen + [h]], tol=INDEPENDENT) == len(chosen) + 1:
                chosen.append(h)
                sides.append(side)
        return tuple(zip(chosen, sides, strict=True))

    def _least_norm(self, s: float, scale_end: Optimum) -> Optimum:
        """Step 2: ``min |w|^2`` over the boxes with ``s`` fixed, from the scale step's end."""
        shift = self.hat @ (s * self.d0 / self.kappa)
        G = self.hat @ self.N
        rows = [h for h, _ in scale_end.working if h < G.shape[0]]
        return self._nearest_zero(G, self.lower - shift, self.upper - shift, scale_end.z[1:], rows)

    def _nearest_zero(self, G, lower, upper, z, rows) -> Optimum:
        """``min |z|^2`` over ``lower <= G z <= upper`` from a feasible ``z``, starting from those of ``rows``
        (indices of ``G``) that are at a bound there."""
        working = self._at_bounds(G, lower, upper, z, rows)
        return minimise(G, lower, upper, np.ones(G.shape[1], dtype=bool), np.zeros(G.shape[1]), z, working)

    def _multipliers(self, s, scale_end: Optimum, norm_end: Optimum, dq) -> Multipliers:
        """The KKT multipliers in the problem's own units (see :class:`Multipliers`)."""
        c = self.A.shape[0]
        v = np.zeros(c)
        if s < 1.0:
            for (h, side), nu in zip(scale_end.working, scale_end.multipliers, strict=True):
                if h < self.rows.size:
                    row = self.rows[h]
                    v[row] = side * nu / (self.norms[row] * self.kappa * (1.0 - s))
        y = -self._pinv_t(self.A.T @ v)
        mu = np.zeros(c)
        for (h, side), nu in zip(norm_end.working, norm_end.multipliers, strict=True):
            row = self.rows[h]
            mu[row] = -side * nu * self.kappa / self.norms[row]
        lam = self._pinv_t(dq - self.A.T @ mu)
        return Multipliers.of(y, v, 0.0 if s < 1.0 else 1.0, lam, mu)

    def _pinv_t(self, vector):
        """``(J^#)^T vector``."""
        return self.U @ ((self.V.T @ vector) / self.sigma)

    # -- boxes that exclude every direction-keeping velocity -------------------------------------------------------
    def _relaxed(self, z) -> SNSResult:
        """RELAXED: the boxes hold ``dq = kappa z`` but no ``(s, w)``."""
        # min |J dq - xdot|: dq / kappa = V diag(1/sigma) e + d0 / kappa + N w, J dq - task = kappa U e
        d = self.d0 / self.kappa
        columns = self.V / self.sigma
        G = np.hstack([self.hat @ columns, self.hat @ self.N])
        shift = self.hat @ d
        lower, upper = self.lower - shift, self.upper - shift
        start = np.concatenate([self.sigma * (self.V.T @ z) - self.U.T @ self.task / self.kappa, self.N.T @ z])
        penalised = np.arange(G.shape[1]) < self.rank
        error = minimise(G, lower, upper, penalised, np.zeros(G.shape[1]), start)
        e = error.z[: self.rank]
        shift = shift + self.hat @ (columns @ e)
        G_w = self.hat @ self.N
        rows = [h for h, _ in error.working]
        w = self._nearest_zero(G_w, self.lower - shift, self.upper - shift, error.z[self.rank :], rows)
        dq = self.kappa * (columns @ e + d + self.N @ w.z)
        active = tuple(int(self.rows[h]) for h, _ in w.working)
        return self._result(dq, 0.0, SNSStatus.RELAXED, active, (), None, error, w)

    def _infeasible(self, z: np.ndarray, distance: float) -> SNSResult:
        """INFEASIBLE: ``dq`` minimises the largest violation (in the rows' units), then ``|dq|``; from phase 0
        over the boxes in the rows' own units, ``(z, distance)``."""
        rows = self.hat
        widening = distance * self._weights(rows.shape[0])
        lower, upper = self.lower - widening, self.upper + widening
        end = self._nearest_zero(rows, lower, upper, z, list(range(rows.shape[0])))
        dq = self.kappa * end.z
        return self._result(dq, 0.0, SNSStatus.INFEASIBLE, (), (), None, end, end)

    def _polish(self, dq: np.ndarray, scale: float, active, status: SNSStatus) -> tuple[np.ndarray, float]:
        """``(dq, scale)`` moved by the least change that puts the ``active`` rows, and any row beyond its box,
        on their nearest bounds, and keeps the rows next to a bound where they are.

        Assembling ``dq`` from the normalised steps rounds at about ``eps kappa``, more than a box of 1e-12
        allows; the correction is of that size (a larger one is not made). It keeps the task's direction:
        along ``null(J)``, and along ``d_0`` for a SCALED answer (whose scale moves by as little); anywhere
        for a RELAXED one.
        """
        with np.errstate(over="ignore", invalid="ignore"):
            a_dot = self.A @ dq
        near = 1e-9 * self.kappa * self.norms  # rows this close to a bound must not be pushed across it
        beyond = np.flatnonzero((a_dot > self.b_max - near) | (a_dot < self.b_min + near))
        rows = np.intersect1d(np.union1d(np.asarray(active, dtype=int), beyond), self.rows)
        speed = length(self.d0)
        along_task = status is SNSStatus.SCALED and speed > 0.0
        if status is SNSStatus.RELAXED:
            basis = np.eye(dq.size)
        else:
            basis = np.hstack([self.d0[:, None] / speed, self.N]) if along_task else self.N
        if rows.size == 0 or basis.shape[1] == 0 or not np.isfinite(a_dot).all():
            return dq, scale
        target = np.clip(a_dot[rows], self.b_min[rows], self.b_max[rows])
        unit = self.A[rows] / self.norms[rows, None]
        coefficients = least_squares(unit @ basis, (target - a_dot[rows]) / self.norms[rows])
        correction = basis @ coefficients
        moved = scale + coefficients[0] / speed if along_task else scale
        if not (np.linalg.norm(correction) <= 1e-10 * (length(dq) + self.kappa) and 0.0 <= moved <= 1.0):
            return dq, scale
        return dq + correction, moved

    def _result(self, dq, scale, status, active, limiting, multipliers, first: Optimum, second: Optimum) -> SNSResult:
        dq = np.array(dq, dtype=float)
        if status is not SNSStatus.INFEASIBLE:
            dq, scale = self._polish(dq, scale, active, status)
        iterations = 1 + len(first.working) + len(second.working)
        with np.errstate(over="ignore", invalid="ignore"):
            a_dot = self.A @ dq
            excess = np.maximum(self.b_min - a_dot, a_dot - self.b_max)
            inside = np.all(excess <= self.tol + 16 * np.finfo(float).eps * self.norms * length(dq))
        if status is not SNSStatus.INFEASIBLE and not (np.isfinite(dq).all() and inside):
            status, scale, multipliers, limiting = SNSStatus.INFEASIBLE, 0.0, None, ()  # never a silent violation
        if not np.isfinite(dq).all():
            dq = np.zeros_like(dq)
            a_dot = self.A @ dq
            excess = np.maximum(self.b_min - a_dot, a_dot - self.b_max)
        dq.flags.writeable = False
        if status is SNSStatus.RELAXED:
            residual = float(np.linalg.norm(self.J @ dq - self.xdot))
        else:
            residual = float(np.linalg.norm(self.J @ dq - scale * self.xdot))
        if status is SNSStatus.SINGULAR:
            scale = 0.0
            residual = float(np.linalg.norm(self.J @ dq))
        return SNSResult(
            dq=dq,
            scale=float(scale),
            status=status,
            active=active,
            iterations=iterations,
            task_rank=self.rank,
            max_violation=max(float(np.max(excess, initial=0.0)), 0.0),
            task_residual=residual,
            limiting=limiting if status is SNSStatus.SCALED else (),
            multipliers=multipliers if status in (SNSStatus.OK, SNSStatus.SCALED) else None,
            at_upper=at_upper(self.A, dq, self.b_min, self.b_max, active),
        )


def finished(greedy: SNSResult, arrays, options: SNSOptions) -> SNSResult:
    """``greedy`` (the loop's answer to the checked ``arrays``), or the exact answer where it is asked for or needed.

    The exact solve runs when ``options.optimal``, when the greedy answer is INFEASIBLE (0 outside some box:
    the exact solve tells an empty box set from a non-empty one), or when its task residual breaks the
    promise of ``numerics.TASK_TOL`` (OK and SCALED answers) and no ``damping`` was asked for (a damped answer
    departs from the direction by design). The C entry makes the same test (``misses_direction`` in
    ``_entry.c``).
    """
    J, xdot = arrays[0], arrays[1]
    if (
        options.optimal
        or greedy.status is SNSStatus.INFEASIBLE
        or (
            options.damping == 0.0
            and greedy.status in (SNSStatus.OK, SNSStatus.SCALED)
            and misses_direction(J, xdot, greedy.dq, greedy.scale, greedy.task_residual)
        )
    ):
        return solve(*arrays, options, greedy=greedy)
    return greedy


def solve(J, xdot, A, b_min, b_max, options: SNSOptions, greedy: SNSResult | None = None) -> SNSResult:
    """The exact answer (module docstring) to checked, coerced arguments; ``greedy``: a warm start.

    Where ``J``'s entries are so small that their squares underflow (below ``TINY_TASK``), ``J`` and ``xdot``
    are divided by a power of two first (exact: ``J dq = s xdot`` is the same equation); the task residual
    and the task multipliers ``y``, ``lam`` go back to ``J``'s units after. The C solve does the same.
    """
    largest = float(np.max(np.abs(J), initial=0.0))
    unit = math.ldexp(1.0, math.frexp(largest)[1]) if 0.0 < largest < TINY_TASK else 1.0  # J / unit: [0.5, 1)
    if unit != 1.0:
        J, xdot = J / unit, xdot / unit
        greedy = None if greedy is None else greedy._replace(task_residual=greedy.task_residual / unit)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        result = _Exact(J, xdot, A, b_min, b_max, options).run(greedy)
    if unit == 1.0:
        return result
    multipliers = result.multipliers
    if multipliers is not None:  # J^T y = (J / unit)^T (y unit): y = y' / unit, and lam alike
        y, v, t, lam, mu = multipliers.parts()
        multipliers = Multipliers.of(y / unit, v, t, lam / unit, mu)
    return result._replace(task_residual=result.task_residual * unit, multipliers=multipliers)
