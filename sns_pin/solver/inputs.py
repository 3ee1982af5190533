"""Checks of the solver's arguments: shapes in Python, values in compiled code.

:func:`coerced` turns the five arguments into C-contiguous float64 arrays of
consistent shapes (no copy when they already are). :func:`value_fault` scans
their values in one compiled pass; :func:`raise_fault` turns what it found into
an :class:`~sns_pin.exceptions.InputError` that names the argument and index.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from sns_pin.exceptions import InputError

#: Entries beyond this size are rejected: the tolerances and norms would overflow.
LARGEST = 1e100

NAMES = ("J", "xdot", "A", "b_min", "b_max")

# Fault codes of value_fault.
NAN, TOO_LARGE, INFINITE, POSINF_MIN, NEGINF_MAX, EMPTY_BOX, SHAPE = range(1, 8)


def _as_array(name: str, value, ndim: int) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == ndim and value.flags.c_contiguous:
        return value  # the common case, no copy
    if np.iscomplexobj(value):
        raise InputError(name, "holds complex numbers; expected real ones")
    try:
        array = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(name, f"cannot be read as a float array ({error})") from None
    if array.ndim != ndim:
        raise InputError(name, f"expected a {ndim}-D array, got shape {array.shape}")
    return array


def coerced(J, xdot, A, b_min, b_max):
    """The arguments as float64 arrays of shapes (m, n), (m,), (c, n), (c,), (c,).

    Raises:
        InputError: An argument is complex, not numeric, of the wrong number
            of dimensions, or of a shape that does not match ``J``.
    """
    J = _as_array("J", J, 2)
    m, n = J.shape
    if m == 0 or n == 0:
        raise InputError("J", f"expected shape (m, n) with m, n >= 1, got {J.shape}")
    xdot = _as_array("xdot", xdot, 1)
    if np.size(A) == 0:  # no constraint rows: [] or an array of shape (0, n)
        A = np.zeros(np.shape(A) if np.ndim(A) == 2 else (0, n))
    else:
        A = _as_array("A", A, 2)
    b_min = _as_array("b_min", b_min, 1)
    b_max = _as_array("b_max", b_max, 1)
    if xdot.shape != (m,):
        raise InputError("xdot", f"expected shape ({m},) to match J {J.shape}, got {xdot.shape}")
    if A.shape[1] != n:
        raise InputError("A", f"expected {n} columns to match J {J.shape}, got shape {A.shape}")
    c = A.shape[0]
    if b_min.shape != (c,):
        raise InputError("b_min", f"expected shape ({c},) to match A {A.shape}, got {b_min.shape}")
    if b_max.shape != (c,):
        raise InputError("b_max", f"expected shape ({c},) to match A {A.shape}, got {b_max.shape}")
    return J, xdot, A, b_min, b_max


@nb.njit(cache=True, nogil=True, fastmath={"reassoc"})
def _ordinary(values):
    """True when every entry is finite and at most LARGEST in size (one vectorised pass)."""
    nonfinite = 0.0  # becomes NaN at the first NaN or infinity
    peak = 0.0
    for i in range(values.size):
        nonfinite += values[i] * 0.0
        peak = max(peak, abs(values[i]))
    return nonfinite == 0.0 and peak <= LARGEST


@nb.njit(cache=True, nogil=True)
def _scan(values, array_id, finite_only):
    """First NaN, else first entry beyond LARGEST (else, if ``finite_only``, first infinity)."""
    suspect = -1
    for i in range(values.size):
        if not abs(values[i]) <= LARGEST:  # NaN, an infinity or a huge entry
            suspect = i
            break
    if suspect < 0:
        return 0, 0, 0
    for i in range(suspect, values.size):
        if np.isnan(values[i]):
            return NAN, array_id, i
    for i in range(suspect, values.size):
        if np.isfinite(values[i]) and abs(values[i]) > LARGEST:
            return TOO_LARGE, array_id, i
    if finite_only:
        return INFINITE, array_id, suspect
    return 0, 0, 0


_ro2 = nb.types.Array(nb.float64, 2, "C", readonly=True)
_ro1 = nb.types.Array(nb.float64, 1, "C", readonly=True)
#: The five arrays ``(J, xdot, A, b_min, b_max)``: C-contiguous float64; writable ones convert.
ARRAYS = (_ro2, _ro1, _ro2, _ro1, _ro1)


@nb.njit([ARRAYS], cache=True, nogil=True)
def value_fault(J, xdot, A, b_min, b_max):
    """First fault of the arguments, as ``(code, argument index in NAMES, flat index)``; code 0: none.

    Checked in this order: shapes; NaN, then entries beyond ``LARGEST``,
    argument by argument (with infinities in ``J``, ``xdot``, ``A``); ``+inf``
    in ``b_min``; ``-inf`` in ``b_max``; ``b_min > b_max``.
    """
    m, n = J.shape
    c = A.shape[0]
    if m == 0 or n == 0 or xdot.size != m or A.shape[1] != n or b_min.size != c or b_max.size != c:
        return SHAPE, 0, 0
    faults = ((0, 0, 0), (0, 0, 0), (0, 0, 0))
    if not (_ordinary(J.ravel()) and _ordinary(xdot) and _ordinary(A.ravel())):
        faults = (_scan(J.ravel(), 0, True), _scan(xdot, 1, True), _scan(A.ravel(), 2, True))
        for fault in faults:
            if fault[0] and fault[0] != INFINITE:
                return fault
    for fault in (_scan(b_min, 3, False), _scan(b_max, 4, False)):
        if fault[0]:
            return fault
    for fault in faults:
        if fault[0]:
            return fault
    for h in range(c):
        if b_min[h] == np.inf:
            return POSINF_MIN, 3, h
    for h in range(c):
        if b_max[h] == -np.inf:
            return NEGINF_MAX, 4, h
    for h in range(c):
        if b_min[h] > b_max[h]:
            return EMPTY_BOX, 3, h
    return 0, 0, 0


def raise_fault(fault, arrays) -> None:
    """Raise the :class:`InputError` for a nonzero ``value_fault`` result.

    Args:
        fault: ``(code, argument index, flat index)`` from :func:`value_fault`.
        arrays: The five coerced arguments, in the order of ``NAMES``.
    """
    code, array_id, index = (int(x) for x in fault)
    if code == SHAPE:
        coerced(*arrays)  # raises the InputError that names the argument
    name, array = NAMES[array_id], arrays[array_id]
    where = list(np.unravel_index(index, array.shape)) if array.ndim > 1 else [index]
    where = [int(i) for i in where]
    if code == NAN:
        raise InputError(name, f"holds NaN at index {where}")
    if code == TOO_LARGE:
        largest = np.abs(array[np.isfinite(array)]).max()
        raise InputError(name, f"holds {largest:.3g}; entries beyond {LARGEST:g} are rejected")
    if code == INFINITE:
        raise InputError(name, "holds an infinity; only b_min may hold -inf and b_max +inf")
    if code == POSINF_MIN:
        raise InputError("b_min", f"holds +inf at row {index}")
    if code == NEGINF_MAX:
        raise InputError("b_max", f"holds -inf at row {index}")
    b_min, b_max = arrays[3], arrays[4]
    raise InputError("b_min", f"b_min > b_max at row {index} ({b_min[index]} > {b_max[index]})")
