"""The acceleration level (``control_level: acceleration``), from YAML to the logs of the shipped scenarios.

- Config: the level, per-row acceleration boxes (``a`` or ``{min, max}``), ``damping`` and ``dq0``, with
  errors that name the key; every bounded row needs an acceleration box.
- The problem: Pinocchio's drifts (``J̇ dq``) match finite differences; the C assembly is numpy's to the bit.
- The runs (``robots/planar_6r_acceleration.yaml``, ``robots/panda_acceleration.yaml``): joint positions
  inside their limits to rounding, joint and Cartesian velocities and accelerations inside their boxes
  (Cartesian positions up to the measured one-period prediction error), a continuous joint
  velocity, the planar tracking error below 1 mm from 0.5 s while the path is reachable, fewer
  saturation-set changes on the Panda than at the velocity level, and a hard start that brakes in time.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from sns_pin import ConfigError, Controller, InputError
from sns_pin.config import load_config
from sns_pin.config.reader import Node
from sns_pin.config.schema import parse_config
from sns_pin.constraints import assembly
from sns_pin.simulation.run import simulate
from sns_pin.simulation.trajectory import Trajectory

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

#: Rounding allowed on a joint position, rad: the double integrator is exact for a joint.
JOINT_ROUNDING = 1e-12


def _run(name: str) -> tuple[Controller, Trajectory]:
    controller = Controller.from_yaml(ROBOTS / name)
    return controller, simulate(controller, progress=False)


@pytest.fixture(scope="module")
def planar():
    return _run("planar_6r_acceleration.yaml")


@pytest.fixture(scope="module")
def panda():
    return _run("panda_acceleration.yaml")


def _config(text: str, **changes) -> dict:
    data = yaml.safe_load((ROBOTS / text).read_text())
    for path, value in changes.items():
        node = data
        *parents, key = path.split(".")
        for parent in parents:
            node = node[int(parent)] if parent.isdigit() else node[parent]
        if value is None:
            del node[key]
        else:
            node[key] = value
    return data


def _parsed(data: dict):
    return parse_config(Node.from_data(data, file=ROBOTS / "inline.yaml"))


# --- config --------------------------------------------------------------------------------------------------
def test_the_level_and_the_acceleration_boxes_are_read():
    config = _parsed(_config("planar_6r_acceleration.yaml", **{"control_points.0.acceleration": {"min": -4, "max": 6}}))
    assert config.control_level == "acceleration"
    assert config.simulation.gain == (2500.0, 2500.0) and config.simulation.damping == (100.0, 100.0)
    controller = Controller(config)
    row = controller.row_names.index("cp2.y")
    assert (controller.limits.acceleration_min[row], controller.limits.acceleration_max[row]) == (-4.0, 6.0)
    joint = controller.row_names.index("joint1")
    assert (controller.limits.acceleration_min[joint], controller.limits.acceleration_max[joint]) == (-10.0, 10.0)


@pytest.mark.parametrize(
    ("changes", "key_path", "fragment"),
    [
        ({"control_level": "jerk"}, "control_level", "velocity"),
        ({"joint_limits.all.acceleration": {"min": 1.0, "max": 2.0}}, "joint_limits.all.acceleration", "min < 0 < max"),
        ({"simulation.damping": [100, -1]}, "simulation.damping", "positive"),
        ({"control_level": "velocity"}, "null_space_damping", "acceleration level"),
        ({"control_level": "velocity", "null_space_damping": None}, "simulation.damping", "acceleration level"),
    ],
)  # fmt: skip
def test_bad_acceleration_settings_name_their_key(changes, key_path, fragment):
    with pytest.raises(ConfigError) as caught:
        _parsed(_config("planar_6r_acceleration.yaml", **changes))
    assert caught.value.key_path == key_path and fragment in str(caught.value)


@pytest.mark.parametrize(
    ("missing", "key_path"),
    [("joint_limits.all.acceleration", "joint_limits.all.acceleration"),
     ("control_points.2.acceleration", "control_points[2].acceleration")],
)  # fmt: skip
def test_a_bounded_row_without_an_acceleration_box_is_refused(missing, key_path):
    config = _parsed(_config("planar_6r_acceleration.yaml", **{missing: None}))
    with pytest.raises(ConfigError) as caught:
        Controller(config)
    assert caught.value.key_path == key_path and "acceleration box [-inf, inf] is not finite" in str(caught.value)


def test_a_one_sided_override_keeps_the_other_end_and_an_open_box_names_its_key():
    data = _config("planar_6r_acceleration.yaml")
    data["joint_limits"]["joints"] = {"joint1": {"acceleration": {"min": -5.0}}}
    controller = Controller(_parsed(data))
    row = controller.row_names.index("joint1")
    assert (controller.limits.acceleration_min[row], controller.limits.acceleration_max[row]) == (-5.0, 10.0)
    data = _config("planar_6r_acceleration.yaml", **{"control_points.1.acceleration": {"min": -5.0}})
    with pytest.raises(ConfigError, match=r"\[-5, inf\] is not finite") as caught:
        Controller(_parsed(data))
    assert caught.value.key_path == "control_points[1].acceleration"


def test_dq0_of_the_wrong_length_names_its_key():
    config = _parsed(_config("planar_6r_acceleration.yaml", **{"simulation.dq0": [0.0, 1.0]}))
    with pytest.raises(ConfigError, match="nv = 6") as caught:
        simulate(Controller(config), progress=False)
    assert caught.value.key_path == "simulation.dq0"


def test_each_level_takes_its_own_arguments(planar):
    controller, _ = planar
    q = controller.robot.q_reference
    with pytest.raises(InputError, match="^dq: "):
        controller.problem(q)
    with pytest.raises(TypeError, match="step\\(q, dq, xddot\\)"):
        controller.step(q, np.zeros(2))
    with pytest.raises(InputError, match="^dq: "):
        controller.step(q, np.full(6, np.nan), np.zeros(2))
    with pytest.raises(InputError, match="^xddot: holds NaN"):
        controller.step(q, np.zeros(6), np.array([0.0, np.inf]))
    with pytest.raises(InputError, match="^xddot: holds 1e\\+120 at index \\[1\\]; entries beyond"):
        controller.step(q, np.zeros(6), np.array([0.0, 1e120]))
    with pytest.raises(InputError, match="^dq: the acceleration level needs the joint velocity"):
        controller.step(q, None, np.zeros(2))
    with pytest.raises(InputError, match="^xddot: expected shape"):
        controller.solve(controller.problem(q, np.zeros(6)), np.zeros(3))
    velocity_level = Controller.from_yaml(ROBOTS / "planar_6r.yaml")
    with pytest.raises(InputError, match="^dq: "):
        velocity_level.problem(q, np.zeros(6))


# --- the problem ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["planar_6r_acceleration.yaml", "panda_acceleration.yaml"])
def test_the_drifts_are_the_derivative_of_the_row_and_task_velocities(name):
    """With ``ddq = 0``, ``d/dt (A(q) dq)`` is the rows' drift and ``d/dt (J(q) dq)`` the task's."""
    import pinocchio as pin

    controller = Controller.from_yaml(ROBOTS / name)
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(controller.model) * 0.5
    dq = rng.uniform(-1.0, 1.0, controller.model.nv)
    problem = controller.problem(q, dq)
    h = 1e-6
    ahead, behind = (controller.problem(pin.integrate(controller.model, q, s * h * dq), dq) for s in (1, -1))
    row_rate = (ahead.A @ dq - behind.A @ dq) / (2 * h)
    task_rate = (ahead.J @ dq - behind.J @ dq) / (2 * h)
    np.testing.assert_allclose(problem.row_drift, row_rate, atol=1e-6)
    np.testing.assert_allclose(problem.task_drift, task_rate, atol=1e-6)
    np.testing.assert_allclose(problem.row_velocity, problem.A @ dq, atol=1e-12)
    assert np.all(problem.row_drift[~controller.rows.cartesian] == 0.0)


@pytest.mark.parametrize("name", ["panda.yaml", "panda_acceleration.yaml"])
def test_each_step_reads_the_frames_where_pinocchio_just_placed_them(name):
    """The controller reads frame positions (and ``data.dJ``) through views it holds of its Pinocchio data: after
    each call the rows and drifts are those of fresh placements at that state, never the previous state's."""
    import pinocchio as pin

    controller = Controller.from_yaml(ROBOTS / name)
    model, plan, fresh = controller.model, controller._plan, controller.model.createData()
    acceleration = controller.level == "acceleration"
    rng = np.random.default_rng(19)
    lwa, T = pin.LOCAL_WORLD_ALIGNED, controller.sampling_time
    for _ in range(10):
        q, dq = pin.randomConfiguration(model), rng.uniform(-2.0, 2.0, model.nv)
        problem = controller.problem(q, dq) if acceleration else controller.problem(q)
        pin.computeJointJacobiansTimeVariation(model, fresh, q, dq)
        jacobians = [pin.getFrameJacobian(model, fresh, f, lwa) for f in plan.jacobian_frames]
        places = [pin.updateFramePlacement(model, fresh, f).translation.copy() for f in plan.jacobian_frames]
        tasks = len(plan.task_frames)
        motion = (dq, fresh.dJ.copy(order="F"), places[:tasks]) if acceleration else None
        expected = plan.assemble_numpy(jacobians, places[tasks:], q, T, controller._limits, motion)
        np.testing.assert_allclose(problem.row_position, expected[2], rtol=0.0, atol=1e-12)
        if acceleration:
            np.testing.assert_allclose(problem.task_drift, expected[5], rtol=0.0, atol=1e-9)
            np.testing.assert_allclose(problem.row_drift, expected[4], rtol=0.0, atol=1e-9)


