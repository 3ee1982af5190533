"""The stack of tasks from YAML: ``robots/panda_stack.yaml`` at both control levels, and the ``tasks:`` format.

Level 1 is the TCP position along a path that reaches beyond what a vertical gripper allows, level 2 the
TCP orientation (pointing down), level 3 the reference posture, under the table bounds of the Panda.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from sns_pin import ConfigError, Controller, InputError, JointNotFound, SNSStatus, StackResult, solve_stack
from sns_pin.config.reader import Node
from sns_pin.config.schema import parse_config
from sns_pin.simulation.run import simulate
from sns_pin.simulation.trajectory import Trajectory

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
FILES = {"velocity": "panda_stack.yaml", "acceleration": "panda_stack_acceleration.yaml"}
#: After the first 0.5 s (the path's feed-forward starts with a jump, which the acceleration level absorbs
#: in about 0.3 s).
SETTLED = 0.5


def _runs(name: str) -> tuple[Controller, Trajectory, Trajectory]:
    """The stack's run, and the run of its level 1 alone."""
    controller = Controller.from_yaml(ROBOTS / name)
    alone = Controller(dataclasses.replace(controller.config, tasks=controller.config.tasks[:1]))
    return controller, simulate(controller, progress=False), simulate(alone, progress=False)


@pytest.fixture(scope="module", params=list(FILES))
def runs(request):
    return _runs(FILES[request.param])


def test_the_stack_holds_every_bound_at_every_step(runs):
    _, trajectory, _ = runs
    assert trajectory.level_names == ("panda_hand_tcp: x y z", "panda_hand_tcp: wx wy wz", "posture")
    assert not trajectory.interrupted and "infeasible" not in set(trajectory.level_status.ravel())
    excess = trajectory.excess()
    joints, cartesian = trajectory.joint_rows, trajectory.cartesian_rows
    assert excess["position"][joints].max() <= 1e-12
    assert excess["velocity"].max() <= 1e-9
    if trajectory.control_level == "acceleration":
        assert excess["acceleration"].max() <= 1e-9 * 10.0
    position_error, _ = trajectory.prediction_errors()  # a Cartesian row holds to its one-period prediction error
    assert np.all(excess["position"][cartesian] <= position_error[cartesian])
    wrist_z = trajectory.row_names.index("wrist.z")
    assert trajectory.a[:, wrist_z].min() >= 0.25 - 1e-6  # the table


def test_no_lower_level_disturbs_a_higher_one(runs):
    """At every step a level that is met has ``J_k dq = s_k xdot_k`` to rounding, whatever the levels below."""
    _, trajectory, _ = runs
    met = np.isin(trajectory.level_status[:, :2], ("ok", "scaled"))
    assert met[:, 0].all()  # the position is always met (scaled where the bounds stop it)
    assert trajectory.level_residual[:, :2][met].max() <= 1e-9


def test_level_one_tracks_as_it_does_alone(runs):
    _, trajectory, alone = runs
    settled = trajectory.t >= SETTLED
    stacked, single = trajectory.level_error[settled, 0].max(), alone.level_error[settled, 0].max()
    assert stacked <= 1.2 * single + 5e-5  # m: the same tracking, whatever the orientation and posture do
    assert trajectory.level_error[-1, 0] <= 1e-4


def test_the_orientation_gives_way_only_while_it_is_impossible(runs):
    _, trajectory, _ = runs
    given_way = trajectory.level_status[:, 1] != "ok"
    settled = trajectory.t >= SETTLED
    assert given_way[settled].sum() >= 200  # the path goes where a vertical gripper cannot follow
    last = np.flatnonzero(given_way).max()
    assert trajectory.t[last] <= trajectory.t[-1] - 0.3  # exact again before the end
    assert trajectory.level_error[-1, 1] <= 1e-3  # rad: pointing down again
    held = settled & (trajectory.t < trajectory.t[np.flatnonzero(given_way[settled]).min() + np.argmax(settled)])
    assert trajectory.level_error[held, 1].max() <= 1e-3  # and kept until the path makes it impossible


