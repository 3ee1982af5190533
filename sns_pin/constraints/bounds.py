r"""Velocity boxes from position and velocity limits: equations (5)-(7) of the paper.

For a row with position ``p`` (rad or m), position box ``[P_min, P_max]``,
velocity box ``[V_min, V_max]`` (containing 0), sampling time ``T`` (s), an
optional braking acceleration ``a`` and a margin ``d``:

.. math::

    b_{max} = \min\Big\{\frac{P_{max} - d - p}{T},\; V_{max},\; \sqrt{2 a (P_{max} - d - p)}\Big\}, \qquad
    b_{min} = \max\Big\{\frac{P_{min} + d - p}{T},\; V_{min},\; -\sqrt{2 a (p - P_{min} - d)}\Big\}.

The braking term (E16) lets the row stop at its limit with deceleration
``a`` instead of having to drop its speed by ``V_max`` in one period.

Recovery policy (E16, issue 18): inside the margin band (between ``P_max - d``
and ``P_max``) the row may stand still or move back, never further out: the box
is ``[b_min, 0]``. Beyond the limit itself it must move back, at the speed
that returns it to the limit in one period, but not faster than its velocity
limit: the box is ``[b_min, max((P_max - p) / T, V_min)]``, which excludes 0,
so a first-order prediction error is undone at the next step instead of held
(and summed). The same holds below ``P_min``. Every box is non-empty; the
solver keeps the bounds of boxes that exclude 0 too.
"""

from __future__ import annotations

import numpy as np


def velocity_bounds(
    position: np.ndarray,
    position_min: np.ndarray,
    position_max: np.ndarray,
    velocity_min: np.ndarray,
    velocity_max: np.ndarray,
    sampling_time: float,
    acceleration: np.ndarray | None = None,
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
        acceleration: Braking accelerations (> 0), shape (c,), rad/s^2 or
            m/s^2; ``inf`` or ``None`` = no braking term.
        margin: Distance kept from the position limits, rad or m.

    Returns:
        ``(b_min, b_max)``, each of shape (c,), with ``b_min <= b_max``; ``b_min <= 0 <= b_max``
        unless the row is beyond a position limit.
    """
    position = np.asarray(position, dtype=float)
    if acceleration is None:
        acceleration = np.inf
    p_min, p_max, v_min, v_max, a, d = np.broadcast_arrays(
        *(
            np.asarray(x, dtype=float)
            for x in (position_min, position_max, velocity_min, velocity_max, acceleration, margin)
        ),
        position,
    )[:6]
    # The same operations in the same order as _assembly.c's bounds_into: the same bits.
    room_up = p_max - d - position
    room_down = position - p_min - d
    upper = np.minimum(room_up / sampling_time, v_max)
    lower = np.maximum(-room_down / sampling_time, v_min)
    braking = np.isfinite(a)  # E16: brake so as to stop at the limit
    with np.errstate(invalid="ignore"):  # inf * 0 where there is no braking term: not used
        upper = np.where(braking, np.minimum(upper, np.sqrt(2.0 * a * np.maximum(room_up, 0.0))), upper)
        lower = np.where(braking, np.maximum(lower, -np.sqrt(2.0 * a * np.maximum(room_down, 0.0))), lower)
    # Recovery: in the margin, stand still or move back; beyond the limit, move back (in one period at most).
    upper = np.maximum(upper, np.minimum(0.0, np.maximum((p_max - position) / sampling_time, v_min)))
    lower = np.minimum(lower, np.maximum(0.0, np.minimum((p_min - position) / sampling_time, v_max)))
    lower = np.where(position > p_max, np.minimum(lower, upper), lower)
    upper = np.where(position < p_min, np.maximum(upper, lower), upper)
    return lower, upper