def test_a_copied_controller_reads_its_own_frames():
    """``copy.deepcopy`` gives a controller with its own Pinocchio data, whose views it takes anew: its rows are
    those of its own state, not copies of the original's numbers, nor the original's data."""
    import copy

    import pinocchio as pin

    original = Controller.from_yaml(ROBOTS / "panda_acceleration.yaml")
    twin = copy.deepcopy(original)
    rng = np.random.default_rng(23)
    for _ in range(3):
        q, dq = pin.randomConfiguration(original.model), rng.uniform(-1.0, 1.0, original.model.nv)
        mine = twin.problem(q, dq)
        original.problem(pin.randomConfiguration(original.model), dq)  # moves the original's data only
        theirs = original.problem(q, dq)
        for field in ("row_position", "row_drift", "task_drift", "b_min", "b_max"):
            np.testing.assert_array_equal(getattr(mine, field), getattr(theirs, field), err_msg=field)


def _scaled_mimic_chain():
    """Three revolute joints, the third following the first at 2.5 times its speed (a URDF ``<mimic>``)."""
    import pinocchio as pin

    inertia = '<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'
    links = "".join(f'<link name="l{i}">{inertia}</link>' for i in range(4))

    def joint(i, axis, extra=""):
        return (
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="0.3 0.1 0.2"/><axis xyz="{axis}"/><limit lower="-3" upper="3" effort="1" velocity="1"/>'
            f"{extra}</joint>"
        )

    mimic = '<mimic joint="j1" multiplier="2.5" offset="0.1"/>'
    urdf = f'<robot name="chain">{links}{joint(1, "0 0 1")}{joint(2, "0 1 0")}{joint(3, "1 0 0", mimic)}</robot>'
    return pin.buildModelFromXML(urdf, mimic=True)


