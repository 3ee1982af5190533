"""The YAML configuration: valid files parse, broken ones name file, key path, line and expectation."""

from __future__ import annotations

import math
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sns_pin import ConfigError, FrameNotFound, JointNotFound, SNSPinError
from sns_pin.config import load_config
from sns_pin.controller import Controller

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

VALID = """\
robot:
  urdf: {urdf}
sampling_time: 1e-3
task:
  frame: tip
  components: [y, x]
joint_limits:
  all:
    position: {{min: -1.5, max: 1.5}}
    velocity: 1
  joints:
    joint3: {{velocity: {{min: -2, max: 2}}, acceleration: 5}}
control_points:
  - name: elbow
    frame: joint3
    components: [y]
    position: {{min: -1, max: 1}}
    velocity: 0.8
  - name: mid
    parent: link2
    offset: {{xyz: [0.25, 0, 0]}}
    components: [x, y]
    position: {{max: [2, 1]}}
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "robot.yaml"
    path.write_text(textwrap.dedent(text).format(urdf=ROBOTS / "planar_6r.urdf"))
    return path


def test_valid_config_parses_with_ints_and_floats(tmp_path):
    config = load_config(write(tmp_path, VALID))
    assert config.sampling_time == 1e-3
    assert config.task.components == ("y", "x")  # as written: J's rows and the gains follow it
    assert config.joint_limits.all.velocity.max == (1.0,) and isinstance(config.joint_limits.all.velocity.max[0], float)
    elbow, mid = config.control_points
    assert elbow.velocity.min == (-0.8,) and elbow.position.max == (1.0,)
    assert mid.position.min == (-math.inf, -math.inf) and mid.position.max == (2.0, 1.0)
    assert mid.xyz == (0.25, 0.0, 0.0) and mid.rpy == (0.0, 0.0, 0.0)


def test_valid_config_builds_a_controller_with_named_rows(tmp_path):
    controller = Controller.from_yaml(write(tmp_path, VALID))
    assert controller.row_names == (
        "joint1",
        "joint2",
        "joint3",
        "joint4",
        "joint5",
        "joint6",
        "elbow.y",
        "mid.x",
        "mid.y",
    )
    row = controller.row_names.index("joint3")
    assert controller.limits.velocity_max[row] == 2.0 and controller.limits.acceleration_max[row] == 5.0
    assert controller.limits.acceleration_min[row] == -5.0
    assert controller.limits.position_max[0] == 1.5


def replace(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# (name, YAML text, key path, line or None, a fragment of the message)
BROKEN = [
    ("invalid_yaml", "robot: [urdf: \n  - :", "<root>", 2, "invalid YAML"),
    ("empty_file", "", "<root>", 1, "the file is empty"),
    ("comment_only", "# nothing here\n", "<root>", 1, "the file is empty"),
    ("not_a_mapping", "- robot\n- task\n", "<root>", 1, "expected a mapping with keys robot"),
    ("unknown_top_key", VALID + "controlpoints: []\n", "controlpoints", 24, "did you mean 'control_points'"),
    ("missing_task", VALID.split("task:")[0], "<root>", 1, "exactly one of 'task' and 'tasks'"),
    (
        "unknown_nested_key",
        replace(VALID, "    velocity: 0.8", "    speed: 0.8"),
        "control_points[0].speed",
        18,
        "unknown key 'speed'",
    ),
    (
        "wrong_length",
        replace(VALID, "position: {{max: [2, 1]}}", "position: {{max: [2, 1, 3]}}"),
        "control_points[1].position.max",
        23,
        "a number or a list of 2 numbers",
    ),
    (
        "text_for_number",
        replace(VALID, "position: {{min: -1, max: 1}}", "position: {{min: -1, max: 1m}}"),
        "control_points[0].position.max",
        17,
        "got the text '1m'",
    ),
    (
        "min_greater_than_max",
        replace(VALID, "position: {{min: -1, max: 1}}", "position: {{min: 1, max: -1}}"),
        "control_points[0].position",
        17,
        "min > max",
    ),
    (
        "nonpositive_sampling_time",
        replace(VALID, "sampling_time: 1e-3", "sampling_time: 0"),
        "sampling_time",
        3,
        "expected a positive number in s",
    ),
    (
        "negative_sampling_time",
        replace(VALID, "sampling_time: 1e-3", "sampling_time: -0.001"),
        "sampling_time",
        3,
        "expected a positive number in s",
    ),
    ("missing_urdf", replace(VALID, "urdf: {urdf}", "urdf: nowhere.urdf"), "robot.urdf", 2, "no such URDF file"),
    (
        "two_robot_sources",
        replace(VALID, "urdf: {urdf}", "urdf: {urdf}\n  example_robot_data: panda"),
        "robot",
        1,
        "exactly one robot source",
    ),
    (
        "bad_component",
        replace(VALID, "components: [y, x]", "components: [y, q]"),
        "task.components[1]",
        6,
        "one of x, y, z, wx, wy, wz",
    ),
    (
        "duplicate_component",
        replace(VALID, "components: [y, x]", "components: [y, y]"),
        "task.components",
        6,
        "distinct components",
    ),
    (
        "velocity_box_without_zero",
        replace(VALID, "velocity: 0.8", "velocity: {{min: 0.1, max: 0.8}}"),
        "control_points[0].velocity",
        18,
        "excludes 0",
    ),
    (
        "frame_and_parent",
        replace(VALID, "    frame: joint3", "    frame: joint3\n    parent: link1"),
        "control_points[0]",
        14,
        "exactly one of 'frame' and 'parent'",
    ),
    (
        "boolean_for_number",
        replace(VALID, "velocity: 1\n", "velocity: true\n"),
        "joint_limits.all.velocity",
        10,
        "got the boolean True",
    ),
    (
        "offset_wrong_length",
        replace(VALID, "offset: {{xyz: [0.25, 0, 0]}}", "offset: {{xyz: [0.25, 0]}}"),
        "control_points[1].offset.xyz",
        21,
        "a list of 3",
    ),
    (
        "control_points_not_a_list",
        VALID.split("control_points:")[0] + "control_points: 3\n",
        "control_points",
        13,
        "a list of control points",
    ),
    (
        "duplicate_point_name",
        replace(VALID, "  - name: mid", "  - name: elbow"),
        "control_points[1]",
        19,
        "duplicate control point name",
    ),
    (
        "number_for_mapping",
        replace(VALID, "    offset: {{xyz: [0.25, 0, 0]}}", "    offset: 10.0"),
        "control_points[1].offset",
        21,
        "got the number 10.0 (expected a mapping with keys xyz, rpy)",
    ),
    (
        "dotted_point_name",
        replace(VALID, "  - name: mid", "  - name: m.id"),
        "control_points[1].name",
        19,
        "holds a '.': its rows are named NAME.x",
    ),
    (
        "margin_empties_box",
        replace(VALID, "    velocity: 0.8", "    velocity: 0.8\n    margin: 1.5"),
        "control_points[0].margin",
        19,
        "empties the position box",
    ),
    ("infinite_number", replace(VALID, "sampling_time: 1e-3", "sampling_time: .inf"), "sampling_time", 3, "finite"),
    (
        "duplicate_key",
        replace(VALID, "sampling_time: 1e-3", "sampling_time: 1e-3\nsampling_time: 2e-3"),
        "sampling_time",
        4,
        "appears twice",
    ),
    ("base_60_number", replace(VALID, "sampling_time: 1e-3", "sampling_time: 1:30"), "sampling_time", 3, "base-60"),
    (
        "locked_joints_number",
        replace(VALID, "urdf: {urdf}", "urdf: {urdf}\n  locked_joints: 5"),
        "robot.locked_joints",
        3,
        "a list of joint names, or a mapping",
    ),
    (
        "joint_limits_joints_list",
        replace(VALID, "    joint3: {{velocity", "    - joint3: {{velocity"),
        "joint_limits.joints",
        11,
        "a mapping of joint names to limits",
    ),
]


@pytest.mark.parametrize(
    ("text", "key_path", "line", "fragment"), [case[1:] for case in BROKEN], ids=[case[0] for case in BROKEN]
)
def test_broken_config_is_rejected_with_a_located_message(tmp_path, text, key_path, line, fragment):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    error = caught.value
    message = str(error)
    assert isinstance(error, SNSPinError)
    assert message.startswith(str(path)), message
    assert error.key_path == ("" if key_path == "<root>" else key_path), message
    assert f": {key_path}: " in message
    if line is not None:
        assert error.line == line, message
        assert f"{path}:{line}:" in message
    assert fragment in message


def test_there_are_at_least_fifteen_distinct_broken_configs():
    assert len({case[0] for case in BROKEN}) >= 15
    assert len({case[4] for case in BROKEN}) >= 15


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read the file"):
        load_config(tmp_path / "absent.yaml")


# Errors found against the model: unknown frames and joints list the closest names.
def test_unknown_frame_lists_close_matches(tmp_path):
    path = write(tmp_path, replace(VALID, "    frame: joint3", "    frame: jiont3"))
    with pytest.raises(FrameNotFound) as caught:
        Controller.from_yaml(path)
    error = caught.value
    assert error.frame == "jiont3" and "joint3" in error.close
    assert error.key_path == "control_points[0].frame" and error.line == 15
    assert re.search(r"closest: joint3", str(error)) and str(path) in str(error)


def test_unknown_task_frame_and_parent_frame(tmp_path):
    with pytest.raises(FrameNotFound, match=r"task.frame: no frame named 'tpi'.*closest: tip"):
        Controller.from_yaml(write(tmp_path, replace(VALID, "frame: tip", "frame: tpi")))
    with pytest.raises(FrameNotFound, match=r"control_points\[1\].parent: .*'lnk2'.*closest: link2"):
        Controller.from_yaml(write(tmp_path, replace(VALID, "parent: link2", "parent: lnk2")))


def test_unknown_joint_in_limits_lists_close_matches(tmp_path):
    path = write(tmp_path, replace(VALID, "    joint3: {{velocity", "    joint_3: {{velocity"))
    with pytest.raises(JointNotFound) as caught:
        Controller.from_yaml(path)
    assert caught.value.close[0] == "joint3"
    assert caught.value.key_path == "joint_limits.joints.joint_3" and caught.value.line == 12


def test_new_frame_name_must_not_exist(tmp_path):
    with pytest.raises(ConfigError, match="a frame named 'link1' already exists"):
        Controller.from_yaml(write(tmp_path, replace(VALID, "  - name: mid", "  - name: link1")))


def test_unknown_example_robot_lists_close_names(tmp_path):
    text = replace(VALID, "urdf: {urdf}", "example_robot_data: pandaa")
    with pytest.raises(ConfigError, match=r"robot.example_robot_data: example-robot-data has no robot 'pandaa'.*panda"):
        Controller.from_yaml(write(tmp_path, text))


def test_shipped_configs_are_valid():
    """Every shipped file builds a controller whose rows are its joints' and its points' (one row per component
    or half-space) and whose task levels are the file's."""
    paths = sorted(ROBOTS.glob("*.yaml"))
    assert len(paths) >= 9
    for path in paths:
        config = load_config(path)
        controller = Controller(config)
        points = sum(len(p.components) + len(p.half_spaces) for p in config.control_points)
        assert np.count_nonzero(controller.rows.cartesian) == points, path.name
        assert len(controller.task_sizes) == len(config.tasks), path.name


