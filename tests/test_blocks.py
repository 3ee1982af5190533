"""Constraint blocks: a new kind is one class and a registry entry; the C assembly and the numpy rows agree."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sns_pin import Controller, load_config
from sns_pin.cli import check
from sns_pin.constraints import BLOCKS, ConstraintBlock, FrameForm, RowInfo, RowLimits
from sns_pin.constraints.assembly import C_ASSEMBLY, Plan
from sns_pin.constraints.bounds import velocity_bounds
from sns_pin.simulation import simulate
from sns_pin.simulation.figures import save_figures

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
needs_c = pytest.mark.skipif(not C_ASSEMBLY, reason="the C assembly was not built")


@dataclasses.dataclass(frozen=True, eq=False)
class Ceiling(ConstraintBlock):
    """A test-only kind: every control point below y = 1.05 m (a FrameForm row along world y)."""

    kind = "ceiling"
    title = "ceiling (test kind; m)"

    form: FrameForm
    limits: RowLimits
    rows: RowInfo

    @classmethod
    def from_config(cls, robot, config, points):
        count = len(points)
        up = np.tile([0.0, 1.0, 0.0], (count, 1))
        inf, ones = np.full(count, np.inf), np.ones(count)
        return cls(
            FrameForm(np.array([p.frame_id for p in points], dtype=np.int64), up),
            RowLimits(-inf, 1.05 * ones, -ones, ones, -inf, inf, np.zeros(count)),
            RowInfo(
                tuple(f"{p.name}.ceiling" for p in points),
                (cls.kind,) * count,
                tuple(p.name for p in points),
                tuple(p.frame for p in points),
                up,
            ),
        )


def test_a_new_kind_of_row_needs_only_its_class_and_a_registry_entry(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr("sns_pin.controller.BLOCKS", (*BLOCKS, Ceiling))
    controller = Controller.from_yaml(ROBOTS / "planar_6r.yaml")
    assert controller.rows.kinds[-5:] == ("ceiling",) * 5 and controller.row_names[-1] == "cp6.ceiling"
    spec = dataclasses.replace(controller.config.simulation, durations=(0.3,), hold=0.0)
    trajectory = simulate(controller, spec, progress=False)
    rows = [r for r, kind in enumerate(trajectory.row_kinds) if kind == "ceiling"]
    assert np.all(trajectory.a_dot[:, rows] <= trajectory.b_max[:, rows] + 1e-9)
    # The same rows as the point boxes' y rows, with another upper bound.
    boxes = [r for r, kind in enumerate(trajectory.row_kinds) if kind == "point"]
    np.testing.assert_array_equal(trajectory.a[:, rows], trajectory.a[:, boxes])
    assert len(save_figures(trajectory, controller, tmp_path)) == 4
    monkeypatch.setattr("sns_pin.cli.Controller.from_yaml", lambda path: controller)
    from rich.console import Console

    check("planar_6r.yaml", Console(width=200))
    out = capsys.readouterr().out
    assert "ceiling (test kind; m)" in out and "cp6.ceiling" in out and "5 ceiling" in out


def test_a_controller_without_constraint_rows_steps():
    config = load_config(ROBOTS / "planar_6r.yaml")
    free = dataclasses.replace(config, control_points=())
    controller = Controller(free)
    assert len(controller.rows) == 11 - 5
    tip = controller.model.getFrameId(controller.config.task.frame)
    none = Plan.build([(tip, 0)], (), controller.model)
    data = controller.model.createData()
    import pinocchio as pin

    q = np.zeros(6)
    pin.computeJointJacobians(controller.model, data, q)
    J6 = pin.getFrameJacobian(controller.model, data, tip, pin.LOCAL_WORLD_ALIGNED)
    for assemble in (none.assemble, none.assemble_numpy):
        J, A, values, b_min, b_max = assemble([J6], [], q, 0.001, np.zeros((6, 0)))
        assert J.shape == (1, 6) and A.shape == (0, 6) and values.shape == b_min.shape == b_max.shape == (0,)
        np.testing.assert_array_equal(J[0], J6[0])


@needs_c
def test_the_c_assembly_refuses_what_it_cannot_read():
    from sns_pin.constraints import _assembly

    controller = Controller.from_yaml(ROBOTS / "panda.yaml")
    plan = controller._plan
    jacobians = [np.zeros((6, 7)) for _ in plan.jacobian_frames]
    translations = [np.zeros(3) for _ in plan.position_frames]
    q, limits = controller.robot.q_reference, controller._limits
    arrays = [plan.task_slot, plan.task_row, plan.frame_slot, plan.v_index, plan.q_index]
    arrays += [plan.gain, plan.offset, plan.direction, limits]
    assert len(_assembly.assemble(jacobians, translations, q, 0.001, *arrays)) == 5
    with pytest.raises(ValueError, match="frame Jacobian"):
        _assembly.assemble([np.zeros((6, 7), dtype=np.float32)] + jacobians[1:], translations, q, 0.001, *arrays)
    with pytest.raises(ValueError, match="T > 0"):
        _assembly.assemble(jacobians, translations, q, 0.0, *arrays)
    bad_slot = np.array(plan.frame_slot)
    bad_slot[-1] = len(plan.position_frames)
    with pytest.raises(ValueError, match="out of range"):
        _assembly.assemble(jacobians, translations, q, 0.001, *arrays[:2], bad_slot, *arrays[3:])
    with pytest.raises(ValueError, match="translation"):
        _assembly.assemble(jacobians, [np.zeros(2)] + translations[1:], q, 0.001, *arrays)
    assert _assembly.assemble(jacobians, translations, np.full(7, np.nan), 0.001, *arrays) is None
    dq, dJ = np.zeros(7), np.zeros((6, 7), order="F")
    places = [np.zeros(3) for _ in plan.task_frames]
    motion = (dq, dq, dJ, plan.support, places)
    assert len(_assembly.assemble(jacobians, translations, q, 0.001, *arrays, *motion)) == 8
    assert len(_assembly.assemble(jacobians, translations, q, 0.001, *arrays, *motion, 2.0, 1e-10)) == 9
    with pytest.raises(ValueError, match="one translation per task frame"):
        _assembly.assemble(jacobians, translations, q, 0.001, *arrays, dq, dq, dJ, plan.support, places[1:])
    with pytest.raises(ValueError, match="every translation"):
        _assembly.assemble(jacobians, translations, q, 0.001, *arrays, dq, dq, dJ, plan.support, [np.zeros(2)])
    transposed = np.ascontiguousarray(plan.support.T)  # (nv, frames): as many entries, misread if taken
    for extended, support in ((dq, plan.support[1:]), (dq, transposed), (dq[1:], plan.support[:, 1:])):
        with pytest.raises(ValueError, match="bool"):
            _assembly.assemble(jacobians, translations, q, 0.001, *arrays, dq, extended, dJ, support, places)
    for wrong in (
        np.zeros((6, 7)),
        np.zeros((6, 6), order="F"),
        np.zeros(42),
        np.zeros((6, 7), order="F", dtype=np.float32),
    ):
        with pytest.raises(ValueError, match="dJ must be a Fortran-ordered"):  # row-major dJ would be misread
            _assembly.assemble(jacobians, translations, q, 0.001, *arrays, dq, dq, wrong, plan.support, places)
    for wrong in (np.zeros((6, 6)), np.zeros((7, 6)), np.zeros(1), np.zeros(42)):  # read past, or misread
        with pytest.raises(ValueError, match="frame Jacobian"):
            _assembly.assemble([wrong] + jacobians[1:], translations, q, 0.001, *arrays)
    for damping, tol in ((np.nan, 1e-10), (2.0, 0.0)):
        with pytest.raises(ValueError, match="a finite damping and tol > 0"):
            _assembly.assemble(jacobians, translations, q, 0.001, *arrays, *motion, damping, tol)


finite = st.floats(-10.0, 10.0, allow_nan=False)
rows = st.lists(
    st.tuples(
        finite,  # position
        st.one_of(st.just(-np.inf), finite),  # position_min
        st.one_of(st.just(np.inf), finite),  # position_max
        st.floats(0.0, 5.0),  # -velocity_min
        st.floats(0.0, 5.0),  # velocity_max
        st.one_of(st.just(np.inf), st.floats(0.1, 20.0)),  # braking acceleration
        st.floats(0.0, 0.5),  # margin
    ),
    min_size=1,
    max_size=12,
)


@needs_c
@settings(max_examples=300, deadline=None)
@given(rows, st.sampled_from([1e-4, 1e-3, 0.01]))
def test_the_c_bounds_are_numpys_to_the_bit(rows, T):
    from sns_pin.constraints import _assembly

    columns = (np.array(column, dtype=float) for column in zip(*rows, strict=True))
    position, p_min, p_max, v_down, v_max, acceleration, margin = columns
    limits = np.array([p_min, p_max, -v_down, v_max, -acceleration, acceleration, margin])
    b_min, b_max = _assembly.bounds(position, limits, T)
    expected = velocity_bounds(position, p_min, p_max, -v_down, v_max, T, -acceleration, acceleration, margin)
    np.testing.assert_array_equal(b_min, expected[0])
    np.testing.assert_array_equal(b_max, expected[1])
    assert np.all(b_min <= b_max) and not np.isnan(b_min).any() and not np.isnan(b_max).any()
    inside = (p_min <= position) & (position <= p_max)
    assert np.all(b_min[inside] <= 0.0) and np.all(b_max[inside] >= 0.0)