def _jacobian_rate(model, q, dq, frame, h=1e-6):
    """``d/dt (J_f(q) dq)`` at fixed ``dq``: the central difference of the frame's ``LOCAL_WORLD_ALIGNED``
    Jacobian along ``dq``, times ``dq``."""
    import pinocchio as pin

    data = model.createData()

    def jacobian(at):
        pin.computeJointJacobians(model, data, at)
        return pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)

    ahead, behind = (jacobian(pin.integrate(model, q, s * h * dq)) for s in (1.0, -1.0))
    return (ahead - behind) @ dq / (2.0 * h)


@pytest.mark.parametrize("robot", ["humanoid", "panda with its mimic finger", "chain with a scaled mimic"])
@pytest.mark.parametrize("path", ["C", "numpy"])
def test_the_frame_drifts_are_pinocchios_on_a_tree_and_with_a_mimic_joint(path, robot, monkeypatch):
    """The assembly's drifts (from ``data.dJ``, each frame's support and position: ``frame_drift``) on every
    frame of Pinocchio's sample humanoid (a free-flyer, four limbs), of the Panda with both fingers (the second
    a mimic joint: ``data.dJ`` has a column more than ``dq``) and of a chain whose mimic joint moves at 2.5
    times its leader: a column outside a frame's support, a wrong transport term, a mimic column left out or
    its scaling lost fails it.

    The oracle is ``getFrameJacobianTimeVariation(..., LOCAL_WORLD_ALIGNED) @ dq``, and on the scaled chain the
    central difference of ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED) @ dq`` along ``dq``: there Pinocchio
    4.1's time variation is off for the frames the mimic joint moves (by 1.17 at ``q = (0.3, -0.4)``,
    ``dq = (0.7, -1.1)``, where the difference and the drift agree to 1e-8)."""
    import pinocchio as pin

    from sns_pin.config import RobotSpec
    from sns_pin.robot.model import load_robot

    if path == "numpy":
        monkeypatch.setattr(assembly, "_assembly", None)
    elif not assembly.C_ASSEMBLY:
        pytest.skip("the C assembly was not built")
    if robot == "humanoid":
        model = pin.buildSampleModelHumanoid()
    elif robot.startswith("panda"):
        model = load_robot(RobotSpec(None, "panda")).model
    else:
        model = _scaled_mimic_chain()
    assert (model.nvExtended > model.nv) == (robot != "humanoid")
    data = model.createData()
    frames = list(range(1, model.nframes))
    plan = assembly.Plan.build([(f, r) for f in frames for r in range(6)], (), model)
    rng = np.random.default_rng(13)
    lwa = pin.LOCAL_WORLD_ALIGNED
    for _ in range(20):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        q = np.clip(q, model.lowerPositionLimit, model.upperPositionLimit)
        dq = rng.uniform(-3.0, 3.0, model.nv)
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        jacobians = [pin.getFrameJacobian(model, data, f, lwa) for f in plan.jacobian_frames]
        places = [pin.updateFramePlacement(model, data, f).translation for f in plan.task_frames]
        task_drift = plan.assemble(jacobians, [], q, 1e-3, np.zeros((7, 0)), (dq, data.dJ, places))[5]
        if robot.startswith("chain"):
            expected, tolerance = np.concatenate([_jacobian_rate(model, q, dq, f) for f in frames]), 1e-6
        else:
            expected = np.concatenate([pin.getFrameJacobianTimeVariation(model, data, f, lwa) @ dq for f in frames])
            tolerance = 1e-12
        np.testing.assert_allclose(task_drift, expected, rtol=0.0, atol=tolerance * max(1.0, np.abs(expected).max()))
    assert not plan.support.all()  # the limbs: frames that some coordinates do not move


