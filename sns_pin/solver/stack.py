r"""A stack of prioritised tasks under one set of hard bounds: :func:`solve_stack`.

Level 1 is :func:`sns_pin.solve` itself. Level ``k`` is solved in what the levels above leave free: with
``Z`` an orthonormal basis of the null space of their Jacobians and ``dq`` the answer so far,

.. math::

    \dot q = \dot q_{k-1} + Z w, \qquad J_k Z w = s_k \dot x_k - J_k \dot q_{k-1}, \qquad
    b_{min} - A \dot q_{k-1} \le A Z w \le b_{max} - A \dot q_{k-1},

so that ``J_i dq`` of every level above keeps its value whatever ``w`` is. The unscaled part is moved into
the boxes: with ``w_0 = -(J_k Z)^# J_k dq_{k-1}`` (it cancels the motion the levels above give level
``k``) and ``w = w_0 + u``, the level's problem is the single-task one, ``J_k Z u = s_k xdot_k`` in boxes
shifted by ``A Z w_0``, which need not hold 0: the complete solver takes them (docs/solver.md, "A stack
of tasks"). Its scale is the largest the loop finds given the levels above, and with
``SNSOptions(optimal=True)`` the lexicographic optimum.

Where ``J_k dq_{k-1}`` has a part outside the range of ``J_k Z`` (the level conflicts with those above),
no ``s_k`` keeps its direction unless one value of ``s_k`` happens to: then that one is the level's
scale (a level that repeats a higher one gets its scale). Otherwise the level is SINGULAR: scale 0, and
``u`` is the solver's answer to the part of ``xdot_k`` that is reachable.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from sns_pin.exceptions import InputError
from sns_pin.solver.inputs import coerced, raise_fault
from sns_pin.solver.numerics import ROUNDING, box_sizes, row_lengths, row_tolerances, value_fault
from sns_pin.solver.result import DEFAULT_OPTIONS, SNSOptions, SNSStatus
from sns_pin.solver.sns import solve

try:
    from sns_pin.solver._entry import bind_stack as _bind_stack
    from sns_pin.solver._entry import stack as _stack
except ImportError:  # built without a C compiler (or an older build): the numpy reference below
    _bind_stack = _stack = None

#: ``|part outside range(J_k Z)| <= RANGE_TOL * max(|xdot_k|, |J_k dq_{k-1}|)`` counts as none: well
#: below the 1e-9 relative promise on the levels' directions.
RANGE_TOL = 1e-10
#: A level is OK or SCALED only where ``|J_k dq - s_k xdot_k| <= DIRECTION_TOL (|xdot_k| + |J_k| |dq|)``.
DIRECTION_TOL = 1e-9
_MET = (SNSStatus.OK, SNSStatus.SCALED)
#: A row with ``|A_h Z| <= FREE_ROW_TOL |A_h|`` lies in the span of the levels above (rounding apart).
FREE_ROW_TOL = 1e-12


class StackResult(NamedTuple):
    """Answer of :func:`solve_stack`, with what each level achieves.

    Attributes:
        dq: Joint velocity (or acceleration), shape (n,), in the units of the Jacobians' columns. Read-only.
        scales: Each level's scale ``s_k`` in [0, 1], highest priority first.
        statuses: Each level's :class:`SNSStatus`; a level is OK or SCALED only where
            ``J_k dq = s_k xdot_k`` holds.
        active: Each level's saturated rows of ``A``, in the order they entered.
        iterations: SNS passes over all levels.
        max_violation: Largest bound violation of ``A dq`` over all rows, in the row's own units.
        residuals: Each level's ``|J_k dq - s_k xdot_k|_2``, in its task units.
    """

    dq: np.ndarray
    scales: tuple[float, ...]
    statuses: tuple[SNSStatus, ...]
    active: tuple[tuple[int, ...], ...]
    iterations: int
    max_violation: float
    residuals: tuple[float, ...]

    @property
    def ddq(self) -> np.ndarray:
        """``dq`` read as a joint acceleration (a stack at the acceleration level). The same array."""
        return self.dq

    @property
    def feasible(self) -> bool:
        """True when every bound holds (no level is INFEASIBLE)."""
        return SNSStatus.INFEASIBLE not in self.statuses


class _Level(NamedTuple):
    """What one level's solve gives: its status, scale, the answer so far, saturated rows and passes; kept:
    no answer of the level's held the boxes (the answer above stays)."""

    status: SNSStatus
    scale: float
    dq: np.ndarray
    active: tuple[int, ...]
    iterations: int
    kept: bool = False


