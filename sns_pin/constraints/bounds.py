r"""Boxes of a row for the next control period: velocity boxes at the velocity level (equations (5)-(7) of
the paper, :func:`velocity_bounds`), acceleration boxes at the acceleration level (:func:`acceleration_bounds`).

**Velocity boxes.**

For a row with position ``p`` (rad or m), position box ``[P_min, P_max]``,
velocity box ``[V_min, V_max]`` (containing 0), sampling time ``T`` (s), an
optional acceleration box ``[A_min, A_max]`` (the braking terms) and a margin ``d``:

.. math::

    b_{max} = \min\Big\{\frac{P_{max} - d - p}{T},\; V_{max},\; \sqrt{-2 A_{min} (P_{max} - d - p)}\Big\}, \qquad
    b_{min} = \max\Big\{\frac{P_{min} + d - p}{T},\; V_{min},\; -\sqrt{2 A_{max} (p - P_{min} - d)}\Big\}.

The braking term (E16) lets the row stop at its limit with deceleration
``-A_min`` (towards ``P_max``; ``A_max`` towards ``P_min``) instead of having
to drop its speed by ``V_max`` in one period.

Recovery policy (E16, issue 18): inside the margin band (between ``P_max - d``
and ``P_max``) the row may stand still or move back, never further out: the box
is ``[b_min, 0]``. Beyond the limit itself it must move back, at the speed
that returns it to the limit in one period, but not faster than its velocity
limit: the box is ``[b_min, max((P_max - p) / T, V_min)]``, which excludes 0,
so a first-order prediction error is undone at the next step instead of held
(and summed). The same holds below ``P_min``. Every box is non-empty; the
solver keeps the bounds of boxes that exclude 0 too.

**Acceleration boxes.** A row with position ``p``, velocity ``v``, limits
``[P_min, P_max]``, ``[V_min, V_max]`` and acceleration box ``[A_min, A_max]``
(``A_min < 0 < A_max``) holds a command ``u`` for one period ``T``:
``v⁺ = v + T u``, ``p⁺ = p + T v + T²/2 u`` (the double integrator, exact for
a joint). ``u``'s upper bound is the tightest of

* the acceleration limit, ``A_max``;
* the velocity limit in one period, ``(V_max − v) / T``;
* the position limit in one period, ``2 (P_max − p − T v) / T²``;
* **viability**: from ``(p⁺, v⁺)`` the row can still stop before ``P_max``
  braking at ``a = −A_min`` in whole periods. Braking at ``a`` each period
  (the last one partial, at ``v / T``) from ``v > 0`` stops within
  ``D(v) = k T v − a T² k² / 2 + (v − k a T) T / 2``, ``k = ⌊v / (a T)⌋``.
  With ``y = v⁺ / (a T) = k + f``, ``p⁺ + D(v⁺) ≤ P_max`` reads
  ``(k + 1)(k / 2 + f) ≤ ρ = (P_max − p − T v / 2) / (a T²)``: increasing in
  ``y``, linear in ``f``, so the largest viable ``v⁺`` is exact in closed form
  (the largest ``k`` with ``k (k + 1) / 2 ≤ ρ``, then ``f``), and
  ``u ≤ (v⁺_max − v) / T``. Where ``ρ < 0`` no ``v⁺ ≥ 0`` is viable and the
  position term makes the row turn back.

and the lower bound mirrors it (braking at ``A_max`` towards ``P_min``). The
set of states inside their position and velocity limits with
``p + D(v) ≤ P_max`` (for ``v > 0``) and the mirror for ``v < 0`` is
invariant: from any of them the box is non-empty (braking at ``a``, or
stopping within the period, lies in it), and every command in the box leads
to another. Positions hold at the samples; between them a row that stops
inside a period may pass its sample position by at most ``a T² / 2``.

Recovery: a row outside that set (beyond a limit, too fast to stop before
it, or faster than its velocity limit) brakes: its upper bound is at least
``A_min`` and its lower bound at most ``A_max``, and where the two still
cross, the bound of the side it moves towards wins. It never accelerates
further out; with bounded acceleration it cannot stop at once.
"""

from __future__ import annotations

import numpy as np

from sns_pin.exceptions import InputError


