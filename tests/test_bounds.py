"""Velocity boxes of equations (5)-(7), the braking term, the margin and the recovery policy (E16, issue 18)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sns_pin.constraints.bounds import velocity_bounds

T = 0.001  # s


def box(p, p_min=-1.0, p_max=1.0, v=0.5, acceleration=None, margin=0.0):
    b_min, b_max = velocity_bounds(
        np.array([p]),
        np.array([p_min]),
        np.array([p_max]),
        np.array([-v]),
        np.array([v]),
        T,
        None if acceleration is None else np.array([-acceleration]),
        None if acceleration is None else np.array([acceleration]),
        margin,
    )
    return float(b_min[0]), float(b_max[0])


def test_far_from_the_limits_the_velocity_box_applies():
    assert box(0.0) == (-0.5, 0.5)


def test_near_a_limit_the_position_term_of_equation_5_applies():
    b_min, b_max = box(1.0 - 2e-4)
    assert b_max == pytest.approx(0.2, rel=1e-12) and b_min == -0.5


def test_braking_term_caps_the_speed_near_a_limit():
    # 5 cm from the limit with 1 m/s^2: sqrt(2 * 1 * 0.05) = 0.316 m/s < 0.5.
    b_min, b_max = box(0.95, acceleration=1.0)
    assert b_max == pytest.approx(np.sqrt(2 * 1.0 * 0.05), rel=1e-12)
    assert b_min == -0.5


def test_margin_shrinks_the_position_box():
    # 1e-4 from the limit, margin 5e-5: only 5e-5 of room is left.
    assert box(1.0 - 1e-4, margin=5e-5)[1] == pytest.approx(5e-5 / T, rel=1e-9)


def test_in_the_margin_the_row_may_stand_still_or_come_back():
    assert box(1.0 - 1e-6, margin=1e-3) == (-0.5, 0.0)  # inside the limit but beyond the margin
    assert box(-1.0 + 1e-6, margin=1e-3) == (0.0, 0.5)


def test_beyond_a_limit_the_row_must_come_back_in_one_period_within_its_speed():
    assert box(1.0 + 1e-4) == pytest.approx((-0.5, -0.1), rel=1e-9)  # back on the limit in T = 1 ms
    assert box(-1.0 - 2e-4) == pytest.approx((0.2, 0.5), rel=1e-9)
    assert box(1.2) == (-0.5, -0.5)  # 0.2 beyond: as fast as the velocity limit allows
    assert box(1.0 + 1e-4, margin=1e-3) == pytest.approx((-0.5, -0.1), rel=1e-9)  # the limit, not the margin
    b_min, b_max = box(1.0 + 1e-4, acceleration=1.0)  # braking does not forbid coming back
    assert b_min <= b_max == pytest.approx(-0.1, rel=1e-9)


def test_unbounded_rows_get_the_velocity_box():
    assert box(5.0, p_min=-np.inf, p_max=np.inf, acceleration=2.0) == (-0.5, 0.5)


@settings(max_examples=500, derandomize=True, database=None)
@given(
    p=st.floats(-3, 3),
    width=st.floats(1e-3, 2),
    center=st.floats(-1, 1),
    v=st.floats(0.0, 3),
    acceleration=st.one_of(st.none(), st.floats(1e-3, 50)),
    margin_share=st.floats(0, 0.49),
)
def test_every_box_is_non_empty_and_never_leads_further_out(p, width, center, v, acceleration, margin_share):
    p_min, p_max = center - width / 2, center + width / 2
    margin = margin_share * width
    b_min, b_max = box(p, p_min, p_max, v, acceleration, margin)
    assert b_min <= b_max
    assert -v <= b_min and b_max <= v
    low, high = p_min + margin, p_max - margin
    if p_min <= p <= p_max:
        assert b_min <= 0.0 <= b_max  # 0 is left in the box inside the limits
    for speed in (b_min, b_max):
        nxt = p + T * speed
        if low <= p <= high:  # inside: the next position stays inside (first order)
            assert low - 1e-12 <= nxt <= high + 1e-12
        elif p_min <= p <= p_max:  # in the margin: never further out
            assert min(low, p) - 1e-12 <= nxt <= max(high, p) + 1e-12
        else:  # beyond a limit: back towards it, never past the other one
            assert (speed < 0.0 if p > p_max else speed > 0.0) or v == 0.0
            assert p_min - 1e-12 <= nxt or p < p_min
            assert nxt <= p_max + 1e-12 or p > p_max
