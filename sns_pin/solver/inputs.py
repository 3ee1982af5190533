"""Checks of the solver's arguments: shapes here, values in the kernel (or numpy's scan, numerics.py).

:func:`coerced` turns the five arguments into C-contiguous float64 arrays of
consistent shapes (no copy when they already are). The kernel scans their
values (as :func:`sns_pin.solver.numerics.value_fault` does); :func:`raise_fault`
turns what it found into an :class:`~sns_pin.exceptions.InputError` that
names the argument and index.
"""

from __future__ import annotations

import numpy as np

from sns_pin.exceptions import InputError
from sns_pin.solver.numerics import (
    INFINITE,
    LARGEST,
    NAN,
    NEGINF_MAX,
    POSINF_MIN,
    SHAPE,
    TOO_LARGE,
)

NAMES = ("J", "xdot", "A", "b_min", "b_max")
#: dtype kinds taken as numbers: bool, int, unsigned int, float; an object array (Python ints beyond int64,
#: Fractions...) is converted or refused by numpy. Dates, durations and strings are refused.
_NUMBERS = "biufO"


def _as_array(name: str, value, ndim: int) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == ndim and value.flags.carray:
        return value  # the common case (aligned, C-contiguous), no copy
    try:
        given = np.asarray(value)
        kind = given.dtype.kind
        array = given.astype(np.float64, copy=False) if kind in _NUMBERS else None
    except (TypeError, ValueError, OverflowError) as error:  # OverflowError: an int beyond float's range
        raise InputError(name, f"cannot be read as a float array ({error})") from None
    if kind == "c":
        raise InputError(name, "holds complex numbers; expected real ones")
    if array is None:
        raise InputError(name, f"holds {given.dtype} values; expected numbers (bool, int or float)")
    if array.ndim != ndim:
        raise InputError(name, f"expected a {ndim}-D array, got shape {array.shape}")
    return np.require(array, np.float64, ("C", "A"))  # C-contiguous and aligned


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
    try:
        no_rows = np.size(A) == 0
    except (TypeError, ValueError):  # ragged: _as_array names it
        no_rows = False
    if no_rows and np.ndim(A) > 2:
        raise InputError("A", f"expected a 2-D array, got shape {np.shape(A)}")
    if no_rows:  # no constraint rows: [] or an array of shape (0, n)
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
        value = array.flat[index]
        raise InputError(name, f"holds {value:.3g} at index {where}; entries beyond {LARGEST:g} are rejected")
    if code == INFINITE:
        raise InputError(name, f"holds an infinity at index {where}; only b_min may hold -inf and b_max +inf")
    if code == POSINF_MIN:
        raise InputError("b_min", f"holds +inf at row {index}")
    if code == NEGINF_MAX:
        raise InputError("b_max", f"holds -inf at row {index}")
    b_min, b_max = arrays[3], arrays[4]
    raise InputError("b_min", f"b_min > b_max at row {index} ({b_min[index]} > {b_max[index]})")
