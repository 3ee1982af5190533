"""The robot layer: loading, frames, joint rows of any URDF, and the planar arm's kinematics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sns_pin import ConfigError, InputError, SNSStatus
from sns_pin.config import parse_config
from sns_pin.config.reader import Node
from sns_pin.controller import Controller
from sns_pin.robot import Robot
from sns_pin.robot.model import unit_parts

ROOT = Path(__file__).resolve().parent.parent
PLANAR = ROOT / "robots" / "planar_6r.yaml"
GRIPPER = Path(__file__).resolve().parent / "data" / "gripper_arm.urdf"
LINK = 0.5  # m, link length of the planar arm


def config(data: dict):
    return parse_config(Node.from_data(data, file=ROOT / "robots" / "inline.yaml"))


def planar_closed_form(q):
    """Tip position, joint positions and tip Jacobian of the planar arm (m, m/rad)."""
    angles = np.cumsum(q)
    steps = LINK * np.stack([np.cos(angles), np.sin(angles)])
    joints = np.concatenate([np.zeros((2, 1)), np.cumsum(steps, axis=1)], axis=1)  # joint1..joint6, tip
    jacobian = np.stack([-np.cumsum(steps[1, ::-1])[::-1], np.cumsum(steps[0, ::-1])[::-1]])
    return joints[:, -1], joints[:, :-1], jacobian


@pytest.fixture(scope="module")
def planar():
    return Controller.from_yaml(PLANAR)


def test_planar_arm_jacobians_match_closed_form(planar):
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 6)
        problem = planar.problem(q)
        tip, joints, jacobian = planar_closed_form(q)
        np.testing.assert_allclose(problem.task_position[:2], tip, atol=1e-12)
        np.testing.assert_allclose(problem.J, jacobian, atol=1e-12)
        # Control points at joints 2..6, y only: positions and Jacobian rows.
        np.testing.assert_allclose(problem.row_position[6:], joints[1, 1:], atol=1e-12)
        for i in range(5):
            _, _, jacobian_i = planar_closed_form(q[: i + 1])
            expected = np.zeros(6)
            expected[: i + 1] = jacobian_i[1]
            np.testing.assert_allclose(problem.A[6 + i], expected, atol=1e-12)


def test_planar_arm_jacobians_match_finite_differences(planar):
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.5, 1.5, 6)
    problem = planar.problem(q)
    h = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        plus, minus = planar.problem(q + dq), planar.problem(q - dq)
        np.testing.assert_allclose(
            (plus.task_position[:2] - minus.task_position[:2]) / (2 * h), problem.J[:, j], atol=1e-8
        )
        np.testing.assert_allclose((plus.row_position - minus.row_position) / (2 * h), problem.A[:, j], atol=1e-8)


def test_planar_arm_has_a_frame_at_each_joint_and_the_tip(planar):
    names = planar.robot.frame_names
    assert all(f"joint{k}" in names for k in range(1, 7)) and "tip" in names


def test_example_robot_data_by_name_with_locked_fingers():
    controller = Controller.from_yaml(ROOT / "robots" / "panda.yaml")
    assert controller.model.nq == 7 and controller.model.nv == 7  # fingers and their mimic removed
    assert controller.velocity_names == tuple(f"panda_joint{k}" for k in range(1, 8))
    # SRDF reference posture ("default")
    assert controller.robot.q_reference[3] == pytest.approx(-2.35619, abs=1e-4)
    assert "wrist.z" in controller.row_names


def test_a_new_frame_goes_into_the_controllers_model_never_the_users():
    user_model = pin.buildModelFromUrdf(str(ROOT / "robots" / "planar_6r.urdf"))
    frames_before = user_model.nframes
    data = {
        "robot": {"urdf": "planar_6r.urdf"},
        "sampling_time": 0.001,
        "task": {"frame": "tip", "components": ["x", "y"]},
        "control_points": [{"name": "mid3", "parent": "link3", "offset": {"xyz": [0.25, 0, 0]}, "components": ["y"]}],
    }
    controller = Controller(config(data), robot=Robot.from_model(user_model))
    assert user_model.nframes == frames_before and not user_model.existFrame("mid3")
    assert controller.model.existFrame("mid3")
    q = np.array([0.3, -0.2, 0.4, 0.0, 0.0, 0.0])
    _, joints, _ = planar_closed_form(q)
    angle = q[:3].sum()
    expected_y = joints[1, 2] + 0.25 * np.sin(angle)
    assert controller.problem(q).row_position[-1] == pytest.approx(expected_y, abs=1e-12)


def _planar_with_twin_frames():
    """The planar model with a second 'link3' at the same place (as a URDF joint and its child link often are)
    and a second 'link4' 0.1 m further along its link."""
    model = pin.buildModelFromUrdf(str(ROOT / "robots" / "planar_6r.urdf"))
    for name, shift in (("link3", 0.0), ("link4", 0.1)):
        frame = model.frames[model.getFrameId(name)]
        placement = frame.placement * pin.SE3(np.eye(3), np.array([shift, 0.0, 0.0]))
        model.addFrame(pin.Frame(name, frame.parentJoint, frame.parentFrame, placement, pin.FrameType.OP_FRAME), False)
    return model


def test_a_frame_name_shared_by_one_point_is_that_point_and_by_two_an_error():
    data = {
        "robot": {"urdf": "planar_6r.urdf"},
        "sampling_time": 0.001,
        "task": {"frame": "tip", "components": ["x", "y"]},
        "control_points": [{"name": "elbow", "frame": "link3", "components": ["y"]}],
    }
    plain = Controller(
        config(data), robot=Robot.from_model(pin.buildModelFromUrdf(str(ROOT / "robots" / "planar_6r.urdf")))
    )
    twins = Controller(config(data), robot=Robot.from_model(_planar_with_twin_frames()))
    q = np.array([0.3, -0.2, 0.4, 0.1, 0.0, 0.0])
    np.testing.assert_array_equal(twins.problem(q).A, plain.problem(q).A)
    data["control_points"][0]["frame"] = "link4"
    with pytest.raises(ConfigError) as caught:
        Controller(config(data), robot=Robot.from_model(_planar_with_twin_frames()))
    error = caught.value
    assert error.key_path == "control_points[0].frame" and error.file.endswith("inline.yaml")
    assert "2 frames are named 'link4'" in str(error) and "OP_FRAME on joint 'joint4'" in str(error), str(error)


def gripper_controller(**extra):
    data = {
        "robot": {"urdf": str(GRIPPER), **extra.pop("robot", {})},
        "sampling_time": 0.01,
        "task": {"frame": "finger_b", "components": ["y"]},
        **extra,
    }
    return Controller(config(data))


def test_continuous_and_mimic_joints_get_the_right_rows():
    controller = gripper_controller()
    model = controller.model
    assert model.nq == 4 and model.nv == 3  # spin: nq = 2; finger_b mimics finger_a: nq = nv = 0
    assert controller.row_names == ("spin", "shoulder", "finger_a_joint", "finger_b_joint")
    limits = controller.limits
    # The continuous joint: velocity box only.
    assert np.isinf(limits.position_min[0]) and limits.velocity_max[0] == 2.0
    # The mimic row acts on finger_a's velocity with the multiplier, and has finger_b's own limits.
    problem = controller.problem(pin.neutral(model))
    np.testing.assert_allclose(problem.A[3], [0.0, 0.0, 2.0])
    assert (limits.position_min[3], limits.position_max[3]) == (0.0, 0.04)
    assert problem.row_position[3] == pytest.approx(-0.01)  # 2 * 0 - 0.01


def test_a_continuous_joints_pair_off_unit_norm_is_refused_not_solved():
    """pinocchio would place the arm by (0.5, 0.5) as given; a step refuses it as q0 in YAML is refused."""
    controller = gripper_controller()
    q = pin.neutral(controller.model)
    assert controller.step(q, np.zeros(1)).status is SNSStatus.OK
    q[:2] = [0.5, 0.5]
    for call in (lambda: controller.step(q, np.zeros(1)), lambda: controller.problem(q)):
        with pytest.raises(
            InputError, match=r"^q: joint 'spin': its \(cos, sin\) pair q\[0:2\] = \[0.5, 0.5\] has norm 0.7071"
        ):
            call()
    q[:2] = [np.cos(0.3), np.sin(0.3)]  # on the circle: served
    assert controller.step(q, np.zeros(1)).status is SNSStatus.OK


def test_the_unit_parts_of_q_are_each_joints_own():
    """A planar joint's q is (x, y, cos, sin): its pair, not a quaternion of four (a review found x, y, cos, sin
    taken as one); a spherical joint's and a free flyer's quaternion are their last four entries."""
    model = pin.Model()
    parent = 0
    for name, joint in (
        ("base", pin.JointModelPlanar()),
        ("spin", pin.JointModelRUBZ()),
        ("ball", pin.JointModelSpherical()),
        ("hinge", pin.JointModelRZ()),
        ("free", pin.JointModelFreeFlyer()),
    ):
        parent = model.addJoint(parent, joint, pin.SE3.Identity(), name)
    assert [(p.joint, p.start, p.size) for p in unit_parts(model)] == [
        ("base", 2, 2),
        ("spin", 4, 2),
        ("ball", 6, 4),
        ("free", 14, 4),
    ]
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    assert all(abs(part.norm(q) - 1.0) < 1e-12 for part in unit_parts(model))  # pinocchio's own q: on them


def test_mimic_and_continuous_bounds_hold_in_closed_loop():
    """Push finger_b outwards for 2 s: q_b = 2 q_a - 0.01 must stay in [0, 0.04] once inside."""
    controller = gripper_controller()
    model = controller.model
    q = pin.neutral(model)
    T = controller.sampling_time
    inside = False
    for _ in range(200):
        result = controller.step(q, [-1.0])  # finger_b opens along -y
        problem = controller.problem(q)
        assert np.all(problem.A @ result.dq <= problem.b_max + 1e-9)
        assert np.all(problem.A @ result.dq >= problem.b_min - 1e-9)
        q = pin.integrate(model, q, result.dq * T)
        finger_b = 2 * q[3] - 0.01
        inside = inside or finger_b >= 0.0
        if inside:
            assert -1e-12 <= finger_b <= 0.04 + 1e-12
        assert 0.0 - 1e-12 <= q[3] <= 0.04 + 1e-12
    assert inside and finger_b == pytest.approx(0.04, abs=1e-9)  # it saturated at the mimic's own limit


def test_floating_base_gets_no_joint_box_unless_configured():
    free = gripper_controller(robot={"floating_base": True})
    assert free.model.nv == 9
    assert not any(name.startswith("root_joint") for name in free.row_names)
    boxed = gripper_controller(
        robot={"floating_base": True},
        joint_limits={"joints": {"root_joint": {"velocity": 0.5}}},
    )
    assert boxed.row_names[:6] == tuple(f"root_joint[{k}]" for k in range(6))
    assert np.all(boxed.limits.velocity_max[:6] == 0.5)


def test_position_limit_on_a_continuous_joint_is_rejected():
    with pytest.raises(ConfigError, match=r"joint_limits.joints.spin: joint 'spin' has no scalar position"):
        gripper_controller(joint_limits={"joints": {"spin": {"position": {"min": -1, "max": 1}}}})


def test_joint_limits_override_urdf_for_all_then_per_joint():
    controller = gripper_controller(
        joint_limits={
            "all": {"velocity": {"min": -0.5, "max": 0.5}},
            "joints": {"shoulder": {"position": {"min": -0.2, "max": 0.3}, "velocity": 0.25}},
        }
    )
    limits = controller.limits
    assert limits.velocity_max.tolist() == [0.5, 0.25, 0.5, 0.5]
    assert (limits.position_min[1], limits.position_max[1]) == (-0.2, 0.3)
    assert (limits.position_min[2], limits.position_max[2]) == (0.0, 0.04)  # URDF


@pytest.mark.parametrize("with_all", [False, True])
def test_an_override_that_empties_a_joints_box_is_named_where_it_was_written(with_all):
    """min 2 above the URDF's max 1 of 'shoulder': the error points at joint_limits.joints.shoulder, with the
    file, whether or not an 'all:' section is there (it named 'all:', or nothing, before)."""
    limits = {"joints": {"shoulder": {"position": {"min": 2.0}}}} | ({"all": {"velocity": 1.0}} if with_all else {})
    with pytest.raises(ConfigError, match=r"the position box \[2, .*\] is empty") as caught:
        gripper_controller(joint_limits=limits)
    assert caught.value.key_path == "joint_limits.joints.shoulder" and caught.value.file.endswith("inline.yaml")


def test_angular_task_components_use_the_angular_jacobian_rows():
    data = {
        "robot": {"urdf": "planar_6r.urdf"},
        "sampling_time": 0.001,
        "task": {"frame": "tip", "components": ["wz", "x", "y"]},
    }
    controller = Controller(config(data))
    assert controller.task_components == ("wz", "x", "y")  # J's rows in the order written
    q = np.array([0.3, -0.2, 0.4, 0.1, -0.5, 0.2])
    problem = controller.problem(q)
    _, _, jacobian = planar_closed_form(q)
    np.testing.assert_allclose(problem.J[1:], jacobian, atol=1e-12)
    np.testing.assert_allclose(problem.J[0], np.ones(6), atol=1e-12)  # every joint turns the tip about z


def test_package_urls_resolve_through_package_dirs(tmp_path):
    from example_robot_data.robots_loader import ROBOTS
    from example_robot_data.utils import getModelPath

    loader = ROBOTS["panda"]
    share = Path(getModelPath(f"{loader.path}/{loader.urdf_subpath}/{loader.urdf_filename}"))
    urdf = tmp_path / "one_link.urdf"
    urdf.write_text(
        '<robot name="one_link"><link name="base"/><link name="arm"><visual><geometry>'
        '<mesh filename="package://panda_description/meshes/visual/link1.dae"/></geometry></visual></link>'
        '<joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    data = {
        "robot": {"urdf": str(urdf), "package_dirs": [str(share)]},
        "sampling_time": 0.001,
        "task": {"frame": "arm", "components": ["x"]},
    }
    controller = Controller(config(data))
    visual = controller.robot.load_visual_model()
    assert visual.ngeoms == 1 and visual.geometryObjects[0].meshPath.endswith("link1.dae")
    # One joint: Pinocchio hands back its 6x1 Jacobian as a vector; the step still works.
    assert controller.problem(np.zeros(1)).J.shape == (1, 1)
    assert controller.step(np.zeros(1), [0.0]).dq.shape == (1,)


@pytest.mark.parametrize("name", ["kinova", "solo12", "talos_arm"])
def test_an_example_robot_data_robot_starts_from_its_own_posture_inside_its_limits(name):
    """These three started from all zeros (outside the limits, or singular) before."""
    import example_robot_data

    from sns_pin.config.schema import RobotSpec
    from sns_pin.robot import load_robot

    robot = load_robot(RobotSpec(None, name))
    model, q = robot.model, robot.q_reference
    assert "example-robot-data's posture" in robot.q_reference_source
    own = example_robot_data.load(name).q0
    turns = (q - own) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-12)  # the same angles, up to whole turns
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)


def test_a_urdf_without_posture_starts_from_its_neutral_configuration_moved_inside_the_limits(tmp_path):
    urdf = GRIPPER.read_text().replace('lower="-1.0" upper="1.0"', 'lower="0.5" upper="1.5"')
    assert 'lower="0.5"' in urdf
    path = tmp_path / "arm.urdf"
    path.write_text(urdf)
    from sns_pin.config.schema import RobotSpec
    from sns_pin.robot import load_robot

    robot = load_robot(RobotSpec(path, None))
    shoulder = robot.model.joints[robot.model.getJointId("shoulder")].idx_q
    assert robot.q_reference[shoulder] == pytest.approx(0.55)  # 5% of the range inside the lower limit
    assert "moved inside the limits: shoulder" in robot.q_reference_source


def test_the_visual_meshes_are_loaded_once_per_robot():
    """sns-pin simulate checks the meshes before the run and draws them after: one load, not two."""
    from dataclasses import replace

    controller = Controller.from_yaml(ROOT / "robots" / "panda.yaml")
    robot = controller.robot
    assert robot.load_visual_model() is robot.load_visual_model()
    copy = replace(robot, name="copy")
    assert copy.load_visual_model() is not robot.load_visual_model()  # a copy loads its own