def test_a_robot_with_a_mimic_joint_steps_at_the_acceleration_level():
    """The Panda with its fingers (the second a mimic joint) at the acceleration level: it builds, and a step's
    drifts are Pinocchio's."""
    import pinocchio as pin

    data = _config("panda_acceleration.yaml", **{"robot.locked_joints": None})
    del data["simulation"]
    controller = Controller(_parsed(data))
    model = controller.model
    assert model.nvExtended == model.nv + 1
    q, dq = controller.robot.q_reference, np.linspace(-1.0, 1.0, model.nv)
    problem = controller.problem(q, dq)
    fresh = model.createData()
    pin.computeJointJacobiansTimeVariation(model, fresh, q, dq)
    frame = model.getFrameId(controller.config.task.frame)
    drift = pin.getFrameJacobianTimeVariation(model, fresh, frame, pin.LOCAL_WORLD_ALIGNED) @ dq
    np.testing.assert_allclose(problem.task_drift, drift[:3], rtol=0.0, atol=1e-12)
    result = controller.step(q, dq, np.zeros(sum(controller.task_sizes)))
    assert result.status.name in ("OK", "SCALED", "RELAXED") and np.isfinite(result.ddq).all()


@pytest.mark.skipif(not assembly.C_ASSEMBLY, reason="the C assembly was not built")
@pytest.mark.parametrize("name", ["planar_6r_acceleration.yaml", "panda_acceleration.yaml"])
def test_the_c_assembly_is_numpys_to_the_bit_at_the_acceleration_level(name, monkeypatch):
    import pinocchio as pin

    controller = Controller.from_yaml(ROBOTS / name)
    rng = np.random.default_rng(5)
    states = [
        (pin.randomConfiguration(controller.model), rng.uniform(-3.0, 3.0, controller.model.nv)) for _ in range(50)
    ]
    compiled = [controller.problem(q, dq) for q, dq in states]
    monkeypatch.setattr(assembly, "_assembly", None)
    for (q, dq), fast in zip(states, compiled, strict=True):
        slow = controller.problem(q, dq)
        for field in ("A", "row_position", "row_velocity", "row_drift", "task_drift", "b_min", "b_max"):
            np.testing.assert_array_equal(getattr(fast, field), getattr(slow, field), err_msg=field)


@pytest.mark.parametrize("path", ["C", "numpy assembly", "python solve"])
@pytest.mark.parametrize("name", ["planar_6r_acceleration.yaml", "panda_acceleration.yaml"])
def test_a_step_is_the_solve_of_its_problem_to_the_bit(name, path, monkeypatch):
    """``step(q, dq, xddot)`` takes the null-space shift from the assembly's own call and solves in one C call
    (``solve_acceleration``); ``solve(problem(q, dq), xddot)`` shifts the problem's boxes with ``null_shift``;
    without the C assembly or that C call, Python does each part: the same ``ddq``, with and without damping."""
    import pinocchio as pin

    import sns_pin.controller

    controller = Controller.from_yaml(ROBOTS / name)
    rng = np.random.default_rng(7)
    m = sum(controller.task_sizes)
    cases = []
    for k in range(40):
        q, dq = pin.randomConfiguration(controller.model) * 0.8, rng.uniform(-1.0, 1.0, controller.model.nv)
        cases.append((0.0 if k % 4 == 3 else 2.0, q, dq, rng.normal(scale=5.0, size=m)))

    def answers():
        results = []
        for damping, q, dq, xddot in cases:
            controller.null_space_damping = damping
            results.append((controller.step(q, dq, xddot), controller.solve(controller.problem(q, dq), xddot)))
        return results

    expected = answers()
    if path == "numpy assembly":
        monkeypatch.setattr(assembly, "_assembly", None)
    elif path == "python solve":
        monkeypatch.setattr(sns_pin.controller, "solve_acceleration", None)
    results = answers() if path != "C" else expected
    for (stepped, solved), (reference, _) in zip(results, expected, strict=True):
        np.testing.assert_array_equal(stepped.ddq, solved.ddq)
        assert stepped[1:8] == solved[1:8] and not stepped.ddq.flags.writeable and not solved.ddq.flags.writeable
        if path == "numpy assembly":  # numpy's null_shift projects with a pseudo-inverse, C's by Gram-Schmidt
            np.testing.assert_allclose(stepped.ddq, reference.ddq, rtol=0.0, atol=1e-9)
            assert stepped.status == reference.status  # ties among rows at their bounds may differ
        else:
            np.testing.assert_array_equal(stepped.ddq, reference.ddq)
            assert stepped[1:8] == reference[1:8]
    assert sum(bool(stepped.active) for stepped, _ in expected) >= 5  # the shift moved boxes that bind