def test_the_posture_uses_only_what_the_pose_leaves(runs):
    """Level 3 moves the arm only in the null space of levels 1-2: removing it changes neither's motion."""
    controller, trajectory, _ = runs
    two = Controller(dataclasses.replace(controller.config, tasks=controller.config.tasks[:2]))
    sizes = controller.task_sizes
    for k in np.linspace(0, len(trajectory) - 1, 12).astype(int):
        state = (trajectory.q[k],) if controller.level == "velocity" else (trajectory.q[k], trajectory.dq[k])
        command = np.random.default_rng(int(k)).normal(size=sum(sizes))
        full, pose = controller.step(*state, command), two.step(*state, command[: sizes[0] + sizes[1]])
        problem = controller.problem(*state)
        for level in problem.tasks[:2]:
            np.testing.assert_allclose(level.J @ full.dq, level.J @ pose.dq, atol=1e-9)
        assert full.scales[:2] == pytest.approx(pose.scales)


def test_a_stacked_step_takes_the_commands_concatenated():
    controller = Controller.from_yaml(ROBOTS / "panda_stack.yaml")
    assert controller.stacked and controller.task_sizes == (3, 3, 7)
    q = controller.robot.q_reference
    result = controller.step(q, np.r_[0.1, 0.0, 0.0, np.zeros(3), 0.2 * np.ones(7)])
    assert isinstance(result, StackResult) and result.statuses[:2] == (SNSStatus.OK, SNSStatus.OK)
    problem = controller.problem(q)
    levels = [
        (level.J, command)
        for level, command in zip(problem.tasks, [np.r_[0.1, 0, 0], np.zeros(3), 0.2 * np.ones(7)], strict=True)
    ]
    expected = solve_stack(levels, problem.A, problem.b_min, problem.b_max)
    np.testing.assert_array_equal(result.dq, expected.dq)
    assert problem.tasks[2].frame is None and problem.tasks[2].components[0] == "panda_joint1"
    np.testing.assert_allclose(problem.tasks[2].error, 0.0, atol=1e-15)  # at the reference posture
    with pytest.raises(InputError, match=r"xdot: expected shape \(13,\)"):
        controller.step(q, np.zeros(3))


# --- the tasks: format ---------------------------------------------------------------------------------------
def _parsed(**changes):
    data = yaml.safe_load((ROBOTS / "panda_stack.yaml").read_text())
    for key, value in changes.items():
        data["tasks"][int(key[1:])] = value
    return parse_config(Node.from_data(data, file=ROBOTS / "inline.yaml"))


def test_the_levels_are_read_with_their_gains_and_postures():
    config = _parsed(t2={"posture": {"q": [0.0] * 7, "joints": ["panda_joint1", "panda_joint7"], "gain": [3.0, 4.0]}})
    position, orientation, posture = config.tasks
    assert (position.frame, position.components, position.gain) == ("panda_hand_tcp", ("x", "y", "z"), None)
    assert config.simulation.gain == (50.0, 50.0, 50.0)
    assert orientation.gain == (20.0, 20.0, 20.0) and orientation.path is None
    assert posture.is_posture and posture.components == ("panda_joint1", "panda_joint7")
    assert posture.gain == (3.0, 4.0) and posture.posture == (0.0,) * 7
    controller = Controller(config)
    assert controller.task_sizes == (3, 3, 2)
    np.testing.assert_array_equal(controller.problem(controller.robot.q_reference).tasks[2].J[1], np.eye(7)[6])


