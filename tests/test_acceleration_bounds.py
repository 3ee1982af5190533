"""Acceleration boxes (``constraints.bounds.acceleration_bounds``): the bounds of a row at the acceleration level.

- From a viable state (inside its limits, able to stop before them) every command in the box leads to
  another viable state, so a row driven by any commands in its boxes never leaves its position and
  velocity limits at the samples (a double integrator, checked over hundreds of periods).
- The viability bound is tight: at the edge of the viable set only full braking is left, and braking
  from there stops on the limit (an exact discrete-time simulation).
- A row too fast to stop (a hard start) brakes at full, comes back inside and stays there.
- With ``sns_pin.solve`` on raw matrices (boxes that exclude 0 while braking), an acceleration-level loop
  keeps every joint inside its limits and its velocity continuous.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sns_pin
from sns_pin import InputError
from sns_pin.constraints.bounds import acceleration_bounds
from tests.conftest import FULL

#: Rounding allowed on a position or velocity, relative to the size of the row's limits.
ROUNDING = 1e-12


def _limits(draw):
    return {
        "T": draw(st.sampled_from([1e-4, 1e-3, 2e-3, 1e-2])),
        "p_min": -draw(st.floats(0.01, 10.0)),
        "p_max": draw(st.floats(0.01, 10.0)),
        "v_min": -draw(st.floats(0.01, 10.0)),
        "v_max": draw(st.floats(0.01, 10.0)),
        "a_min": -draw(st.floats(0.1, 100.0)),
        "a_max": draw(st.floats(0.1, 100.0)),
    }


def _box(lim, p, v):
    lower, upper = acceleration_bounds(
        p, v, lim["p_min"], lim["p_max"], lim["v_min"], lim["v_max"], lim["a_min"], lim["a_max"], lim["T"]
    )
    return float(lower), float(upper)


def _stopping(v: float, a: float, T: float) -> float:
    """How far a row moving at ``v >= 0`` goes braking at ``a`` each period, the last one partial (at
    ``v / T``): ``k`` whole periods from ``v`` down by ``a T`` each, then one from ``r = v - k a T`` to 0."""
    k = np.floor(v / (a * T))
    r = v - k * a * T
    return float(k * T * v - a * T * T * k * k / 2 + r * T / 2)


def _viable(lim, p, v, slack=0.0) -> bool:
    """The invariant set: limits, and the room to stop braking at the other side's acceleration."""
    T, up, down = lim["T"], -lim["a_min"], lim["a_max"]
    room = slack * (1.0 + max(abs(lim["p_min"]), abs(lim["p_max"])))
    speed = slack * (1.0 + max(abs(lim["v_min"]), abs(lim["v_max"])))
    return (
        lim["p_min"] - room <= p <= lim["p_max"] + room
        and lim["v_min"] - speed <= v <= lim["v_max"] + speed
        and (v <= 0.0 or p + _stopping(v, up, T) <= lim["p_max"] + room)
        and (v >= 0.0 or p - _stopping(-v, down, T) >= lim["p_min"] - room)
    )


@st.composite
def runs(draw):
    """Limits, a viable start, and the commands of a run as fractions of each period's box."""
    lim = _limits(draw)
    v = draw(st.floats(lim["v_min"], lim["v_max"]))
    T, up, down = lim["T"], -lim["a_min"], lim["a_max"]
    highest = lim["p_max"] - (_stopping(v, up, T) if v > 0 else 0.0)
    lowest = lim["p_min"] + (_stopping(-v, down, T) if v < 0 else 0.0)
    if highest < lowest:
        v, highest, lowest = 0.0, lim["p_max"], lim["p_min"]
    p = draw(st.floats(lowest, highest))
    steps = draw(st.lists(st.sampled_from([0.0, 1.0]) | st.floats(0.0, 1.0), min_size=50, max_size=400))
    return lim, p, v, steps


@settings(max_examples=1000 if FULL else 150, deadline=None)
@given(run=runs())
def test_commands_in_the_box_keep_a_viable_row_inside_its_limits(run):
    lim, p, v, steps = run
    T = lim["T"]
    assert _viable(lim, p, v, slack=ROUNDING)
    for fraction in steps:
        lower, upper = _box(lim, p, v)
        assert lim["a_min"] <= lower <= upper <= lim["a_max"], (p, v, lower, upper)
        u = lower + fraction * (upper - lower)
        p, v = p + T * v + T * T / 2 * u, v + T * u
        assert _viable(lim, p, v, slack=ROUNDING), (p, v, u, lim)


def _discrete_stop(p, v, a, T) -> float:
    """Where a row moving at ``v > 0`` stops braking at ``a`` each period (the last one partial)."""
    while v > 0.0:
        u = -min(a, v / T)
        p, v = p + T * v + T * T / 2 * u, v + T * u
    return p


@pytest.mark.parametrize("v", [0.05, 0.3, 1.0, 2.5])
def test_at_the_edge_of_the_viable_set_only_full_braking_is_left_and_it_stops_on_the_limit(v):
    lim = {"T": 1e-3, "p_min": -1.0, "p_max": 1.0, "v_min": -3.0, "v_max": 3.0, "a_min": -10.0, "a_max": 10.0}
    a, T = 10.0, 1e-3
    p = 1.0 - _stopping(v, a, T)
    lower, upper = _box(lim, p, v)
    assert upper == pytest.approx(-a, abs=1e-6), upper  # full braking, and nothing gentler
    assert _discrete_stop(p, v, a, T) == pytest.approx(1.0, abs=1e-12)  # the bound is tight
    inside = 1.0 - _stopping(v, a, T) - 1e-6  # a micrometre inside: a little room to spare
    assert _box(lim, inside, v)[1] > -a