def test_a_one_joint_robot_steps_at_the_acceleration_level():
    """Pinocchio gives a one-joint model's 6x1 Jacobian and its time variation as (6,) vectors."""
    data = _config("planar_6r_acceleration.yaml")
    data["robot"]["locked_joints"] = [f"joint{k}" for k in range(2, 7)]
    data["task"]["components"] = ["y"]
    del data["simulation"]
    controller = Controller(_parsed(data))
    assert controller.model.nv == 1
    result = controller.step(np.zeros(1), np.array([0.1]), np.array([1.0]))
    problem = controller.problem(np.zeros(1), np.array([0.1]))
    assert result.status.name in ("OK", "SCALED") and np.all(problem.A @ result.ddq <= problem.b_max + 1e-12)
    assert np.all(problem.A @ result.ddq >= problem.b_min - 1e-12)


@pytest.mark.parametrize("rank", [3, 2, 0])
def test_the_null_space_shift_is_the_projection_and_moves_the_boxes(rank, monkeypatch):
    """C's Gram-Schmidt shift against numpy's pseudo-inverse, on full-rank, rank-deficient and zero ``J``."""
    rng = np.random.default_rng(rank)
    J = rng.normal(size=(3, rank)) @ rng.normal(size=(rank, 7)) if rank else np.zeros((3, 7))
    A, preferred = rng.normal(size=(9, 7)), rng.normal(size=7)
    b_min, b_max = -rng.uniform(1, 2, 9), rng.uniform(1, 2, 9)
    b_max[0] = np.inf
    shift, lower, upper = assembly.null_shift(J, A, b_min, b_max, preferred, 1e-10)
    monkeypatch.setattr(assembly, "_assembly", None)
    expected = assembly.null_shift(J, A, b_min, b_max, preferred, 1e-10)
    np.testing.assert_allclose(shift, expected[0], atol=1e-12)
    np.testing.assert_allclose(lower, expected[1], atol=1e-12)
    np.testing.assert_allclose(upper[1:], expected[2][1:], atol=1e-12)
    assert upper[0] == np.inf and np.abs(J @ shift).max() <= 1e-12 * max(np.abs(J).max(), 1.0)
    if rank == 0:
        np.testing.assert_array_equal(shift, preferred)


def test_null_space_damping_stops_the_self_motion_and_leaves_the_task_alone():
    """A pure self-motion velocity decays under K_N; without it, it stays. The task is the same either way."""
    import pinocchio as pin

    start = np.array([np.pi / 6, -np.pi / 6, -np.pi / 6, np.pi / 3, -np.pi / 6, -np.pi / 6])
    residual = {}
    for damping in (0.0, 20.0):
        q = start
        data = _config("planar_6r_acceleration.yaml", null_space_damping=damping)
        controller = Controller(_parsed(data))
        J = controller.problem(q, np.zeros(6)).J
        dq = np.linalg.svd(J)[2][-1] * 0.3  # rad/s, in null(J)
        for _ in range(300):  # 0.3 s
            result = controller.step(q, dq, np.zeros(2))
            assert result.status.value == "ok" and result.task_residual <= 1e-9
            q = pin.integrate(controller.model, q, 1e-3 * dq + 0.5e-6 * result.ddq)
            dq = dq + 1e-3 * result.ddq
        residual[damping] = np.linalg.norm(dq)
    assert residual[20.0] < 0.01 * 0.3 and residual[0.0] > 0.2


def test_the_c_acceleration_boxes_are_numpys_to_the_bit():
    from sns_pin.constraints.bounds import acceleration_bounds

    if not assembly.C_ASSEMBLY:
        pytest.skip("the C assembly was not built")
    rng = np.random.default_rng(11)
    c = 4000
    p_min, p_max = -rng.uniform(0.01, 2, c), rng.uniform(0.01, 2, c)
    p_min[::7], p_max[::11] = -np.inf, np.inf
    limits = np.array(
        [p_min, p_max, -rng.uniform(0.1, 3, c), rng.uniform(0.1, 3, c), -rng.uniform(0.5, 50, c),
         rng.uniform(0.5, 50, c), np.zeros(c)]
    )  # fmt: skip
    limits[4, ::13] = -np.inf  # no acceleration limit: the one-period terms
    position, velocity = rng.uniform(-2.5, 2.5, c), rng.uniform(-4, 4, c)
    for T in (1e-4, 1e-3, 1e-2):
        got = assembly._assembly.bounds(position, limits, T, velocity)
        expected = acceleration_bounds(position, velocity, *limits[:6], T)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])


