"""The controller: one YAML file in, one SNS velocity per configuration out.

For a configuration ``q`` it evaluates, with one Pinocchio kinematics pass,
the task frame's position and Jacobian, the augmented matrix
``A = [joint rows; J_cp1; ...; J_cpr]`` and the velocity bounds of
equations (5)-(7), then solves with :func:`sns_pin.solve`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from sns_pin.config.schema import ANGULAR, LINEAR, Config, load_config
from sns_pin.constraints.assembly import Layout, assemble
from sns_pin.constraints.rows import (
    ControlPoint,
    JointRows,
    RowLimits,
    control_points,
    dof_names,
    joint_rows,
    point_limits,
)
from sns_pin.exceptions import ConfigError, InputError
from sns_pin.robot.model import Robot, load_robot
from sns_pin.solver import SNSOptions, SNSResult, solve
from sns_pin.solver.result import DEFAULT_OPTIONS

_TASK_ROWS = {name: index for index, name in enumerate(LINEAR + ANGULAR)}
_NONE = np.zeros(0)  # the positions of no frame


@dataclass(frozen=True)
class ControlProblem:
    """Everything the solver needs at one configuration; arrays are read-only.

    Attributes:
        q: Configuration, shape (nq,).
        task_position: World position of the task frame, shape (3,), m.
        task_rotation: World orientation of the task frame, shape (3, 3).
        J: Task Jacobian (selected rows of the ``LOCAL_WORLD_ALIGNED`` frame
            Jacobian), shape (m, nv): m/s (or rad/s) per joint velocity unit.
        A: Constraint rows, shape (c, nv).
        row_position: Current value of every row (joint rad or m, point m), shape (c,).
        b_min, b_max: Velocity bounds of ``A dq``, shape (c,), rad/s or m/s.
    """

    q: np.ndarray
    task_position: np.ndarray
    task_rotation: np.ndarray
    J: np.ndarray
    A: np.ndarray
    row_position: np.ndarray
    b_min: np.ndarray
    b_max: np.ndarray

    def __post_init__(self) -> None:
        for value in self.__dict__.values():
            value.flags.writeable = False


class Controller:
    """SNS velocity controller of a configured robot.

    Args:
        config: A validated configuration (see :func:`sns_pin.config.load_config`).
        robot: The robot, if already loaded; by default it is loaded from
            ``config.robot``. The controller works on its own copy of the
            model, to which it adds the control points' operational frames.
        options: Solver tolerances.

    Raises:
        ConfigError: A frame or joint of the configuration is not in the model
            (the closest names are listed), or a limit is inconsistent.
    """

    def __init__(self, config: Config, robot: Robot | None = None, options: SNSOptions = DEFAULT_OPTIONS) -> None:
        self.config = config
        # The controller adds frames to its model: never to one it was given.
        self.robot = load_robot(config.robot) if robot is None else replace(robot, model=pin.Model(robot.model))
        self.options = options
        model = self.robot.model
        if model.nv == 0:
            raise ConfigError(
                "the model has no joint left to move",
                expected="at least one joint that is not locked",
                **(config.robot.where.kwargs() if config.robot.where else {}),
            )
        where = config.task.where.kwargs() if config.task.where else None
        self._task_frame = self.robot.frame_id(config.task.frame, where)
        self._task_rows = np.array([_TASK_ROWS[c] for c in config.task.components])
        self.joint_rows: JointRows = joint_rows(self.robot, config.joint_limits)
        self.control_points: tuple[ControlPoint, ...] = control_points(self.robot, config.control_points)
        self.limits: RowLimits = RowLimits.stack(self.joint_rows.limits, point_limits(self.control_points))
        self._layout = Layout.build(
            self._task_frame, self._task_rows, self.joint_rows, self.control_points, self.limits
        )
        self._data = model.createData()
        # Warm-up: nothing compiles here (the assembly at import), but the first few steps still
        # pay one-time costs (about a millisecond) that belong here, not in a control loop.
        for _ in range(3):
            self.step(self.robot.q_reference, np.zeros(len(self._task_rows)))

    @classmethod
    def from_yaml(cls, path: str | Path, options: SNSOptions = DEFAULT_OPTIONS) -> Controller:
        """Build a controller from a YAML configuration file."""
        return cls(load_config(path), options=options)

    # --- names ------------------------------------------------------------
    @property
    def model(self) -> pin.Model:
        return self.robot.model

    @property
    def sampling_time(self) -> float:
        """Control period ``T`` in s."""
        return self.config.sampling_time

    @property
    def task_components(self) -> tuple[str, ...]:
        return self.config.task.components

    @property
    def velocity_names(self) -> tuple[str, ...]:
        """Name of each velocity coordinate (entry of ``dq``)."""
        names = []
        for joint_id in range(1, self.model.njoints):
            joint, name = self.model.joints[joint_id], self.model.names[joint_id]
            names += dof_names(name, joint.nv)
        return tuple(names)

    @property
    def row_names(self) -> tuple[str, ...]:
        """Name of each row of ``A``: joint names, then ``point.axis``."""
        return self.joint_rows.names + tuple(n for p in self.control_points for n in p.row_names)

    @property
    def joint_row_count(self) -> int:
        return len(self.joint_rows.names)

    # --- evaluation -------------------------------------------------------
    def problem(self, q) -> ControlProblem:
        """Task, constraint rows and velocity bounds at configuration ``q`` (nq,)."""
        q = _checked("q", q, self.model.nq)
        J, A, position, b_min, b_max = self._evaluate(q)
        pose = self._data.oMf[self._task_frame]
        return ControlProblem(
            q=q,
            task_position=pose.translation.copy(),
            task_rotation=pose.rotation.copy(),
            J=J,
            A=A,
            row_position=position,
            b_min=b_min,
            b_max=b_max,
        )

    def solve(self, problem: ControlProblem, xdot) -> SNSResult:
        """SNS velocity for an evaluated problem and a task velocity ``xdot`` (m,).

        ``solve`` checks ``xdot`` (shape, NaN/inf) and names it in its error.
        """
        return solve(problem.J, xdot, problem.A, problem.b_min, problem.b_max, options=self.options)

    def step(self, q, xdot) -> SNSResult:
        """Joint velocity ``dq`` (nv,) for task velocity ``xdot`` (m,) at ``q`` (nq,).

        The same as ``solve(problem(q), xdot)``, without building the problem.
        """
        J, A, _, b_min, b_max = self._evaluate(_checked("q", q, self.model.nq))
        return solve(J, xdot, A, b_min, b_max, options=self.options)

    def _evaluate(self, q: np.ndarray):
        """``(J, A, row_position, b_min, b_max)`` at ``q``: one kinematics pass, fresh arrays."""
        model, data, layout = self.model, self._data, self._layout
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        # The reshape: eigenpy returns a (6,) vector for a one-joint model's 6x1 Jacobian.
        jacobians = np.concatenate(
            [pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED) for frame in layout.jacobian_frames]
        ).reshape(-1, model.nv)
        translations = np.concatenate([data.oMf[frame].translation for frame in layout.position_frames] or [_NONE])
        return assemble(jacobians, translations, q, *layout.arrays, self.sampling_time)


def _checked(name: str, value, size: int) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, f"cannot be read as a float array: {value!r}") from None
    if array.shape != (size,):
        raise InputError(name, f"expected shape ({size},), got {array.shape}")
    if not np.isfinite(array).all():
        raise InputError(name, "holds NaN or inf")
    return array