def test_far_from_the_limits_the_acceleration_box_applies_and_at_rest_on_a_limit_the_row_may_not_push():
    lim = {"T": 1e-3, "p_min": -1.0, "p_max": 1.0, "v_min": -1.0, "v_max": 1.0, "a_min": -10.0, "a_max": 5.0}
    assert _box(lim, 0.0, 0.0) == (-10.0, 5.0)
    assert _box(lim, 1.0, 0.0)[1] == 0.0
    assert _box(lim, -1.0, 0.0)[0] == 0.0
    assert _box(lim, 0.0, 1.0)[1] == 0.0  # at full speed: no faster
    lower, upper = acceleration_bounds(0.0, 0.0, -np.inf, np.inf, -np.inf, np.inf, -10.0, 5.0, 1e-3)
    assert (float(lower), float(upper)) == (-10.0, 5.0)  # no limits: the acceleration box


def test_a_row_too_fast_to_stop_brakes_at_full_comes_back_and_stays_inside():
    lim = {"T": 1e-3, "p_min": -1.0, "p_max": 1.0, "v_min": -1.0, "v_max": 1.0, "a_min": -10.0, "a_max": 10.0}
    p, v, T = 0.99, 1.0, 1e-3  # 1 cm from the limit at 1 m/s: it needs 5 cm to stop
    highest, back_inside = p, None
    for step in range(3000):
        lower, upper = _box(lim, p, v)
        if v > 0.0 and p + _stopping(v, 10.0, T) > 1.0 + 1e-12:
            assert upper == -10.0  # moving out of the viable set: full braking
        p, v = p + T * v + T * T / 2 * upper, v + T * upper  # the most it may do, every period
        highest = max(highest, p)
        if back_inside is None and p <= 1.0 and v <= 0.0:
            back_inside = step
        if back_inside is not None:
            assert p <= 1.0 + 1e-12 and _viable(lim, p, v, slack=ROUNDING), (step, p, v)
    assert highest == pytest.approx(0.99 + 1.0 / 20, abs=1e-3)  # the unavoidable overshoot, no more
    assert back_inside is not None


def test_an_acceleration_loop_through_solve_keeps_the_joints_inside_and_their_velocity_continuous():
    """Three joints, one task row (their sum) driven towards a target only reachable past joint 0's limit."""
    T, steps = 1e-3, 3000
    J = np.array([[1.0, 1.0, 1.0]])
    q_min, q_max = np.array([-0.2, -1.0, -1.0]), np.array([0.2, 1.0, 1.0])
    v_max, a_max = np.array([1.0, 0.5, 0.5]), np.array([10.0, 10.0, 10.0])
    q, dq = np.zeros(3), np.array([0.8, 0.0, 0.0])  # joint 0 starts fast towards its limit
    target, gain, damping = 1.5, 100.0, 20.0
    previous = dq.copy()
    for _ in range(steps):
        xddot = np.array([gain * (target - q.sum()) - damping * dq.sum()])
        lower, upper = acceleration_bounds(q, dq, q_min, q_max, -v_max, v_max, -a_max, a_max, T)
        result = sns_pin.solve(J, xddot, np.eye(3), lower, upper)
        # RELAXED while joint 0 brakes and the others are at full speed: no command keeps the task's
        # direction then (scale 0 asks J ddq = 0), and the boxes still hold
        assert result.status is not sns_pin.SNSStatus.INFEASIBLE, result.status
        ddq = np.asarray(result.dq)
        assert np.all(ddq >= lower - 1e-9) and np.all(ddq <= upper + 1e-9)
        q, dq = q + T * dq + T * T / 2 * ddq, dq + T * ddq
        assert np.all(q <= q_max + 1e-12) and np.all(q >= q_min - 1e-12), q
        assert np.all(np.abs(dq) <= v_max + 1e-12), dq
        assert np.all(np.abs(dq - previous) <= a_max * T + 1e-12)
        previous = dq.copy()
    assert q.sum() == pytest.approx(target, abs=1e-3)  # reached past joint 0's share, at rest
    assert np.abs(dq).max() < 1e-3


@pytest.mark.parametrize(
    ("argument", "value"),
    [("velocity", np.nan), ("position", np.inf), ("acceleration_min", 0.0), ("acceleration_max", -1.0),
     ("velocity_max", -1.0), ("position_min", 2.0)],
)  # fmt: skip
def test_bad_input_is_an_input_error_that_names_the_argument(argument, value):
    arguments = {"position": 0.0, "velocity": 0.0, "position_min": -1.0, "position_max": 1.0, "velocity_min": -1.0,
                 "velocity_max": 1.0, "acceleration_min": -10.0, "acceleration_max": 10.0}  # fmt: skip
    arguments[argument] = value
    with pytest.raises(InputError, match=f"^{argument}: "):
        acceleration_bounds(**arguments, sampling_time=1e-3)
    with pytest.raises(InputError, match="^sampling_time: "):
        acceleration_bounds(**{**arguments, argument: 0.0 if argument == "position" else -1.0}, sampling_time=0.0)