def test_the_c_viability_shortcut_keeps_the_box_to_the_bit_at_its_threshold():
    """C skips the viability term where it cannot be below the velocity term (``2 a (room - T v / 2) >= (V + a
    T)^2``, with a margin): rows on both sides of that threshold, by 1e-12 to 0.3 relative, give numpy's box."""
    from sns_pin.constraints.bounds import acceleration_bounds

    if not assembly.C_ASSEMBLY:
        pytest.skip("the C assembly was not built")
    rng = np.random.default_rng(17)
    c, T = 6000, 1e-3
    a, speed, v = rng.uniform(0.5, 50, c), rng.uniform(0.0, 3.0, c), rng.uniform(-3.0, 3.0, c)
    speed[::50] = 0.0
    threshold = (speed + a * T) ** 2 / (2.0 * a) + T * v / 2.0  # the room at which the shortcut starts
    room = threshold * (1.0 + rng.choice([-1.0, 1.0], c) * 10.0 ** rng.uniform(-12, -0.5, c))
    ones = np.ones(c)
    limits = [-np.inf * ones, room, -speed, speed, -a, a]
    got = assembly._assembly.bounds(np.zeros(c), np.array([*limits, np.zeros(c)]), T, v)
    expected = acceleration_bounds(np.zeros(c), v, *limits, T)
    np.testing.assert_array_equal(got[0], expected[0])
    np.testing.assert_array_equal(got[1], expected[1])
    viable = (2.0 * (room - T * v) / (T * T) > expected[1] + 1e-9) & (expected[1] < (speed - v) / T - 1e-9)
    assert viable.sum() > c // 10  # the viability term binds on many rows, below the velocity term
    # where the test's sides overflow (or underflow) to equal numbers, it must not take the shortcut
    extreme = np.array(
        [[-1.0, -1.0, -1.0, -1.0], [1.0, 1e300, 1e300, 1e-300], [-1.0, -1.0, -1.0, -1.0],
         [np.inf, 1e160, np.inf, 1e-200], [-1e308, -1e10, -1e200, -1e-120], [1e308, 1e10, 1e200, 1e-120], np.zeros(4)]
    )  # fmt: skip
    zeros = np.zeros(4)
    got = assembly._assembly.bounds(zeros, extreme, T, zeros)
    expected = acceleration_bounds(zeros, zeros, *extreme[:6], T)
    np.testing.assert_array_equal(got[1], expected[1])


# --- the runs ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("run", ["planar", "panda"])
def test_every_bound_holds_at_every_step(run, request):
    controller, trajectory = request.getfixturevalue(run)
    assert trajectory.control_level == "acceleration" and not trajectory.interrupted
    assert set(trajectory.status) <= {"ok", "scaled", "relaxed"}  # never infeasible: the boxes always meet
    excess = trajectory.excess()
    joints, cartesian = trajectory.joint_rows, trajectory.cartesian_rows
    assert excess["position"][joints].max() <= JOINT_ROUNDING
    size = np.maximum(np.abs(trajectory.acceleration_max), np.abs(trajectory.acceleration_min)).max(axis=0)
    assert np.all(excess["acceleration"] <= 1e-9 * size)  # rows' accelerations: the solver's tolerance
    assert excess["velocity"][joints].max() <= 1e-9
    # Cartesian velocities: a held row is checked at the next state and corrected (Controller._held)
    assert excess["velocity"][cartesian].max() <= 1e-9
    position_error, _ = trajectory.prediction_errors()
    # Cartesian positions: their own kinematics are second-order accurate; a bound holds to one period's error.
    assert np.all(excess["position"][cartesian] <= position_error[cartesian])


def test_a_cartesian_row_at_its_velocity_limit_is_held_there_at_the_next_sample():
    """On the paper's path (no ``blend``), which starts at full speed, ``cp5.y`` runs into its 0.8 m/s box at
    0.13 s. Its first-order prediction misses the next sample's velocity by about 5e-6 m/s; unchecked, the row
    leaves its box by 1.25e-6 m/s."""
    config = load_config(ROBOTS / "planar_6r_acceleration.yaml")
    config = replace(config, simulation=replace(config.simulation, blend=0.0))
    controller = Controller(config)
    row = controller.row_names.index("cp5.y")
    checked = simulate(controller, progress=False)
    assert np.flatnonzero(checked.a_dot[:, row] >= 0.8 - 1e-9).size >= 1  # the row reaches its limit
    assert checked.excess()["velocity"][checked.cartesian_rows].max() <= 1e-9
    unchecked = Controller(config)
    unchecked._watched = frozenset()  # no row checked at the next state
    assert simulate(unchecked, progress=False).a_dot[:, row].max() > 0.8 + 1e-7


