"""Promise audit: ``sns_pin.solve`` in both modes against HiGHS, on adversarial random problems.

    python benchmarks/promise_audit.py --workers 2          # seeds 0..8999 (docs/benchmarks.md has the time)
    python benchmarks/promise_audit.py --quick              # seeds 0..599, a few seconds
    python benchmarks/promise_audit.py --json out/audit.json --list   # per-seed findings; every seed of a break

Each seed gives one problem (:func:`make_problem`: Gaussian rows in five kinds, ``seed % 8``, with row
lengths, boxes and task speeds over many orders of magnitude, boxes beside or without 0, one-sided, pinned
and zero rows), solved with ``SNSOptions()`` (greedy) and ``SNSOptions(optimal=True)``. Every answer is
checked against the README's "What the solver promises", with HiGHS (``scipy.optimize.linprog``, no
presolve, feasibility tolerances 1e-10, on unit rows) as the oracle:

* INFEASIBLE only when the boxes do not meet;
* otherwise every bound holds to ``tol_h + 16 eps |A_h| |dq|``, with ``tol_h`` the solver's own row
  tolerance at ``bound_tol = 1e-9`` (``tests/problems.bound_tolerance``), in the row's units;
* OK and SCALED: ``|J dq - s xdot| <= 1e-9 max(|s xdot|, |J|_F |dq| / sqrt(min(m, n)))``, ``0 <= s <= 1``,
  ``s <= s_LP`` (greedy) and ``s = s_LP`` (optimal, both to ``1e-9 s_LP + 1e-9``);
* RELAXED only when no scale in [0, 1] keeps the direction, and not OK or SCALED when none does;
* no NaN or infinity, and no exception;
* where some box excludes 0, paced recovery's lifted problem (:func:`sns_pin.solver.recovery.lifted`, every
  box holding 0) is OK or SCALED in the optimal mode (the report's last line; the JSON's ``lifted``).

Whether the boxes meet, or a scale keeps the direction, the oracle decides from elastic LPs (least largest
violation per unit row, per row unit and per ``tol_h``) and from their points, polished and checked in
floating point: they meet (a scale exists) where such a point holds every bound to 1% of its allowance, and
they do not where the least violation is beyond 10 ``tol_h`` and 1e-8 per unit row (and no point is within
10 allowances; no ``s_LP``, also of the boxes widened by ``tol_h``). A finding is *clear* when it stands
beyond the oracle's doubt: INFEASIBLE or RELAXED where such a point exists, OK or SCALED where the LPs say
no scale exists, a bound broken also against ``64 eps`` (the tests' allowance), a direction missed also by
the tests' size ``|J|_2 |dq|``, a scale above ``s_LP`` of the boxes widened by ``tol_h`` or (optimal) below
``s_LP`` of the boxes narrowed by it. Else it is *borderline*: the oracle cannot tell at the promise's own
tolerance. Whether INFEASIBLE's ``max_violation`` is the least one is reported apart, for information only:
HiGHS's least violation is not float-verified and the check is noisy.

Printed per mode: the statuses; per promise the clear and borderline findings and the kinds (``seed % 8``)
of the clear ones; the ratio of the longest to the shortest nonzero row length of the clear breaks'
problems (smallest, median); up to 5 example seeds per finding (``--list``: all). ``--json`` writes each
seed's kind, row-length ratio, the boxes' verdict and per mode its status, scale and findings, to compare
two runs. Times only for information; the exit code is 0 whatever the findings.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import traceback
import warnings
from collections import Counter
from dataclasses import dataclass
from functools import cached_property
from multiprocessing import Pool
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import sns_pin  # noqa: E402
from sns_pin import SNSOptions, SNSStatus  # noqa: E402
from sns_pin.solver.recovery import lifted, recovering_rows  # noqa: E402
from tests.problems import Problem, bound_tolerance, lp_scale  # noqa: E402

EPS = np.finfo(float).eps
#: HiGHS at the tolerances of ``tests/problems.box_violation`` (presolve misjudges very thin boxes).
HIGHS = {"presolve": False, "primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
MODES = {"greedy": SNSOptions(), "optimal": SNSOptions(optimal=True)}
KEPT = (SNSStatus.OK, SNSStatus.SCALED)

#: The table's rows: a finding's key and the promise it breaks.
PROMISES = {
    "infeasible": "INFEASIBLE only when the boxes do not meet",
    "bound": "every bound holds (not INFEASIBLE)",
    "direction": "J dq = s xdot (OK, SCALED)",
    "unit": "0 <= scale <= 1 (OK, SCALED)",
    "above": "scale <= s_LP (OK, SCALED)",
    "below": "scale = s_LP, not below (optimal mode)",
    "relaxed": "RELAXED only when no scale keeps the direction",
    "kept": "not OK/SCALED when no scale keeps the direction",
    "finite": "no NaN or infinity in the result",
    "raised": "solve returns (no exception)",
}
#: The informational check, not a promise break.
LEAST = "least"
LEAST_LABEL = "INFEASIBLE: max_violation above HiGHS's least"


# --- the problems -------------------------------------------------------------------------------------------
def _gaussian(rng: np.random.Generator, c: int, n: int) -> np.ndarray:
    """Kind 0: c x n standard normal rows."""
    return rng.standard_normal((c, n))


def _few_directions(rng: np.random.Generator, c: int, n: int) -> np.ndarray:
    """Kinds 1 and 5: rows combining 1 to n Gaussian directions (dependent rows)."""
    base = rng.standard_normal((int(rng.integers(1, n + 1)), n))
    return rng.standard_normal((c, base.shape[0])) @ base


def _copies(rng: np.random.Generator, c: int, n: int) -> np.ndarray:
    """Kinds 2 and 6: each row after the first, with probability 0.4, an earlier one times 1, -1, 2, 1e-3 or 1e3."""
    A = rng.standard_normal((c, n))
    for h in range(1, c):
        if rng.random() < 0.4:
            A[h] = A[rng.integers(0, h)] * rng.choice([1.0, -1.0, 2.0, 1e-3, 1e3])
    return A


def _scaled(rng: np.random.Generator, c: int, n: int) -> np.ndarray:
    """Kinds 3 and 7: row lengths scaled by 10^U(-8, 8)."""
    return rng.standard_normal((c, n)) * 10.0 ** rng.uniform(-8, 8, size=(c, 1))


def _joint_rows(rng: np.random.Generator, c: int, n: int) -> np.ndarray:
    """Kind 4: each row, with probability 0.5, a joint row (+1 or -1 on one joint)."""
    A = rng.standard_normal((c, n))
    for h in range(c):
        if rng.random() < 0.5:
            A[h] = 0.0
            A[h, rng.integers(0, n)] = rng.choice([1.0, -1.0])
    return A


ROWS = {0: _gaussian, 1: _few_directions, 2: _copies, 3: _scaled, 4: _joint_rows}


def make_problem(seed: int) -> Problem:
    """The seed's problem; its kind is ``seed % 8`` (rows: :data:`ROWS`, kind k + 4 as kind k for k >= 1).

    Big (``seed % 5 == 0``): 2 to 30 joints and 0 to 100 rows, else 2 to 9 and 0 to 19; 1 to min(n, 6) task
    rows, in 20% of the problems the last a multiple of the first; ``|xdot|`` about 10^U(-2, 2). Box widths
    10^U(-3, 1) |A_h|, centred within a width of 0 or (odd ``seed // 8``) of ``A x0``. Then, each in some
    problems: boxes moved 0.5 to 2 widths away from 0, boxes pinned within 1e-12 of ``A x0``, one-sided
    boxes, equality rows, zero rows (whose box may exclude 0).
    """
    rng = np.random.default_rng(seed)
    big = seed % 5 == 0
    n = int(rng.integers(2, 31 if big else 10))
    m = int(rng.integers(1, min(n, 6) + 1))
    c = int(rng.integers(0, 101 if big else 20))
    J = rng.standard_normal((m, n))
    if rng.random() < 0.2 and m > 1:  # rank deficient
        J[-1] = J[0] * rng.uniform(-2, 2)
    xdot = rng.standard_normal(m) * 10 ** rng.uniform(-2, 2)
    family = f"kind {seed % 8}"
    if c == 0:
        return Problem(family, J, xdot, np.zeros((0, n)), np.zeros(0), np.zeros(0))
    kind = seed % 8
    A = ROWS[kind - 4 if kind > 4 else kind](rng, c, n)
    width = 10 ** rng.uniform(-3, 1, size=c) * np.linalg.norm(A, axis=1)
    centre = rng.uniform(-1, 1, size=c) * width
    if (seed // 8) % 2:  # around some feasible point
        x0 = rng.standard_normal(n) * 10 ** rng.uniform(-2, 1)
        centre = A @ x0 + rng.uniform(-0.5, 0.5, size=c) * width
    if rng.random() < 0.5:  # boxes that exclude 0
        shift = rng.random(c) < rng.uniform(0, 0.5)
        centre = np.where(shift, centre + np.sign(centre + 1e-300) * width * rng.uniform(0.5, 2, c), centre)
    lo, hi = centre - width / 2, centre + width / 2
    if rng.random() < 0.3:  # some rows pinned at the values of one point
        v = A @ (rng.standard_normal(n) * 0.1)
        pin = rng.random(c) < 0.3
        lo = np.where(pin, v - rng.random(c) * 1e-12 * np.abs(v), lo)
        hi = np.where(pin, np.maximum(v, lo), hi)
    if rng.random() < 0.3:  # one-sided
        lo = np.where(rng.random(c) < 0.3, -np.inf, lo)
        hi = np.where(rng.random(c) < 0.3, np.inf, hi)
    if rng.random() < 0.2:  # equality rows
        hi = np.where((rng.random(c) < 0.2) & np.isfinite(lo), lo, hi)
    if rng.random() < 0.2:  # zero rows
        A[rng.random(c) < 0.1] = 0.0
    return Problem(family, J, xdot, A, lo, hi)


# --- the oracle -----------------------------------------------------------------------------------------------
def excess(problem: Problem, dq: np.ndarray) -> np.ndarray:
    """Per row, ``A_h dq``'s distance beyond its box (negative inside), in the row's units."""
    with np.errstate(invalid="ignore", over="ignore"):
        a = problem.A @ dq
        return np.maximum(problem.b_min - a, a - problem.b_max)


def ratio(problem: Problem, dq: np.ndarray, tol: np.ndarray, rounding: float = 16) -> float:
    """``max_h excess_h / (tol_h + rounding eps |A_h| |dq|)``: at most 1 when every bound holds to the promise."""
    if problem.A.shape[0] == 0:
        return -np.inf
    e = excess(problem, dq)
    allow = tol + rounding * EPS * np.linalg.norm(problem.A, axis=1) * np.linalg.norm(dq)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(e <= 0.0, e / np.maximum(allow, 1e-300), np.where(allow > 0, e / allow, np.inf))
    return float(np.max(r))


def _linprog(cost, A_ub, b_ub, A_eq, b_eq, bounds):
    """HiGHS at :data:`HIGHS`, the rows of infinite ``b_ub`` left out."""
    finite = np.isfinite(b_ub)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return linprog(
            cost,
            A_ub=A_ub[finite] if finite.any() else None,
            b_ub=b_ub[finite] if finite.any() else None,
            A_eq=A_eq,
            b_eq=b_eq,
            bounds=bounds,
            method="highs",
            options=HIGHS,
        )


def elastic(G: np.ndarray, lo: np.ndarray, hi: np.ndarray, weights: np.ndarray, bounds: list) -> tuple:
    """``min t : lo - weights t <= G z <= hi + weights t, t >= 0``; ``(t, z)``, ``(nan, None)`` if HiGHS fails."""
    k = G.shape[1]
    column = weights[:, None]
    A_ub = np.vstack([np.hstack([G, -column]), np.hstack([-G, -column])])
    cost = np.zeros(k + 1)
    cost[-1] = 1.0
    result = _linprog(cost, A_ub, np.concatenate([hi, -lo]), None, None, [*bounds, (0.0, None)])
    if result.status != 0:
        return math.nan, None
    return float(result.x[-1]), result.x[:k]


def polish(problem: Problem, dq: np.ndarray, basis: np.ndarray, rounds: int = 3) -> np.ndarray:
    """The least change of ``dq`` in span(basis) putting each row beyond, or within 1e-9 of, a bound on it."""
    A, lo, hi = problem.A, problem.b_min, problem.b_max
    norms = np.linalg.norm(A, axis=1)
    size = max(np.linalg.norm(dq), 1e-300)
    for _ in range(rounds):
        a = A @ dq
        near = 1e-9 * norms * size
        rows = np.flatnonzero((norms > 0) & ((a > hi - near) | (a < lo + near)))
        if rows.size == 0 or basis.shape[1] == 0:
            break
        unit = A[rows] / norms[rows, None]
        change = (np.clip(a[rows], lo[rows], hi[rows]) - a[rows]) / norms[rows]
        dq = dq + basis @ np.linalg.lstsq(unit @ basis, change, rcond=1e-12)[0]
    return dq


@dataclass(frozen=True)
class Boxes:
    """Whether the boxes meet: HiGHS's least largest violations and the best float point of their LPs."""

    unit: float  #: least violation per unit row, in units of dq
    raw: float  #: least violation in the rows' own units (that of ``max_violation``)
    raw_verified: float  #: the largest violation, in floats, of the point of ``raw``'s LP
    tol: float  #: least violation in units of ``tol_h``
    witness: float  #: the best float point's :func:`ratio`
    witness_exact: float  #: its ratio without the rounding allowance

    @property
    def verdict(self) -> str:
        """``meet``, ``apart`` (beyond doubt) or ``border``."""
        if self.witness <= 0.01:
            return "meet"
        tol = self.tol if not math.isnan(self.tol) else (np.inf if self.unit > 1e-3 else 0.0)
        return "apart" if tol > 10 and self.unit > 1e-8 and self.witness > 10 else "border"


@dataclass(frozen=True)
class Keeping:
    """Whether a scale keeps the direction: elastic LPs over ``dq = s d0 + N w``, ``0 <= s <= 1``."""

    unit: float  #: least violation per unit row, in units of dq
    tol: float  #: least violation in units of ``tol_h``
    witness: float  #: the best float point's :func:`ratio`
    witness_scale: float  #: its scale


class Oracle:
    """HiGHS's answers on one problem; rows normalised to unit length and bounds to the problem's size."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        J, xdot, A, lo, hi = problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max
        self.tol = bound_tolerance(problem)
        self.norms = np.linalg.norm(A, axis=1)
        self.nz = nz = self.norms > 0
        self.hat = A[nz] / self.norms[nz, None]
        self.lo_n, self.hi_n = lo[nz] / self.norms[nz], hi[nz] / self.norms[nz]
        reach = np.abs(np.concatenate([self.lo_n, self.hi_n]))
        reach = reach[np.isfinite(reach) & (reach > 0)]
        u, sig, vt = np.linalg.svd(J, full_matrices=True)
        rank = int(np.count_nonzero(sig > 1e-10 * sig[0])) if sig[0] > 0 else 0
        U, V = u[:, :rank], vt[:rank].T
        self.N = vt[rank:].T
        task = U @ (U.T @ xdot)  # xdot's part in range(J)
        self.d0 = V @ ((U.T @ task) / sig[:rank])  # J^# xdot
        self.kappa = max(np.linalg.norm(self.d0), float(np.median(reach)) if reach.size else 0.0) or 1.0
        self.zero_excess = float(np.max(np.maximum(lo[~nz], -hi[~nz]), initial=-np.inf))  # > 0: 0 outside

    def _zero_rows_tol(self) -> float:
        """The zero rows' constant violation in units of ``tol_h``."""
        zero = ~self.nz
        violation = np.maximum(self.problem.b_min[zero], -self.problem.b_max[zero])
        return float(np.max(violation / np.maximum(self.tol[zero], 1e-300)))

    def _best(self, points: list, basis: np.ndarray, scale=None) -> tuple:
        """The point of least :func:`ratio` among ``points`` and their polished versions, its ratio first."""
        best, best_dq = np.inf, None
        for dq in points:
            for d in (dq, polish(self.problem, dq, basis)):
                if scale is not None and not (-1e-12 <= scale(d) <= 1 + 1e-12):
                    continue
                r = ratio(self.problem, d, self.tol)
                if r < best:
                    best, best_dq = r, d
        return best, best_dq

    def boxes(self) -> Boxes:
        """The least violations of the boxes (weights 1 per unit row, 1 per row unit, ``tol_h``) and the witness."""
        problem, k = self.problem, self.kappa
        n = problem.A.shape[1]
        if self.hat.shape[0] == 0:
            r0 = ratio(problem, np.zeros(n), self.tol)
            ze = max(self.zero_excess, 0.0)
            return Boxes(np.inf if ze > 0 else 0.0, ze, ze, max(r0, 0.0), r0, r0)
        G, lo, hi = self.hat, self.lo_n / k, self.hi_n / k
        free = [(None, None)] * n
        points = []
        t, z = elastic(G, lo, hi, np.ones(G.shape[0]), free)
        unit = t * k
        if z is not None:
            points.append(z * k)
        norms = self.norms[self.nz]
        mu = float(np.median(norms))
        t, z = elastic(G, lo, hi, mu / norms, free)
        raw, raw_verified = t * mu * k, math.nan
        if z is not None:
            points.append(z * k)
            raw_verified = max(float(np.max(excess(problem, z * k), initial=0.0)), 0.0)
        tau = self.tol[self.nz] / norms / k
        tm = float(np.median(tau[tau > 0])) if np.any(tau > 0) else 1.0
        t, z = elastic(G, lo, hi, tau / tm, free)
        tol = t / tm
        if z is not None:
            points.append(z * k)
        witness, best_dq = self._best(points, np.eye(n))
        if self.zero_excess > 0.0:  # a zero row excludes 0: its violation is constant
            unit, raw, tol = np.inf, max(raw, self.zero_excess), max(tol, self._zero_rows_tol())
        exact = ratio(problem, best_dq, self.tol, 0) if best_dq is not None else np.inf
        return Boxes(unit, raw, raw_verified, tol, witness, exact)

    @cached_property
    def keeping(self) -> Keeping:
        problem, k, d0 = self.problem, self.kappa, self.d0
        if self.hat.shape[0] == 0:
            r0 = ratio(problem, d0, self.tol)
            return Keeping(np.inf if self.zero_excess > 0 else 0.0, max(r0, 0.0), r0, 1.0)
        G = np.hstack([(self.hat @ d0 / k)[:, None], self.hat @ self.N])
        lo, hi = self.lo_n / k, self.hi_n / k
        bounds = [(0.0, 1.0)] + [(None, None)] * self.N.shape[1]
        points = []
        t, z = elastic(G, lo, hi, np.ones(G.shape[0]), bounds)
        unit = t * k
        if z is not None:
            points.append(z)
        tau = self.tol[self.nz] / self.norms[self.nz] / k
        tm = float(np.median(tau[tau > 0])) if np.any(tau > 0) else 1.0
        t, z = elastic(G, lo, hi, tau / tm, bounds)
        tol = t / tm
        if z is not None:
            points.append(z)
        has_d0 = np.linalg.norm(d0) > 0
        basis = np.hstack([d0[:, None] / max(np.linalg.norm(d0), 1e-300), self.N]) if has_d0 else self.N

        def scale(dq: np.ndarray) -> float:
            return float(dq @ d0 / max(d0 @ d0, 1e-300)) if has_d0 else 0.0

        witness, best_dq = self._best([z[0] * d0 + k * (self.N @ z[1:]) for z in points], basis, scale)
        if self.zero_excess > 0.0:
            unit, tol = np.inf, max(tol, self._zero_rows_tol())
        return Keeping(unit, tol, witness, scale(best_dq) if best_dq is not None else math.nan)

    def lp_scale(self, widen: np.ndarray | float = 0.0) -> float | None:
        """``tests/problems.lp_scale(tight=True)`` on the nonzero rows, boxes widened by ``widen``; None: no s."""
        problem, nz = self.problem, self.nz
        widen = np.broadcast_to(np.asarray(widen, dtype=float), self.tol.shape)
        if np.any(np.maximum(problem.b_min[~nz] - widen[~nz], -(problem.b_max[~nz] + widen[~nz])) > 0.0):
            return None  # a zero row whose (widened) box excludes 0
        rows = Problem(problem.family, problem.J, problem.xdot, problem.A[nz], problem.b_min[nz], problem.b_max[nz])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return lp_scale(rows, widen[nz], tight=True)

    @cached_property
    def s_lp(self) -> float | None:
        """The LP's largest scale; None where no velocity keeps the direction."""
        return self.lp_scale()

    @cached_property
    def s_lp_wide(self) -> float | None:
        """``s_LP`` of the boxes widened by ``tol_h``."""
        return self.lp_scale(self.tol)

    @cached_property
    def s_lp_narrow(self) -> float | None:
        """``s_LP`` of the boxes narrowed by ``tol_h`` (by at most 0.49 of their width)."""
        width = self.problem.b_max - self.problem.b_min
        return self.lp_scale(-np.minimum(self.tol, 0.49 * np.where(np.isfinite(width), width, np.inf)))

    def keeps_direction(self) -> str:
        """``exists``, ``none`` (beyond doubt) or ``border``: whether some scale keeps the direction."""
        keeping = self.keeping
        if keeping.witness <= 0.01:
            return "exists"
        if keeping.tol > 10 and keeping.unit > 1e-8 and self.s_lp is None and self.s_lp_wide is None:
            return "none"
        return "border"


# --- the checks -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Answer:
    """One ``solve`` result, measured: bound ratios (:func:`ratio`, 16 and 64 eps) and the task's residual."""

    status: SNSStatus
    scale: float
    max_violation: float
    finite: bool
    bound: float
    bound64: float
    residual: float  #: ``|J dq - s xdot|`` (OK and SCALED)
    size: float  #: the promise's ``max(|s xdot|, |J|_F |dq| / sqrt(min(m, n)))``
    size_tests: float  #: the tests' ``max(|s xdot|, |J|_2 |dq|)``

    @classmethod
    def of(cls, problem: Problem, tol: np.ndarray, result) -> Answer:
        J, xdot = problem.J, problem.xdot
        dq, s = np.asarray(result.dq, dtype=float), float(result.scale)
        finite = bool(np.isfinite(dq).all() and np.isfinite([s, result.max_violation, result.task_residual]).all())
        residual = size = size_tests = math.nan
        if result.status in KEPT:
            residual = float(np.linalg.norm(J @ dq - s * xdot))
            size = max(s * np.linalg.norm(xdot), np.linalg.norm(J) * np.linalg.norm(dq) / np.sqrt(min(J.shape)))
            size_tests = max(np.linalg.norm(s * xdot), np.linalg.norm(J, 2) * np.linalg.norm(dq))
        bound = ratio(problem, dq, tol) if finite else math.nan
        bound64 = ratio(problem, dq, tol, 64) if finite else math.nan
        return cls(result.status, s, float(result.max_violation), finite, bound, bound64, residual, size, size_tests)


def findings(oracle: Oracle, boxes: Boxes, answer: Answer, mode: str) -> list[tuple[str, bool, str]]:
    """``(promise key, clear, detail)`` for each promise the answer breaks, and the informational check."""
    out = []
    verdict, st = boxes.verdict, answer.status
    if not answer.finite:
        out.append(("finite", True, ""))
    if st is SNSStatus.INFEASIBLE:
        if verdict != "apart":
            out.append(
                (
                    "infeasible",
                    verdict == "meet",
                    f"witness ratio {boxes.witness:.2g} (exact {boxes.witness_exact:.2g}), least violation"
                    f" {boxes.unit:.2g} per unit row, {boxes.tol:.2g} tol_h",
                )
            )
        if verdict != "meet" and answer.max_violation > boxes.raw * (1 + 1e-8) + 1e-12:
            rel = answer.max_violation / max(boxes.raw_verified, 1e-300) - 1
            out.append(
                (
                    LEAST,
                    rel > 1e-6,
                    f"max_violation {answer.max_violation:.6g}, HiGHS {boxes.raw:.6g}"
                    f" (verified {boxes.raw_verified:.6g}), {rel:+.2g} relative to the verified",
                )
            )
        return out
    if answer.bound > 1:
        out.append(
            (
                "bound",
                answer.bound64 > 1,
                f"{st.name} excess / (tol + 16 eps) {answer.bound:.3g} (64 eps: {answer.bound64:.3g}), boxes {verdict}",
            )
        )
    if st in KEPT:
        s, s_lp = answer.scale, oracle.s_lp
        if not (0.0 <= s <= 1.0):
            out.append(("unit", True, f"s = {s}"))
        if not answer.residual <= 1e-9 * answer.size:
            clear = not answer.residual <= 1e-9 * answer.size_tests + 1e-300
            out.append(("direction", clear, f"residual / size {answer.residual / max(answer.size, 1e-300):.3g}"))
        keeps = oracle.keeps_direction()
        if keeps == "none":
            out.append(("kept", True, f"{st.name} s = {s}, least violation {oracle.keeping.tol:.3g} tol_h"))
        elif s_lp is None:
            out.append(
                (
                    "kept",
                    False,
                    f"{st.name} s = {s}, s_LP none (widened {oracle.s_lp_wide}), witness ratio"
                    f" {oracle.keeping.witness:.3g}, least violation {oracle.keeping.tol:.3g} tol_h",
                )
            )
        else:
            over = s > s_lp + 1e-9 * s_lp + 1e-9 if mode == "optimal" else s > s_lp + 1e-9
            if over:
                wide = oracle.s_lp_wide
                clear = wide is None or s > wide + 1e-9 * wide + 1e-9
                out.append(("above", clear, f"{st.name} s = {s:.12g}, s_LP {s_lp:.12g} (widened {wide})"))
            if mode == "optimal" and s < s_lp - 1e-9 * s_lp - 1e-9:
                narrow = oracle.s_lp_narrow
                clear = narrow is not None and s < narrow - 1e-9 * narrow - 1e-9
                out.append(("below", clear, f"{st.name} s = {s:.12g}, s_LP {s_lp:.12g} (narrowed {narrow})"))
    if st is SNSStatus.RELAXED:
        keeps = oracle.keeps_direction()
        if keeps == "exists":
            keeping = oracle.keeping
            detail = f"witness ratio {keeping.witness:.2g} at s = {keeping.witness_scale:.3g}, s_LP {oracle.s_lp}"
            out.append(("relaxed", True, detail))
        elif oracle.s_lp is not None:
            out.append(("relaxed", False, f"s_LP {oracle.s_lp}, witness ratio {oracle.keeping.witness:.3g}"))
    return out


def audit(seed: int) -> dict:
    """One seed's record: its kind, row-length ratio, the boxes' verdict, and per mode status and findings."""
    problem = make_problem(seed)
    oracle = Oracle(problem)
    boxes = oracle.boxes()
    lengths = oracle.norms[oracle.nz]
    record = {
        "seed": seed,
        "kind": seed % 8,
        "big": seed % 5 == 0,
        "row_length_ratio": float(lengths.max() / lengths.min()) if lengths.size else None,
        "boxes": boxes.verdict,
    }
    rows = recovering_rows(problem.b_min, problem.b_max)
    if rows.size and np.all(problem.b_min <= problem.b_max):  # paced recovery's lifted problem: boxes hold 0
        pace = sns_pin.solve(*lifted(problem.A, problem.b_min, problem.b_max, rows), options=MODES["optimal"])
        record["lifted"] = pace.status.name
    for mode, options in MODES.items():
        args = (problem.J, problem.xdot, problem.A, problem.b_min, problem.b_max)
        try:
            answer = Answer.of(problem, oracle.tol, sns_pin.solve(*args, options=options))
        except Exception as exc:  # a raise is itself a finding
            status, scale = "RAISED", None
            found = [("raised", True, traceback.format_exception_only(exc)[-1].strip())]
        else:
            status, scale = answer.status.name, answer.scale if math.isfinite(answer.scale) else None
            found = findings(oracle, boxes, answer, mode)
        record[mode] = {
            "status": status,
            "scale": scale,
            "findings": [{"promise": key, "clear": clear, "detail": detail} for key, clear, detail in found],
        }
    return record


# --- the report -------------------------------------------------------------------------------------------------
def _kinds(records: list[dict]) -> str:
    """``kind: count`` of the records, and how many are big; ``-`` for none."""
    if not records:
        return "-"
    kinds = Counter(r["kind"] for r in records)
    return ", ".join(f"{k}: {kinds[k]}" for k in sorted(kinds)) + f" (big {sum(r['big'] for r in records)})"


def _examples(label: str, items: list[tuple[dict, str]], listing: bool) -> None:
    """Up to 5 seeds of a kind of finding (all with ``listing``), each with its detail."""
    shown = items if listing else items[:5]
    count = f"{len(items)} seed{'s' if len(items) > 1 else ''}"
    print(f"  {label}: {count}{'' if len(shown) == len(items) else ', the first 5'}")
    for record, detail in shown:
        print(f"    seed {record['seed']:5d} (kind {record['kind']}): {detail}")


def report(records: list[dict], mode: str, listing: bool) -> None:
    """The mode's table of promises, the row-length ratios of its clear breaks and examples."""
    statuses = Counter(r[mode]["status"] for r in records)
    print(f"\n== {mode}: {', '.join(f'{s} {c}' for s, c in statuses.most_common())}")
    found: dict[tuple[str, bool], list[tuple[dict, str]]] = {}
    for r in records:
        for finding in r[mode]["findings"]:
            found.setdefault((finding["promise"], finding["clear"]), []).append((r, finding["detail"]))
    print(f"{'promise':48} {'clear':>6} {'border':>6}  kinds of the clear breaks (seed % 8: seeds)")
    for key, label in PROMISES.items():
        clear, border = found.get((key, True), []), found.get((key, False), [])
        print(f"{label:48} {len(clear):6d} {len(border):6d}  {_kinds([r for r, _ in clear])}")
    above, close = found.get((LEAST, True), []), found.get((LEAST, False), [])
    print(
        f"informational, not a promise: {LEAST_LABEL}: {len(above)} by more than 1e-6 of a float-verified"
        f" HiGHS point, {len(close)} within; kinds {_kinds([r for r, _ in above + close])}"
    )
    print("clear breaks, longest / shortest nonzero row length of their problems:")
    for key, label in PROMISES.items():
        ratios = [r["row_length_ratio"] for r, _ in found.get((key, True), []) if r["row_length_ratio"] is not None]
        if ratios:
            print(f"  {label:46} smallest {min(ratios):8.2g}  median {np.median(ratios):8.2g}")
    print("examples:")
    for key, label in PROMISES.items():
        for clear in (True, False):
            if (key, clear) in found:
                _examples(f"{'clear' if clear else 'borderline'}: {label}", found[(key, clear)], listing)
    for clear, how in ((True, "more than 1e-6 above a verified point"), (False, "at most 1e-6 above")):
        if (LEAST, clear) in found:
            _examples(f"informational: {LEAST_LABEL}, {how}", found[(LEAST, clear)], listing)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="600 seeds")
    parser.add_argument("--seeds", type=int, help="seeds 0..N-1 (default 9000, --quick 600)")
    parser.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    parser.add_argument("--json", type=Path, help="also write the per-seed findings here")
    parser.add_argument("--list", action="store_true", help="every seed of each finding, not the first 5")
    args = parser.parse_args()
    seeds = range(args.seeds if args.seeds is not None else 600 if args.quick else 9000)
    start = time.perf_counter()
    if args.workers > 1:
        with Pool(args.workers) as pool:
            records = pool.map(audit, seeds, chunksize=20)
    else:
        records = [audit(seed) for seed in seeds]
    elapsed = time.perf_counter() - start
    verdicts = Counter(r["boxes"] for r in records)
    print(
        f"{len(records)} seeds in {elapsed:.1f} s ({args.workers} worker{'s' if args.workers > 1 else ''});"
        f" boxes (HiGHS): meet {verdicts['meet']}, apart {verdicts['apart']}, border {verdicts['border']}"
    )
    for mode in MODES:
        report(records, mode, args.list)
    paced = [r for r in records if "lifted" in r]
    wrong = [r["seed"] for r in paced if SNSStatus[r["lifted"]] not in KEPT]
    print(
        f"\npaced recovery's lifted problems (sns_pin.solver.recovery.lifted; every box holds 0), optimal mode:"
        f" {len(paced)}, not OK or SCALED {len(wrong)}{': seeds ' + str(wrong[:20]) if wrong else ''}"
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        promises = {**PROMISES, LEAST: f"informational: {LEAST_LABEL}"}
        args.json.write_text(json.dumps({"seeds": len(records), "promises": promises, "records": records}, indent=1))


if __name__ == "__main__":
    main()