SOLVE_STACK_DOC = r"""Joint velocity that tracks each level as far as the bounds and the levels above allow.

Args:
    levels: A sequence of ``(J_k, xdot_k)``, highest priority first: Jacobians of shape (m_k, n) and
        task velocities (m_k,) (or, at the acceleration level, the joint-driven task accelerations).
    A: Constraint rows, shape (c, n), hard bounds of equal priority over every level.
    b_min, b_max: Bounds of ``A dq``, shape (c,); ``-inf`` / ``+inf`` = none. They need not hold 0.
    options: :class:`SNSOptions` of every level's solve; None: the defaults.
    rest: Optional (n,): where the motion left free by every level goes, ``dq`` being the nearest to it
        in that null space as far as the boxes allow (the acceleration level's null-space damping,
        ``-K_N dq``); None: the least change. It enters the last level's solve, so a single level with a
        rest may get another (locally maximal) greedy scale than solve() alone; the optimal mode's is
        the same.

Returns:
    The immutable :class:`StackResult`. Level 1 is ``solve(J_1, xdot_1, A, b_min, b_max)`` (one level
    and no ``rest``: the same ``dq``, bit for bit); no lower level changes ``J_i dq`` of a level above.
    Every bound holds whenever the boxes hold some velocity (as for :func:`sns_pin.solve`); when they
    do not, level 1 is INFEASIBLE and the levels below are not served (INFEASIBLE, scale 0).

Raises:
    InputError: An argument of a wrong shape or holding what solve() refuses (NaN, an infinity outside
        the boxes, entries beyond 1e100), named ``levels[k].J`` or ``levels[k].xdot`` for a level's.
    TypeError: ``levels`` is not a non-empty sequence of pairs, or ``options`` is not an SNSOptions.
"""
_SIGNATURE = "solve_stack(levels, A, b_min, b_max, *, options=None, rest=None)\n--\n\n"


def _solve_stack(levels, A, b_min, b_max, options, rest) -> StackResult:
    """:func:`solve_stack` for what the C entry does not answer (a single level without rest, arrays to convert,
    the errors that name an argument), and without the C extension."""
    if options is not None and not isinstance(options, SNSOptions):
        raise TypeError(f"solve_stack(): options must be an SNSOptions or None, got {options!r}")
    options = DEFAULT_OPTIONS if options is None else options
    one = type(levels) in (list, tuple) and len(levels) == 1 and rest is None
    if one and type(levels[0]) in (list, tuple) and len(levels[0]) == 2:  # solve() checks the arrays itself
        return _one_level(*levels[0], A, b_min, b_max, options)
    checked = _levels(levels, A, b_min, b_max)
    A, b_min, b_max = checked[0][2:]
    rest = None if rest is None else _rest(rest, A.shape[1])
    if len(checked) == 1 and rest is None:
        return _one_level(*checked[0][:2], A, b_min, b_max, options)
    if _stack is None:
        return reference(checked, options, rest)
    answer = _stack([arrays[:2] for arrays in checked], A, b_min, b_max, options, rest)
    if type(answer) is StackResult:
        return answer
    _one_level(*checked[0], options)  # level 1's values: the InputError of solve(), naming the level
    raise RuntimeError(f"sns_pin.solver._entry.stack refused converted arguments: {answer!r}")


if _bind_stack is not None:
    solve_stack = _bind_stack(StackResult, _solve_stack, _SIGNATURE + SOLVE_STACK_DOC)
else:

    def solve_stack(levels, A, b_min, b_max, *, options: SNSOptions | None = None, rest=None) -> StackResult:
        return _solve_stack(levels, A, b_min, b_max, options, rest)

    solve_stack.__doc__ = SOLVE_STACK_DOC


def _one_level(J, xdot, A, b_min, b_max, options: SNSOptions) -> StackResult:
    """A single level without rest: :func:`sns_pin.solve` itself, its errors naming the level."""
    try:
        one = solve(J, xdot, A, b_min, b_max, options=options)
    except InputError as error:
        raise _named(error, 0) from None
    return StackResult(
        one.dq, (one.scale,), (one.status,), (one.active,), one.iterations, one.max_violation, (one.task_residual,)
    )