def test_a_step_checked_at_the_next_state_takes_q_as_a_list():
    config = load_config(ROBOTS / "planar_6r_acceleration.yaml")
    controller = Controller(replace(config, simulation=replace(config.simulation, blend=0.0)))
    held, solve = [], controller.solve

    def spy(problem, command):
        result = solve(problem, command)
        if controller._watched.intersection(result.active + result.limiting):
            held.append((problem.q, problem.dq, np.array(command)))
        return result

    controller.solve = spy
    simulate(controller, progress=False)
    del controller.solve
    assert len(held) >= 10
    for q, dq, command in held:  # some of them near cp5.y's velocity limit, where the next state is evaluated
        as_given = controller.step(q.tolist(), tuple(dq), command)
        np.testing.assert_array_equal(as_given.ddq, controller.step(q, dq, command).ddq)


@pytest.mark.parametrize("run", ["planar", "panda"])
def test_the_joint_velocity_is_continuous(run, request):
    controller, trajectory = request.getfixturevalue(run)
    joints = trajectory.joint_rows
    steps = np.abs(np.diff(trajectory.dq, axis=0))
    largest = np.maximum(-trajectory.acceleration_min, trajectory.acceleration_max)[:, joints].max(axis=0)
    assert np.all(steps.max(axis=0) <= largest * trajectory.sampling_time * (1 + 1e-9))
    np.testing.assert_allclose(steps, np.abs(trajectory.ddq[:-1]) * trajectory.sampling_time, atol=1e-15)


def _path_end(controller: Controller) -> float:
    """When the shipped scenario's path ends, s: its speed has braked to 0 there (``blend``)."""
    simulation = controller.config.simulation
    return float(sum(simulation.durations) + simulation.blend)


def test_planar_tracking_error_falls_below_a_millimetre_within_half_a_second(planar):
    """From 0.5 s to the path's end the tip is within 1 mm of it, while rows saturate and joint 5 holds its
    limit (with ``null_space_damping: 2`` the self-motion drove joints 1, 3, 4 and 6 to theirs: 4.3 cm at 3 s)."""
    controller, trajectory = planar
    error = np.linalg.norm(trajectory.x_des - trajectory.x, axis=1)
    T = trajectory.sampling_time
    assert error[int(0.5 / T) : int(_path_end(controller) / T)].max() < 1e-3
    assert error[-1] < 1e-3  # and after the stop


def _at_limits(trajectory: Trajectory) -> set[str]:
    """The rows within 1e-6 (m or rad) of a position limit at some step."""
    room = np.minimum(trajectory.position_max - trajectory.a, trajectory.a - trajectory.position_min)
    return {trajectory.row_names[r] for r in np.flatnonzero((room < 1e-6).any(axis=0))}


def test_planar_rows_reach_the_position_limits_of_the_velocity_level(planar):
    """The same rows reach their position limits at both levels: joint 5 and ``cp5.y``. The acceleration file's
    path starts and stops over 0.2 s (``blend``); on the paper's path, whose speed drops to 0 at its end, an arm
    braking at 10 rad/s^2 overshot the end by 6 mm, and joints 6 and 1 touched their limits (7.4 and 22.6 mrad
    from them at the velocity level). With ``null_space_damping: 2`` joints 3 and 4 touched theirs too."""
    controller, acceleration = planar
    velocity = simulate(Controller.from_yaml(ROBOTS / "planar_6r.yaml"), progress=False)
    assert _at_limits(velocity) == {"joint5", "cp5.y"}
    assert _at_limits(acceleration) == _at_limits(velocity)


def test_without_the_blend_the_braking_at_the_paths_end_touches_more_limits():
    """What the blend is for: on the paper's path the tip cannot stop in one period."""
    config = load_config(ROBOTS / "planar_6r_acceleration.yaml")
    abrupt = simulate(Controller(replace(config, simulation=replace(config.simulation, blend=0.0))), progress=False)
    assert _at_limits(abrupt) > {"joint5", "cp5.y"}


def test_panda_switches_its_saturation_set_less_often_than_at_the_velocity_level(panda):
    _, acceleration = panda
    velocity = simulate(Controller.from_yaml(ROBOTS / "panda.yaml"), progress=False)
    assert acceleration.saturation_changes() < velocity.saturation_changes()
    table = [acceleration.row_names.index(name) for name in ("elbow.z", "wrist.z")]
    position_error, _ = acceleration.prediction_errors()
    assert np.all(acceleration.a[:, table].min(axis=0) >= 0.25 - position_error[table])