def test_an_omitted_end_of_a_joint_box_keeps_the_urdfs(tmp_path):
    text = replace(
        VALID,
        "    position: {{min: -1.5, max: 1.5}}\n    velocity: 1\n",
        "    position: {{min: -0.5}}\n    velocity: {{max: 0.5}}\n",
    )
    controller = Controller.from_yaml(write(tmp_path, text))
    limits = controller.limits
    assert (limits.position_min[0], limits.position_max[0]) == (-0.5, pytest.approx(math.pi / 2))
    assert (limits.velocity_min[0], limits.velocity_max[0]) == (-1.0, 0.5)  # URDF: 1 rad/s


def test_the_universe_is_not_a_joint(tmp_path):
    with pytest.raises(JointNotFound, match="no joint named 'universe'"):
        Controller.from_yaml(write(tmp_path, replace(VALID, "    joint3: {{velocity", "    universe: {{velocity")))


def test_locking_every_joint_is_rejected(tmp_path):
    locked = "\n  locked_joints: [joint1, joint2, joint3, joint4, joint5, joint6]"
    with pytest.raises(ConfigError, match="no joint left to move"):
        Controller.from_yaml(write(tmp_path, replace(VALID, "urdf: {urdf}", "urdf: {urdf}" + locked)))


def test_one_robot_serves_two_controllers(tmp_path):
    from sns_pin import Robot, load_robot

    config = load_config(write(tmp_path, VALID))
    robot = load_robot(config.robot)
    assert isinstance(robot, Robot)
    frames = robot.model.nframes
    first, second = Controller(config, robot=robot), Controller(config, robot=robot)
    assert robot.model.nframes == frames
    assert first.model is not second.model and first.model.existFrame("mid")
