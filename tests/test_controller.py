"""The controller in closed loop: every bound holds at every step, on the planar arm and the Panda."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sns_pin import InputError, SNSStatus, load_config
from sns_pin.config.schema import Box
from sns_pin.constraints.bounds import velocity_bounds
from sns_pin.controller import Controller
from sns_pin.solver.recovery import paced

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
Q0 = np.array([np.pi / 6, -np.pi / 6, -np.pi / 6, np.pi / 3, -np.pi / 6, -np.pi / 6])  # rad, the paper's


def run(controller: Controller, q, target, steps: int, gain: float = 50.0):
    """Track a fixed target with xdot = gain (target - x); yield (problem, result, next q)."""
    model, T = controller.model, controller.sampling_time
    rows = [("xyz".index(c)) for c in controller.task_components]
    for _ in range(steps):
        problem = controller.problem(q)
        xdot = gain * (target - problem.task_position[rows])
        result = controller.solve(problem, xdot)
        q = pin.integrate(model, q, result.dq * T)
        yield problem, result, q


def test_planar_arm_keeps_every_bound_while_pushed_out_of_its_box():
    controller = Controller.from_yaml(ROBOTS / "planar_6r.yaml")
    n, T = 6, controller.sampling_time
    limits = controller.limits
    assert controller.rows.kinds == ("joint",) * 6 + ("point",) * 5
    worst_prediction = 0.0
    saturated = set()
    scaled = 0
    for problem, result, q_next in run(controller, Q0, np.array([1.2, -1.6]), steps=1500):
        a_dot = problem.A @ result.dq
        assert np.all(a_dot >= problem.b_min - 1e-9) and np.all(a_dot <= problem.b_max + 1e-9)
        assert np.all(np.abs(result.dq) <= 1.0 + 1e-9)  # rad/s
        assert np.all(np.abs(a_dot[n:]) <= 0.8 + 1e-9)  # m/s, control-point y velocities
        assert np.all(np.abs(q_next) <= np.pi / 2 + 1e-9)  # joint rows are linear: exact
        following = controller.problem(q_next).row_position[n:]
        predicted = problem.row_position[n:] + T * a_dot[n:]
        worst_prediction = max(worst_prediction, float(np.abs(following - predicted).max()))
        assert np.all(following >= limits.position_min[n:] - 1e-5)
        assert np.all(following <= limits.position_max[n:] + 1e-5)
        saturated.update(controller.row_names[k] for k in result.active)
        scaled += result.status is SNSStatus.SCALED
    assert any(name.startswith("cp") for name in saturated) and any(name.startswith("joint") for name in saturated)
    assert scaled > 0
    assert worst_prediction < 1e-5  # m: first-order prediction error of the Cartesian rows


def test_panda_elbow_and_wrist_stay_above_the_table():
    controller = Controller.from_yaml(ROBOTS / "panda.yaml")
    z_rows = [controller.row_names.index(name) for name in ("elbow.z", "wrist.z")]
    table = controller.limits.position_min[z_rows]
    active = set()
    lowest = np.inf
    # Drive the TCP to 5 cm above the floor, far below what the elbow and wrist allow.
    for _, result, q_next in run(controller, controller.robot.q_reference, np.array([0.55, 0.2, 0.05]), 1500):
        assert result.max_violation <= 1e-9 and result.status is not SNSStatus.INFEASIBLE
        following = controller.problem(q_next).row_position[z_rows]
        lowest = min(lowest, float((following - table).min()))
        assert np.all(following >= table - 1e-5)
        active.update(k for k in result.active if k in z_rows)
    assert active, "the table bound never became active: the test drives nothing"
    assert lowest < 0.01


def test_rows_and_names_line_up():
    controller = Controller.from_yaml(ROBOTS / "panda.yaml")
    problem = controller.problem(controller.robot.q_reference)
    assert problem.A.shape == (len(controller.row_names), controller.model.nv)
    assert len(controller.velocity_names) == controller.model.nv
    assert problem.J.shape == (3, 7)
    with pytest.raises(ValueError):
        problem.A[0, 0] = 1.0  # read-only
    with pytest.raises(ValueError):  # the limits were read when the controller was built: no silent no-op
        controller.limits.velocity_max[0] = 0.01
    with pytest.raises(ValueError):
        controller.blocks[0].form.gain[0] = 2.0


def test_bad_configuration_or_task_velocity_raise_named_errors():
    controller = Controller.from_yaml(ROBOTS / "planar_6r.yaml")
    with pytest.raises(InputError, match=r"^q: expected shape \(6,\)"):
        controller.step(np.zeros(5), [0.0, 0.0])
    with pytest.raises(InputError, match=r"^q: holds NaN"):
        controller.step(np.full(6, np.nan), [0.0, 0.0])
    with pytest.raises(InputError, match=r"^xdot: expected shape \(2,\)"):
        controller.step(Q0, [0.0, 0.0, 0.0])


def test_strided_and_other_arrays_step_as_their_contiguous_copies():
    """A view with strides (a column of a log), a list or integers: the same answer as a plain float64 array."""
    for name, command in (("planar_6r.yaml", ()), ("planar_6r_acceleration.yaml", (np.full(6, 0.1),))):
        controller = Controller.from_yaml(ROBOTS / name)
        expected = controller.step(Q0, *command, np.array([0.2, -0.1]))
        log = np.zeros((6, 2))
        log[:, 0] = Q0
        for q in (log[:, 0], list(Q0)):
            strided = [np.repeat(c, 2)[::2] for c in command]
            result = controller.step(q, *strided, np.array([0.2, 9.0, -0.1])[::2])
            np.testing.assert_array_equal(result.dq, expected.dq)
        integers = controller.step(np.zeros(6, dtype=np.int64), *command, [0, 1])
        np.testing.assert_array_equal(integers.dq, controller.step(np.zeros(6), *command, np.array([0.0, 1.0])).dq)


def panda_with_interleaved_points() -> Controller:
    """The Panda with points on link4, a new wrist frame, link4 again (z only) and the task frame (x, z)."""
    config = load_config(ROBOTS / "panda.yaml")
    elbow, wrist = config.control_points
    forearm = dataclasses.replace(
        elbow, name="forearm", components=("z",), position=Box((0.2,), (1.3,)), velocity=Box((-0.9,), (0.9,))
    )
    tcp = dataclasses.replace(
        elbow,
        name="tcp",
        frame="panda_hand_tcp",
        components=("x", "z"),
        position=Box((-0.7, 0.1), (0.9, 1.3)),
        velocity=Box((-1.1, -1.1), (1.1, 1.1)),
    )
    return Controller(dataclasses.replace(config, control_points=(elbow, wrist, forearm, tcp)))


def test_problem_rows_are_pinocchios_jacobian_rows_and_the_papers_bounds():
    """Every row of J, A, the row positions and the boxes, against Pinocchio and
    velocity_bounds called row by row (points share frames, out of order)."""
    controller = panda_with_interleaved_points()
    model = controller.model
    data = model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = pin.randomConfiguration(model)
        problem = controller.problem(q)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)

        def jacobian(frame_id):
            return pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)

        task = model.getFrameId("panda_hand_tcp")
        np.testing.assert_array_equal(problem.J, jacobian(task)[:3])
        joints = controller.blocks[0].form
        expected_A = [np.eye(model.nv)[v] * g for v, g in zip(joints.v_index, joints.gain, strict=True)]
        expected_position = [g * q[i] + o for i, g, o in zip(joints.q_index, joints.gain, joints.offset, strict=True)]
        for point in controller.control_points:
            for axis in ("xyz".index(c) for c in point.spec.components):
                expected_A.append(jacobian(point.frame_id)[axis])
                expected_position.append(data.oMf[point.frame_id].translation[axis])
        np.testing.assert_array_equal(problem.A, np.array(expected_A))
        np.testing.assert_array_equal(problem.row_position, expected_position)
        limits = controller.limits
        b_min, b_max = velocity_bounds(
            problem.row_position,
            limits.position_min,
            limits.position_max,
            limits.velocity_min,
            limits.velocity_max,
            controller.sampling_time,
            limits.acceleration_min,
            limits.acceleration_max,
            limits.margin,
        )
        pace = paced(problem.A, b_min, b_max)  # random q: points beyond their boxes, whose recovery is paced
        np.testing.assert_array_equal(problem.b_min, pace.b_min)
        np.testing.assert_array_equal(problem.b_max, pace.b_max)
        assert problem.recovery == pace.alpha
        xdot = rng.uniform(-0.5, 0.5, 3)
        stepped, solved = controller.step(q, xdot), controller.solve(problem, xdot)
        np.testing.assert_array_equal(stepped.dq, solved.dq)
        assert stepped.active == solved.active


def test_a_one_joint_robot_steps():
    """Pinocchio gives a one-joint model's 6x1 Jacobian as a (6,) vector."""
    config = load_config(ROBOTS / "planar_6r.yaml")
    locked = tuple((f"joint{k}", None, config.robot.where) for k in range(2, 7))
    controller = Controller(dataclasses.replace(config, robot=dataclasses.replace(config.robot, locked_joints=locked)))
    assert controller.model.nv == 1
    problem = controller.problem(np.zeros(1))
    assert problem.A.shape == (len(controller.row_names), 1) and problem.J.shape == (2, 1)
    result = controller.step(np.zeros(1), [0.0, 0.1])
    assert np.all(problem.A @ result.dq <= problem.b_max + 1e-12)
    assert np.all(problem.A @ result.dq >= problem.b_min - 1e-12)


def test_a_scaled_step_names_the_row_that_limits_it_even_with_nothing_saturated():
    """Before, a step scaled by the table with active == () could not tell what stopped the task."""
    controller = Controller.from_yaml(ROBOTS / "panda.yaml")
    named = set()
    for problem, result, _ in run(controller, controller.robot.q_reference, np.array([0.55, 0.2, 0.05]), 1500):
        if result.status is SNSStatus.SCALED:
            assert len(result.limiting) == 1
            (row,) = result.limiting
            a = problem.A[row] @ result.dq
            assert min(abs(a - problem.b_max[row]), abs(a - problem.b_min[row])) <= 1e-9 * max(1.0, abs(a))
            named.update(controller.names(result.limiting))
        else:
            assert result.limiting == ()
    assert named & {"elbow.z", "wrist.z"}, named