def test_a_hard_start_at_full_speed_towards_a_limit_brakes_and_never_crosses_it():
    """Joint 6 starts 0.06 rad above its lower limit at its full 1 rad/s towards it: braking at 10 rad/s^2
    takes 0.05 rad. The tip holds its start meanwhile, so the other joints move to compensate."""
    limit = -np.pi / 2
    paper = (np.pi / 6, -np.pi / 6, -np.pi / 6, np.pi / 3, -np.pi / 6)
    changes = {"simulation.q0": [*paper, limit + 0.06], "simulation.dq0": [0.0] * 5 + [-1.0], "simulation.hold": 0.3}
    data = _config("planar_6r_acceleration.yaml", **changes)
    data["simulation"]["path"] = {"start": {"relative": [0.0, 0.0]}, "end": {"relative": [0.0, 0.0]}, "duration": 0.2}
    trajectory = simulate(Controller(_parsed(data)), progress=False)
    joint6 = trajectory.a[:, trajectory.row_names.index("joint6")]
    assert trajectory.dq[0, 5] == -1.0 and joint6.min() >= limit - JOINT_ROUNDING
    assert trajectory.dq[-1, 5] >= 0.0 and joint6.min() < limit + 0.015  # it braked, close to the limit
    assert set(trajectory.status) <= {"ok", "scaled", "relaxed"}
    assert trajectory.excess()["velocity"][trajectory.joint_rows].max() <= 1e-9


def test_the_log_keeps_the_accelerations(planar, tmp_path):
    _, trajectory = planar
    loaded = Trajectory.load(trajectory.save(tmp_path / "trajectory.npz"))
    assert loaded.control_level == "acceleration"
    assert loaded.ddq.shape == loaded.dq.shape and loaded.a_ddot.shape == loaded.a.shape
    np.testing.assert_array_equal(loaded.acceleration_max, trajectory.acceleration_max)


@pytest.mark.parametrize("name", ["planar_6r_acceleration.yaml", "panda_acceleration.yaml"])
def test_sns_pin_simulate_runs_the_shipped_scenario(name, tmp_path, capsys):
    """The whole command: the log, the four figures (with accelerations) and the offline animation."""
    from sns_pin.cli import main

    assert main(["simulate", str(ROBOTS / name), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    joint = float(out.split("largest joint violation: position ")[1].split(",")[0])
    assert joint <= JOINT_ROUNDING and "Cartesian prediction error in one period" in out
    assert len(list((tmp_path / "figures").glob("fig*.png"))) == 4
    assert (tmp_path / "animation.html").stat().st_size > 500_000
    assert Trajectory.load(tmp_path / "trajectory.npz").control_level == "acceleration"


@pytest.mark.parametrize("level", ["velocity", "acceleration"])
def test_the_infeasible_elbow_holds_its_bound_at_both_levels(level):
    """xArm7: the path asks for an elbow below 0.45 m. Both levels hold the bound; only the acceleration level
    keeps the joint velocity continuous (benchmarks/thrashing.py counts the velocity level's sign flips)."""
    trajectory = simulate(Controller(_parsed(_config("xarm7_elbow.yaml", control_level=level))), progress=False)
    elbow = trajectory.row_names.index("elbow.z")
    assert set(trajectory.status) <= {"ok", "scaled", "relaxed"} and trajectory.scale.min() < 0.01
    if level == "velocity":
        assert trajectory.a[:, elbow].min() >= 0.45 - 2e-5  # the first-order prediction error of a Cartesian row
        return
    position_error, _ = trajectory.prediction_errors()
    assert trajectory.a[:, elbow].min() >= 0.45 - position_error[elbow]
    largest = trajectory.acceleration_max[0, trajectory.joint_rows] * trajectory.sampling_time
    assert np.all(np.abs(np.diff(trajectory.dq, axis=0)) <= largest * (1 + 1e-9))


def test_a_dq0_beyond_the_velocity_limits_is_a_warning_of_check():
    from sns_pin.simulation.preflight import preflight

    data = _config("planar_6r_acceleration.yaml", **{"simulation.dq0": [3.0, 0.0, 0.0, 0.0, 0.0, 0.0]})
    findings = preflight(Controller(_parsed(data)))
    assert any(f.where == "row joint1" and "beyond its velocity box" in f.message for f in findings)
    assert not preflight(Controller.from_yaml(ROBOTS / "planar_6r_acceleration.yaml"))


def test_the_logs_excess_and_prediction_errors_see_a_broken_bound(planar):
    """``Trajectory.excess`` and ``prediction_errors``, which the run tests rely on, report what is there."""
    from dataclasses import replace

    _, trajectory = planar
    row, step = trajectory.row_names.index("cp3.y"), 1000
    a, a_ddot = trajectory.a.copy(), trajectory.a_ddot.copy()
    a[step, row] = trajectory.position_max[step, row] + 0.01
    a_ddot[step, row] = trajectory.acceleration_min[step, row] - 0.5
    broken = replace(trajectory, a=a, a_ddot=a_ddot)
    excess = broken.excess()
    assert excess["position"][row] == pytest.approx(0.01) and excess["acceleration"][row] == pytest.approx(0.5)
    position_error, velocity_error = broken.prediction_errors()
    assert position_error[row] >= 0.005 and velocity_error[row] >= 0.5 * trajectory.sampling_time