def velocity_bounds(
    position: np.ndarray,
    position_min: np.ndarray,
    position_max: np.ndarray,
    velocity_min: np.ndarray,
    velocity_max: np.ndarray,
    sampling_time: float,
    acceleration_min: np.ndarray | None = None,
    acceleration_max: np.ndarray | None = None,
    margin: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity box of every row for the next control period.

    Args:
        position: Current row positions, shape (c,), rad or m.
        position_min: Lower position limits, shape (c,); ``-inf`` = none.
        position_max: Upper position limits, shape (c,); ``+inf`` = none.
        velocity_min: Lower velocity limits (<= 0), shape (c,), rad/s or m/s.
        velocity_max: Upper velocity limits (>= 0), shape (c,), rad/s or m/s.
        sampling_time: Control period ``T`` in s.
        acceleration_min, acceleration_max: The rows' accelerations (< 0, > 0), shape (c,), rad/s^2 or
            m/s^2, that brake towards ``position_max`` and ``position_min``; infinite or ``None`` = no braking term.
        margin: Distance kept from the position limits, rad or m.

    Returns:
        ``(b_min, b_max)``, each of shape (c,), with ``b_min <= b_max``; ``b_min <= 0 <= b_max``
        unless the row is beyond a position limit.
    """
    position = np.asarray(position, dtype=float)
    given = (
        position_min,
        position_max,
        velocity_min,
        velocity_max,
        -np.inf if acceleration_min is None else acceleration_min,
        np.inf if acceleration_max is None else acceleration_max,
        margin,
    )
    p_min, p_max, v_min, v_max, a_min, a_max, d = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in given), position
    )[:7]
    # The same operations in the same order as _assembly.c's bounds_into: the same bits.
    room_up = p_max - d - position
    room_down = position - p_min - d
    upper = np.minimum(room_up / sampling_time, v_max)
    lower = np.maximum(-room_down / sampling_time, v_min)
    with np.errstate(invalid="ignore"):  # E16: brake so as to stop at the limit (inf * 0 where there is none)
        up = np.sqrt(2.0 * -a_min * np.maximum(room_up, 0.0))
        down = -np.sqrt(2.0 * a_max * np.maximum(room_down, 0.0))
        upper = np.where(np.isfinite(a_min), np.minimum(upper, up), upper)
        lower = np.where(np.isfinite(a_max), np.maximum(lower, down), lower)
    # Recovery: in the margin, stand still or move back; beyond the limit, move back (in one period at most).
    upper = np.maximum(upper, np.minimum(0.0, np.maximum((p_max - position) / sampling_time, v_min)))
    lower = np.minimum(lower, np.maximum(0.0, np.minimum((p_min - position) / sampling_time, v_max)))
    lower = np.where(position > p_max, np.minimum(lower, upper), lower)
    upper = np.where(position < p_min, np.maximum(upper, lower), upper)
    return lower, upper


def acceleration_bounds(
    position: np.ndarray,
    velocity: np.ndarray,
    position_min: np.ndarray,
    position_max: np.ndarray,
    velocity_min: np.ndarray,
    velocity_max: np.ndarray,
    acceleration_min: np.ndarray,
    acceleration_max: np.ndarray,
    sampling_time: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration box of every row for the next control period (module docstring).

    Args:
        position: Current row positions, shape (c,), rad or m.
        velocity: Current row velocities, shape (c,), rad/s or m/s.
        position_min, position_max: Position limits, shape (c,), rad or m; ``-inf`` / ``+inf`` = none.
        velocity_min, velocity_max: Velocity limits (``<= 0``, ``>= 0``), shape (c,); infinite = none.
        acceleration_min, acceleration_max: Acceleration limits (``< 0``, ``> 0``), shape (c,),
            rad/s^2 or m/s^2; they are also the rows' braking accelerations. An infinite one leaves the
            velocity and position terms of one period (a row switched off has none at all).
        sampling_time: Control period ``T`` in s.

    Returns:
        ``(u_min, u_max)``, each of shape (c,), with ``u_min <= u_max``, inside
        ``[acceleration_min, acceleration_max]``.

    Raises:
        InputError: A value is NaN, a state is infinite, a limit is on the wrong side of 0,
            ``position_min > position_max``, or ``sampling_time`` is not positive.
    """
    T = float(sampling_time)
    given = (position, velocity, position_min, position_max, velocity_min, velocity_max)
    arrays = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (*given, acceleration_min, acceleration_max)))
    _check_acceleration_inputs(dict(zip(_ACCELERATION_DOMAINS, arrays, strict=True)), T)
    p, v, p_min, p_max, v_min, v_max, a_min, a_max = arrays
    # The same operations in the same order as _assembly.c's acceleration_bounds_into: the same bits.
    with np.errstate(invalid="ignore", over="ignore"):  # inside _viable, the branch of an absent limit is unused
        upper = np.minimum.reduce(
            [a_max, (v_max - v) / T, 2.0 * (p_max - p - T * v) / (T * T), _viable(p_max - p, v, -a_min, T)]
        )
        lower = np.maximum.reduce(
            [a_min, (v_min - v) / T, 2.0 * (p_min - p - T * v) / (T * T), -_viable(p - p_min, -v, a_max, T)]
        )
    # Recovery: brake (never accelerate further out); where the sides still cross, the one moved towards wins.
    upper = np.maximum(upper, a_min)
    lower = np.minimum(lower, a_max)
    towards_max = v > 0.0
    lower = np.where(towards_max, np.minimum(lower, upper), lower)
    upper = np.where(towards_max, upper, np.maximum(upper, lower))
    return lower, upper