@pytest.mark.parametrize(
    ("changes", "fragment", "key_path"),
    [
        ({"t0": {"posture": {"q": "reference"}}}, "the first task level is a posture task", "tasks[0]"),
        (
            {"t1": {"frame": "panda_hand_tcp", "components": ["wx"], "damping": 3.0}},
            "acceleration level",
            "tasks[1].damping",
        ),
        (
            {"t2": {"posture": {"joints": ["panda_joint1", "panda_joint1"]}}},
            "distinct joint names",
            "tasks[2].posture.joints",
        ),
        ({"t2": {"posture": {"gain": -1.0}}}, "positive gains", "tasks[2].posture.gain"),
        ({"t0": {"frame": "panda_hand_tcp", "components": ["x", "y", "z"], "gain": 5.0}}, "given twice", "tasks"),
    ],
)
def test_bad_levels_name_their_key(changes, fragment, key_path):
    with pytest.raises(ConfigError, match=fragment) as caught:
        _parsed(**changes)
    assert caught.value.key_path == key_path


def test_a_posture_of_an_unknown_joint_or_the_wrong_size_is_named():
    with pytest.raises(JointNotFound, match="panda_joint1") as caught:
        Controller(_parsed(t2={"posture": {"joints": ["panda_joint_1"]}}))
    assert "tasks[2]" in str(caught.value)
    with pytest.raises(ConfigError, match="3 values for the model's 7"):
        Controller(_parsed(t2={"posture": {"q": [0.0, 0.0, 0.0]}}))


def test_each_frame_level_logs_its_target_and_the_animation_draws_it(tmp_path):
    """Level 2's target is the held orientation at the TCP; the animation has a triad for it."""
    import base64
    import re

    from sns_pin.viewer import export_html

    controller = Controller.from_yaml(ROBOTS / "panda_stack.yaml")
    short = dataclasses.replace(controller.config.simulation, durations=(0.2,), hold=0.05)
    trajectory = simulate(controller, short, progress=False)
    start = controller.problem(trajectory.q[0])
    np.testing.assert_allclose(
        trajectory.level_target[:, 1, :3, :3],
        np.broadcast_to(start.tasks[1].rotation, (len(trajectory), 3, 3)),
        atol=1e-12,
    )
    tcp = np.array([controller.problem(q).tasks[1].position for q in trajectory.q[::50]])
    np.testing.assert_allclose(trajectory.level_target[::50, 1, :3, 3], tcp, atol=1e-12)
    np.testing.assert_allclose(trajectory.level_target[:, 0, :3, 3], trajectory.x_des, atol=1e-12)
    np.testing.assert_array_equal(trajectory.level_target[:, 2], np.broadcast_to(np.eye(4), (len(trajectory), 4, 4)))
    html = export_html(controller, trajectory, tmp_path / "animation.html").read_text()
    commands = [base64.b64decode(blob) for blob in re.findall(r"base64,([A-Za-z0-9+/=]+)\"", html)]
    assert any(b"path/level2" in command for command in commands)
    assert not any(b"path/level3" in command for command in commands)  # the posture has no pose


def test_a_lower_frame_level_follows_its_own_path():
    """A frame level below the first takes ``path:`` (waypoints, orientations) as ``simulation: path`` does."""
    data = yaml.safe_load((ROBOTS / "panda_stack.yaml").read_text())
    data["simulation"] = {"gain": 50, "hold": 0.3}  # level 1 holds the TCP still
    turn = {"waypoints": [{"relative": []}, {"relative": []}], "duration": 0.5}
    turn["orientations"] = ["start", {"rpy": [3.1415926535, 0.3, 0.0]}]  # tilt the gripper by 0.3 rad
    data["tasks"][1]["path"] = turn
    config = parse_config(Node.from_data(data, file=ROBOTS / "inline.yaml"))
    assert len(config.tasks[1].path.waypoints) == 2 and config.tasks[1].path.orientations[0] is None
    trajectory = simulate(Controller(config), progress=False)
    assert trajectory.level_error[:, 0].max() <= 1e-6  # the TCP stays where it was
    import pinocchio as pin

    np.testing.assert_allclose(
        trajectory.level_target[-1, 1, :3, :3], pin.rpy.rpyToMatrix(3.1415926535, 0.3, 0.0), atol=1e-9
    )
    assert trajectory.t[-1] == pytest.approx(0.5)  # the run lasts until every level's path has ended
    assert trajectory.level_error[-1, 1] <= 1e-4  # rad: the orientation followed its path