def reference(checked, options: SNSOptions, rest) -> StackResult:
    """The stack in numpy (what the C stack of ``_entry.c`` and ``_stack.c`` computes, to rounding): ``checked``
    the levels as :func:`_levels` gives them, ``rest`` None or checked."""
    A, b_min, b_max = checked[0][2:]
    n, count = A.shape[1], len(checked)
    done: list[_Level] = []
    dq, basis = np.zeros(n), None  # basis None: the whole space (no level above)
    for k, (J, xdot, *_) in enumerate(checked):
        last_rest = rest if k == count - 1 else None
        if done and done[0].status is SNSStatus.INFEASIBLE:  # no velocity holds the bounds: serve none below
            done.append(_Level(SNSStatus.INFEASIBLE, 0.0, dq, (), 0))
            continue
        if k == 0:  # level 1 as solve() gives it, also where rest follows
            result = solve(J, xdot, A, b_min, b_max, options=options)
            alone = _Level(result.status, result.scale, result.dq, result.active, result.iterations)
            if last_rest is None or result.status is SNSStatus.INFEASIBLE:  # no boxes to move rest in
                done.append(alone)
                dq, basis = result.dq, _null_basis(J, np.eye(n), options.rank_tol)[1]
                continue
        level, basis = _lower_level(J, xdot, A, b_min, b_max, dq, basis, last_rest, options)
        if k == 0 and level.kept:  # level 1 with rest that no answer holds: solve()'s own
            level = alone._replace(active=level.active)
        done.append(level)
        dq = level.dq
    return _result(checked, A, b_min, b_max, done, options)


def _lower_level(J, xdot, A, b_min, b_max, dq, basis, rest, options) -> tuple[_Level, np.ndarray]:
    """Level ``k`` in the null space ``basis`` (n, r) of the levels above, from their answer ``dq``;
    returns it and the basis left for the levels below."""
    n = A.shape[1]
    basis = np.eye(n) if basis is None else basis
    drift = J @ dq  # what the levels above already give this level
    (range_basis, null_basis), pinv, JZ = _null_basis(J, basis, options.rank_tol, pinv=True)
    outside_x = xdot - range_basis @ (range_basis.T @ xdot)
    outside_d = drift - range_basis @ (range_basis.T @ drift)
    tol = RANGE_TOL * max(np.linalg.norm(xdot), np.linalg.norm(drift), np.finfo(float).tiny)
    target, fixed = xdot, None  # fixed: the one scale that keeps the direction, where only one does
    if np.linalg.norm(outside_d) > tol or np.linalg.norm(outside_x) > tol:
        fixed = _only_scale(outside_x, outside_d, tol)
        if fixed is not None:
            target = np.zeros_like(xdot)
    offset = pinv(-drift if fixed is None else fixed * xdot - drift)
    base = dq + basis @ offset
    # a rank-deficient level's task in the coordinates of the range of J_k Z; a part of xdot_k outside it is out
    # of reach
    singular = fixed is None and np.linalg.norm(outside_x) > options.rank_tol * max(np.linalg.norm(xdot), 1e-300)
    if 0 < range_basis.shape[1] < J.shape[0]:
        target = range_basis.T @ target
    if rest is not None:  # the self-motion left free by every level: that of rest
        free = basis @ null_basis
        base = base + free @ (free.T @ (rest - base))
    inner, kept = None, False
    if basis.shape[1]:  # else no freedom is left
        inner, answer = _inner_solve(JZ, target, A, b_min, b_max, basis, base, options)
        kept = answer is None  # no answer of the level's holds the boxes: the levels above's dq stays
        base = dq.copy() if kept else answer
    base.flags.writeable = False
    active, iterations = (inner.active, inner.iterations) if inner is not None else ((), 0)
    conflict = np.linalg.norm(outside_d) > tol and fixed is None
    if kept or conflict or (fixed is not None and inner is not None and inner.status is not SNSStatus.OK):
        status, scale = SNSStatus.SINGULAR, 0.0
    elif fixed is not None:
        status, scale = (SNSStatus.OK if fixed == 1.0 else SNSStatus.SCALED), fixed
    elif inner is None:  # nothing asked (xdot_k and J_k dq both 0) and nothing left: met
        status, scale = SNSStatus.OK, 1.0
    elif singular and inner.status in _MET:  # as the solve of the whole xdot_k calls it: it served the reachable part
        status, scale = SNSStatus.SINGULAR, 0.0
    else:
        status, scale = inner.status, inner.scale
    return _Level(status, scale, base, active, iterations, kept), basis @ null_basis