#: The arguments of :func:`acceleration_bounds` in their order, each with the test of its domain (NaN fails them all).
_ACCELERATION_DOMAINS = {
    "position": (np.isfinite, "finite"),
    "velocity": (np.isfinite, "finite"),
    "position_min": (lambda x: x < np.inf, "below +inf"),
    "position_max": (lambda x: x > -np.inf, "above -inf"),
    "velocity_min": (lambda x: x <= 0.0, "<= 0"),
    "velocity_max": (lambda x: x >= 0.0, ">= 0"),
    "acceleration_min": (lambda x: x < 0.0, "< 0"),
    "acceleration_max": (lambda x: x > 0.0, "> 0"),
}


def _check_acceleration_inputs(arrays: dict[str, np.ndarray], T: float) -> None:
    """The InputError of :func:`acceleration_bounds` for the first value out of its domain."""
    if not (np.isfinite(T) and T > 0.0):
        raise InputError("sampling_time", f"must be a positive number of seconds, got {T!r}")
    for name, (holds, what) in _ACCELERATION_DOMAINS.items():
        bad = np.flatnonzero(~holds(arrays[name]).ravel())
        if bad.size:
            raise InputError(name, f"must be {what}, got {arrays[name].ravel()[bad[0]]!r} at row {bad[0]}")
    crossed = np.flatnonzero((arrays["position_min"] > arrays["position_max"]).ravel())
    if crossed.size:
        raise InputError("position_min", f"row {crossed[0]} is above position_max")


def _viable(room: np.ndarray, v: np.ndarray, a: np.ndarray, T: float) -> np.ndarray:
    """The largest command after which a row ``room`` before its limit, moving towards it at ``v``, can still
    stop there braking at ``a`` (> 0) in whole periods (module docstring): ``(v⁺_max - v) / T``; ``-v / T``
    where even ``v⁺ = 0`` is too much (then the position term is tighter); ``+inf`` without a limit or with
    ``a = inf`` (a row that stops at once needs no more than the position term)."""
    rho = (room - T * v / 2.0) / (a * T * T)
    k = np.floor((np.sqrt(1.0 + 8.0 * np.maximum(rho, 0.0)) - 1.0) / 2.0)
    k = np.where((k + 1.0) * (k + 2.0) / 2.0 <= rho, k + 1.0, k)  # the root's rounding, either way
    k = np.where(k * (k + 1.0) / 2.0 > rho, np.maximum(k - 1.0, 0.0), k)
    f = np.clip((rho - k * (k + 1.0) / 2.0) / (k + 1.0), 0.0, 1.0)
    top = np.where(rho >= 0.0, a * T * (k + f), 0.0)
    return np.where(np.isinf(room) | np.isinf(a), np.inf, (top - v) / T)
