"""The SNS solver's entry point: arguments in, :class:`SNSResult` out.

The loop runs in the C kernel (``sns_pin/solver/_kernel.c``, built at install
with its entry ``sns_pin.solver._entry``); its answers are those of the numpy
:mod:`sns_pin.solver.reference`, which states the algorithm. :func:`solve` is
then the entry's own function (no Python frame on the way to the kernel, so a
control step pays no interpreter overhead there); arrays that are not plain
(aligned C-contiguous float64 of matching shapes) come back to
:func:`_refused`, which converts them. Where the extension was not built (no C
compiler at install), :func:`solve` is a Python function that runs the
reference: the same answers, much slower (docs/benchmarks.md).
"""

from __future__ import annotations

from sns_pin.solver import numerics, reference
from sns_pin.solver.inputs import coerced, raise_fault
from sns_pin.solver.result import DEFAULT_OPTIONS, Multipliers, SNSOptions, SNSResult, SNSStatus

SOLVE_DOC = r"""Joint velocity that tracks ``xdot`` as far as the bounds ``A dq`` allow.

Solves ``J dq = s xdot``, ``b_min <= A dq <= b_max``, ``0 <= s <= 1`` with
the SNS loop (Algorithms 1-2 of the paper with docs/errata.md E1-E17): rows of
``A`` are saturated one at a time, most critical first, and ``s`` is the
largest scale the loop finds. With ``SNSOptions(optimal=True)`` the scale is
the LP optimum ``s*`` and ``dq`` the minimum-norm velocity reaching it, with
KKT multipliers (:func:`sns_pin.certificate` checks them).

Args:
    J: Task Jacobian, shape (m, n), task units per joint unit.
    xdot: Desired task velocity, shape (m,), e.g. m/s.
    A: Constraint rows, shape (c, n): ``[I; J_cp1; ...]`` or any rows.
    b_min: Lower velocity bounds of ``A dq``, shape (c,); ``-inf`` = none.
    b_max: Upper velocity bounds of ``A dq``, shape (c,); ``+inf`` = none.
    options: Tolerances, see :class:`SNSOptions` (keyword only); None: the defaults.
    start: The previous step's :class:`SNSResult` of the same rows (keyword
        only), or None. Its saturated rows are held first, at this problem's
        bounds on the sides they were at; that set is kept when, with it,
        the whole task is met, every bound holds and every saturated row
        presses on its bound (KKT): the answer is then the minimum-norm
        velocity of the whole task (the optimal mode's), from one
        factorisation (``iterations`` 0). Otherwise, and with
        ``SNSOptions.damping`` (a warm answer is never damped), the loop runs
        as without it. See :mod:`sns_pin.solver.warm`.

Returns:
    The immutable :class:`SNSResult`. Whenever the boxes hold some velocity
    the returned ``dq`` satisfies every bound to ``tol_h``: the status is OK,
    SCALED or SINGULAR when some ``s`` in [0, 1] keeps the direction, RELAXED
    when none does; INFEASIBLE (the largest violation reported) only when the
    boxes do not intersect. The minimum-norm ``J^# xdot`` is returned with
    scale 1 whenever it is feasible.

Raises:
    InputError: (a ``ValueError``) naming the argument that has a wrong shape,
        holds NaN, or holds an infinity where none is allowed.
    TypeError: ``options`` is neither an :class:`SNSOptions` nor None, or
        ``start`` neither an :class:`SNSResult` nor None.
    ValueError: ``start.active`` holds a row that ``A`` does not have.
    MemoryError: The kernel's work arrays (``O(n^2 + m^2 n + c)`` floats) could not
        be allocated.
"""
_SIGNATURE = "solve(J, xdot, A, b_min, b_max, *, options=None, start=None)\n--\n\n"

try:
    from sns_pin.solver import _entry
except ImportError:  # built without a C compiler: the numpy reference solves
    _entry = None


def _refused(refused, J, xdot, A, b_min, b_max, options: SNSOptions, start: SNSResult | None) -> SNSResult:
    """:func:`solve` for what the C entry refused: ``None`` (arrays to convert) or a value fault."""
    arrays = coerced(J, xdot, A, b_min, b_max)  # or the InputError that names the argument
    if refused is None:
        tolerances = (options.bound_tol, options.rank_tol, options.dependence_tol, options.damping)
        refused = _c_solve(*arrays, *tolerances, options.optimal, start)
        if type(refused) is SNSResult:
            return refused
    raise_fault(refused, arrays)  # a value fault: (code, argument index, flat index)


if _entry is not None:
    try:
        solve = _entry.bind(
            SNSResult, Multipliers, tuple(SNSStatus), SNSOptions, DEFAULT_OPTIONS, _refused, _SIGNATURE + SOLVE_DOC
        )
        _built_with = _entry.constants()
        _kernel_build = _entry.build()
        _c_solve = _entry.solve_arrays
        solve_acceleration = _entry.solve_acceleration
    except (AttributeError, TypeError) as error:  # an extension left from an older checkout
        stale = f"sns_pin.solver._entry is from an older build ({error}): reinstall, pip install -e ."
        raise ImportError(stale) from None
    if any(getattr(numerics, name) != value for name, value in _built_with.items() if "." not in name):
        raise ImportError(f"sns_pin.solver._entry was built with other constants than numerics.py: {_built_with}")
else:
    _kernel_build = _c_solve = solve_acceleration = None

    def solve(J, xdot, A, b_min, b_max, *, options: SNSOptions | None = None, start=None) -> SNSResult:
        if options is not None and not isinstance(options, SNSOptions):  # the C entry's own TypeError
            raise TypeError(f"solve(): options must be an SNSOptions or None, got {options!r}")
        options = DEFAULT_OPTIONS if options is None else options
        return reference.solve(J, xdot, A, b_min, b_max, options=options, start=start)

    solve.__doc__ = SOLVE_DOC

#: Whether :func:`solve` runs the C kernel (``False``: the extension was not built at install).
C_KERNEL = _entry is not None
#: The kernel build that runs on this CPU, ``"x86-64-v3"`` (AVX2) or ``"portable"``; None without the kernel.
KERNEL_BUILD = _kernel_build