def _inner_solve(JZ, target, A, b_min, b_max, basis, base, options):
    """The level's solve in the boxes shifted to ``base``: ``(result, dq)``, ``dq = base + Z u`` checked on the
    boxes themselves with their own tolerances (:func:`_holds`); where it breaks one, the solve again with
    ``bound_tol`` as tight as the shift needs, then with the boxes of zero width (rows pinned to a value)
    widened by their tolerance (the rounding of the shift can leave them empty); ``dq`` None where every one
    breaks a box."""
    lower, upper, tight, near = _shifted_boxes(A, b_min, b_max, base, options)
    AZ = A @ basis
    # A row in the span of the levels above (A_h Z zero but for rounding) is out of the level's reach: its
    # value stays A_h base (checked below), and its rounding must not become a constraint of u.
    out_of_reach = row_lengths(AZ) <= FREE_ROW_TOL * row_lengths(A)
    if out_of_reach.any():
        AZ[out_of_reach] = 0.0
        lower[out_of_reach], upper[out_of_reach] = -np.inf, np.inf
    attempts = [(options, lower, upper)] + ([(tight, lower, upper)] if tight is not options else [])
    pinned = np.where(b_min == b_max, near, 0.0)  # a row pinned to a value: rounding can leave its box empty
    attempts.append((options, lower - pinned, upper + pinned))
    result = None
    for attempt, low, high in attempts:
        result = solve(JZ, target, AZ, low, high, options=attempt)
        answer = base + basis @ result.dq
        if result.status is not SNSStatus.INFEASIBLE and _holds(A, b_min, b_max, answer, options):
            return result, answer
    return result, None


def _holds(A, b_min, b_max, dq, options: SNSOptions) -> bool:
    """Whether ``A dq`` is in the boxes to :func:`~sns_pin.solver.numerics.row_tolerances` (of the speed
    ``|dq|``) plus the rounding of ``A_h dq``, ``ROUNDING |A_h| |dq|``: the tolerances of
    :func:`sns_pin.solve`'s final check, whatever the shift of the level's boxes was."""
    speed = np.linalg.norm(dq)
    tol = row_tolerances(A, b_min, b_max, speed, options.bound_tol) + ROUNDING * row_lengths(A) * speed
    row = A @ dq
    return bool(np.all(row <= b_max + tol) and np.all(row >= b_min - tol))


def _shifted_boxes(A, b_min, b_max, base, options: SNSOptions):
    """The boxes of ``A Z u`` for ``dq = base + Z u``, with the tolerances of the boxes themselves: a bound
    that the shift brings within ``bound_tol`` of its box's size (or within the rounding of ``A_h base``,
    ``ROUNDING |A_h| |base|``) to 0 is 0 (a row at its bound stays there, not a rounding away), and
    ``bound_tol`` shrinks where the shift makes a box's bounds larger than its own (the solver's tolerance
    is relative to them), floored at 4 eps.

    Returns:
        ``(lower, upper, tight, near)``: the shifted boxes, ``options`` with that ``bound_tol`` (``options``
        itself where no box grows), and each row's snapping distance (c,).
    """
    own = box_sizes(b_min, b_max)
    moved = A @ base
    lower, upper = b_min - moved, b_max - moved
    near = np.fmax(options.bound_tol * own, ROUNDING * row_lengths(A) * np.linalg.norm(base))
    lower[np.abs(lower) <= near] = 0.0
    upper[np.abs(upper) <= near] = 0.0
    shifted = box_sizes(lower, upper)
    larger = (shifted > own) & (own > 0.0)
    if not larger.any():
        return lower, upper, options, near
    ratio = float((own[larger] / shifted[larger]).min())
    return lower, upper, replace(options, bound_tol=max(options.bound_tol * ratio, 4 * np.finfo(float).eps)), near


def _only_scale(outside_x, outside_d, tol) -> float | None:
    """The one ``s`` in (0, 1] with ``s outside_x = outside_d`` (to ``tol``), or None."""
    length = float(outside_x @ outside_x)
    if length <= tol * tol:
        return None
    scale = float(outside_x @ outside_d) / length
    if not -RANGE_TOL <= scale <= 1.0 + RANGE_TOL:
        return None
    if scale <= RANGE_TOL:  # only s = 0: the level is served its reachable part instead (SINGULAR)
        return None
    scale = 1.0 if scale >= 1.0 - RANGE_TOL else scale
    return scale if np.linalg.norm(scale * outside_x - outside_d) <= tol else None


def _null_basis(J, basis, rank_tol, *, pinv=False):
    """``(range_basis, null_basis)`` of ``J Z`` (``Z = basis``, orthonormal (n, r)): orthonormal bases of its
    range (m, rank) and of its null space in ``Z``'s coordinates (r, r - rank), singular values below
    ``rank_tol |J|_F`` counting as 0. With ``pinv=True`` also ``y -> (J Z)^# y`` and the level's task matrix:
    ``J Z`` itself at full row rank; below it, ``J Z`` in the coordinates of its range, ``range_basis^T J Z``
    (rank, r), whose rows are those of ``J Z`` truncated to its rank (what is left of ``J`` in ``Z`` is exactly
    0, not rounding that a solver would invert), a task ``y`` reading ``range_basis^T y`` there; rank 0:
    zeros (m, r)."""
    JZ = J @ basis
    m, r = JZ.shape
    if r == 0:
        bases = (np.zeros((m, 0)), np.zeros((0, 0)))
        return (bases, lambda y: np.zeros(0), JZ) if pinv else bases
    u, sigma, vt = np.linalg.svd(JZ, full_matrices=True)
    rank = int(np.count_nonzero(sigma > rank_tol * np.linalg.norm(J)))
    bases = (u[:, :rank], vt[rank:].T)
    if not pinv:
        return bases
    if rank < m:
        JZ = sigma[:rank, None] * vt[:rank] if rank else np.zeros_like(JZ)
    return bases, lambda y: vt[:rank].T @ ((u[:, :rank].T @ y) / sigma[:rank]), JZ


def _levels(levels, A, b_min, b_max) -> list[tuple]:
    """Each level's ``(J, xdot, A, b_min, b_max)`` coerced (:func:`coerced`), errors naming the level."""
    if isinstance(levels, (str, bytes)) or not isinstance(levels, Sequence) or not levels:
        raise TypeError(f"solve_stack(): levels must be a non-empty sequence of (J, xdot) pairs, got {levels!r}")
    checked = []
    for k, level in enumerate(levels):
        if not (isinstance(level, Sequence) and len(level) == 2):
            raise TypeError(f"solve_stack(): levels[{k}] must be a pair (J, xdot), got {level!r}")
        if k and np.ndim(level[0]) == 2 and np.shape(level[0])[1] != checked[0][0].shape[1]:
            raise InputError(f"levels[{k}].J", f"expected {checked[0][0].shape[1]} columns like levels[0].J")
        try:
            arrays = coerced(level[0], level[1], A, b_min, b_max)
            fault = value_fault(*arrays)  # the scan of solve(): NaN, infinities, entries beyond LARGEST
            if fault[0] and fault[1] < 2:  # the level's own J or xdot; A and the boxes: level 1's solve checks
                raise_fault(fault, arrays)
        except InputError as error:
            raise _named(error, k) from None
        checked.append(arrays)
    return checked


def _named(error: InputError, k: int) -> InputError:
    """``error`` of level ``k``'s arrays, its ``J`` or ``xdot`` named ``levels[k].J`` or ``levels[k].xdot``."""
    name = f"levels[{k}].{error.argument}" if error.argument in ("J", "xdot") else error.argument
    return InputError(name, str(error).split(": ", 1)[1])


def _rest(rest, n: int) -> np.ndarray:
    array = np.ascontiguousarray(rest, dtype=float)
    if array.shape != (n,) or not np.isfinite(array).all():
        raise InputError("rest", f"expected a finite array of shape ({n},), got {array.shape}")
    return array


def _result(checked, A, b_min, b_max, done: list[_Level], options: SNSOptions) -> StackResult:
    dq = done[-1].dq
    row = A @ dq
    with np.errstate(invalid="ignore"):  # inf - inf cannot happen: b_min < +inf, b_max > -inf
        violation = np.maximum(np.maximum(row - b_max, b_min - row), 0.0)
    residuals = []
    for k, ((J, xdot, *_), level) in enumerate(zip(checked, done, strict=True)):
        residual = float(np.linalg.norm(J @ dq - level.scale * xdot))
        size = np.linalg.norm(xdot) + np.linalg.norm(J) * np.linalg.norm(dq)
        # never claim a direction not kept (a damped answer departs from it by design)
        if options.damping == 0.0 and level.status in _MET and residual > DIRECTION_TOL * size:
            done[k] = level = level._replace(status=SNSStatus.SINGULAR, scale=0.0)
            residual = float(np.linalg.norm(J @ dq))
        residuals.append(residual)
    return StackResult(
        dq=dq,
        scales=tuple(level.scale for level in done),
        statuses=tuple(level.status for level in done),
        active=tuple(level.active for level in done),
        iterations=sum(level.iterations for level in done),
        max_violation=float(violation.max(initial=0.0)),
        residuals=tuple(residuals),
    )


__all__ = ["StackResult", "solve_stack"]
