"""The controller: one YAML file in, one SNS velocity per configuration out.

For a configuration ``q`` it evaluates, with one Pinocchio kinematics pass,
the task levels' Jacobians and poses, the rows of every constraint block
(:data:`sns_pin.constraints.BLOCKS`: joint limits, point boxes, half-spaces)
stacked into ``A``, and the velocity bounds of equations (5)-(7), in one C
call; then it solves with :func:`sns_pin.solve`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from sns_pin.config.schema import ANGULAR, LINEAR, Config, TaskSpec, load_config
from sns_pin.constraints import BLOCKS, ConstraintBlock, ControlPoint, RowInfo, RowLimits, control_points
from sns_pin.constraints.assembly import Plan
from sns_pin.constraints.joint_limits import dof_names
from sns_pin.constraints.live import LiveLimits
from sns_pin.exceptions import ConfigError, InputError
from sns_pin.robot.model import Robot, load_robot
from sns_pin.solver import SNSOptions, SNSResult, solve
from sns_pin.solver.result import DEFAULT_OPTIONS

#: Row of a ``LOCAL_WORLD_ALIGNED`` frame Jacobian for each task component.
_TASK_ROWS = {name: index for index, name in enumerate(LINEAR + ANGULAR)}


@dataclass(frozen=True)
class TaskLevel:
    """One task level of a step: a frame's selected Jacobian rows and its pose; arrays read-only.

    Attributes:
        frame: Name of the task frame.
        components: The level's components among ``x y z wx wy wz`` (world axes), in the order of ``J``'s rows.
        J: Selected rows of the frame's ``LOCAL_WORLD_ALIGNED`` Jacobian, shape (m_k, nv):
            m/s (or rad/s) per joint velocity unit.
        position: World position of the frame, (3,), m.
        rotation: World orientation of the frame, (3, 3).
    """

    frame: str
    components: tuple[str, ...]
    J: np.ndarray
    position: np.ndarray
    rotation: np.ndarray

    def __post_init__(self) -> None:
        for value in (self.J, self.position, self.rotation):
            value.flags.writeable = False


@dataclass(frozen=True)
class ControlProblem:
    """Everything the solver needs at one configuration; arrays are read-only.

    Attributes:
        q: Configuration, shape (nq,).
        tasks: The task levels, highest priority first.
        A: Constraint rows, shape (c, nv), in the order of ``Controller.rows``.
        row_position: Current value ``a`` of every row (joint rad or m, Cartesian m), shape (c,).
        b_min, b_max: Velocity bounds of ``A dq``, shape (c,), rad/s or m/s.
    """

    q: np.ndarray
    tasks: tuple[TaskLevel, ...]
    A: np.ndarray
    row_position: np.ndarray
    b_min: np.ndarray
    b_max: np.ndarray

    def __post_init__(self) -> None:
        for value in (self.q, self.A, self.row_position, self.b_min, self.b_max):
            value.flags.writeable = False

    @property
    def J(self) -> np.ndarray:
        """The first task level's Jacobian, (m, nv)."""
        return self.tasks[0].J

    @property
    def task_position(self) -> np.ndarray:
        """World position of the first task level's frame, (3,), m."""
        return self.tasks[0].position

    @property
    def task_rotation(self) -> np.ndarray:
        """World orientation of the first task level's frame, (3, 3)."""
        return self.tasks[0].rotation


class Controller:
    """SNS velocity controller of a configured robot.

    Args:
        config: A validated configuration (see :func:`sns_pin.config.load_config`).
        robot: The robot, if already loaded; by default it is loaded from
            ``config.robot``. The controller works on its own copy of the
            model, to which it adds the control points' operational frames.
        options: Solver tolerances.

    Attributes:
        blocks: The constraint blocks (:data:`sns_pin.constraints.BLOCKS` that have rows), in row order.
        rows: What every row of ``A`` is (names, kinds, points, directions).
        control_points: The resolved control points.

    The limits in force (:attr:`limits`) can be changed between steps with
    :meth:`set_bounds`, :meth:`switch` and :meth:`set_normal`.

    Raises:
        ConfigError: A frame or joint of the configuration is not in the model
            (the closest names are listed), a limit is inconsistent, or the
            configuration has more than one task level.
    """

    def __init__(self, config: Config, robot: Robot | None = None, options: SNSOptions = DEFAULT_OPTIONS) -> None:
        if len(config.tasks) > 1:  # the one place a stack of tasks is refused
            raise ConfigError(
                f"{len(config.tasks)} task levels: a stack of prioritised tasks is not supported yet",
                expected="one task level ('task:', or 'tasks:' with one entry)",
                **(config.where_tasks.kwargs() if config.where_tasks else {}),
            )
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
        self._task_frames = tuple(self._task_frame(task) for task in config.tasks)
        self.control_points: tuple[ControlPoint, ...] = control_points(self.robot, config.control_points)
        blocks = (kind.from_config(self.robot, config, self.control_points) for kind in BLOCKS)
        self.blocks: tuple[ConstraintBlock, ...] = tuple(block for block in blocks if block is not None)
        self.rows: RowInfo = RowInfo.stack(*(block.rows for block in self.blocks))
        self._live = LiveLimits(self.rows, RowLimits.stack(*(block.limits for block in self.blocks)))
        self._limits = self.limits.as_array()
        task_rows = [
            (frame, _TASK_ROWS[c])
            for frame, task in zip(self._task_frames, config.tasks, strict=True)
            for c in task.components
        ]
        self._task_rows = task_rows
        self._plan = Plan.build(task_rows, self.blocks)
        self._data = model.createData()
        # Warm-up: nothing compiles here, but the first few steps still pay one-time costs
        # that belong here, not in a control loop.
        for _ in range(3):
            try:
                self.step(self.robot.q_reference, np.zeros(len(config.task.components)))
            except InputError as error:  # a model or config the solver cannot take: say which file
                raise ConfigError(
                    f"at the reference posture the controller's matrices are unusable ({error})",
                    expected="a model and limits of a robot's size (m, rad, s)",
                    **({"file": config.file} if config.file else {}),
                ) from None

    def _task_frame(self, task: TaskSpec) -> int:
        return self.robot.frame_id(task.frame, task.where.kwargs() if task.where else None)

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

    # --- limits in force ---------------------------------------------------
    @property
    def limits(self) -> RowLimits:
        """The limits in force of every row (read-only arrays; rows switched off have none)."""
        return self._live.in_force()

    @property
    def switched_on(self) -> np.ndarray:
        """Which rows are switched on, (c,)."""
        return self._live.switched_on

    def set_bounds(self, name: str, **limits: float) -> None:
        """Set limits of a row (``elbow.z``), a control point's rows (``elbow``) or a kind's (``joint``).

        Keywords: ``position_min``, ``position_max`` (rad or m; a half-space's
        offsets), ``velocity_min``, ``velocity_max`` (rad/s or m/s, around 0),
        ``acceleration`` (braking, rad/s^2 or m/s^2, ``inf`` = none), ``margin``
        (rad or m). The next step uses them; a row whose current value is then
        outside its box moves back under the recovery policy.

        Raises:
            RowNotFound: An unknown name (the closest are listed).
            InputError: An unknown keyword, a NaN or an inconsistent box (nothing changes).
        """
        self._live.set(name, **limits)
        self._limits = self.limits.as_array()

    def switch(self, name: str, on: bool) -> None:
        """Switch rows on (their limits apply) or off (no bound), by row, control point or kind name."""
        self._live.switch(name, on)
        self._limits = self.limits.as_array()

    def set_normal(self, name: str, normal) -> None:
        """Turn the plane of a half-space row (``wrist.wall``) to a new world normal (3,), normalised here.

        Raises:
            RowNotFound: An unknown name.
            TypeError: The name selects a row whose direction is fixed (a joint or an axis box).
            InputError: A zero or non-finite normal.
        """
        selected = set(self._live.indices(name).tolist())
        blocks = []
        for block, rows in self.block_rows():
            for local, r in enumerate(rows):
                if r in selected:
                    block = block.with_direction(local, normal)
            blocks.append(block)
        self.blocks = tuple(blocks)
        self.rows = RowInfo.stack(*(block.rows for block in self.blocks))
        self._live.rows = self.rows
        self._plan = Plan.build(self._task_rows, self.blocks)

    def block_rows(self):
        """Each block with the range of its rows in ``A`` (blocks are stacked in order)."""
        start = 0
        for block in self.blocks:
            yield block, range(start, start + len(block))
            start += len(block)

    def names(self, rows) -> tuple[str, ...]:
        """The names of rows given by index: ``controller.names(result.active)``, ``names(result.limiting)``."""
        return tuple(self.rows.names[int(r)] for r in rows)

    @property
    def row_names(self) -> tuple[str, ...]:
        """Name of each row of ``A`` (``rows.names``)."""
        return self.rows.names

    # --- evaluation -------------------------------------------------------
    def problem(self, q) -> ControlProblem:
        """Task levels, constraint rows and velocity bounds at configuration ``q`` (nq,)."""
        q = _checked("q", q, self.model.nq)
        J, A, position, b_min, b_max = self._evaluate(q)
        levels, row = [], 0
        for frame, task in zip(self._task_frames, self.config.tasks, strict=True):
            pose = self._data.oMf[frame]
            m = len(task.components)
            levels.append(
                TaskLevel(task.frame, task.components, J[row : row + m], pose.translation.copy(), pose.rotation.copy())
            )
            row += m
        return ControlProblem(q=q, tasks=tuple(levels), A=A, row_position=position, b_min=b_min, b_max=b_max)

    def solve(self, problem: ControlProblem, xdot) -> SNSResult:
        """SNS velocity for an evaluated problem and a task velocity ``xdot`` (m,).

        ``solve`` checks ``xdot`` (shape, NaN/inf) and names it in its error.
        """
        return solve(problem.J, xdot, problem.A, problem.b_min, problem.b_max, options=self.options)

    def step(self, q, xdot) -> SNSResult:
        """Joint velocity ``dq`` (nv,) for task velocity ``xdot`` (m,) at ``q`` (nq,).

        The same as ``solve(problem(q), xdot)``, without building the problem.
        """
        J, A, _, b_min, b_max = self._evaluate(q)
        return solve(J, xdot, A, b_min, b_max, options=self.options)

    def _evaluate(self, q):
        """``(J, A, row_position, b_min, b_max)`` at ``q``: one kinematics pass, fresh arrays.

        Only the frames a step needs are placed (``getFrameJacobian`` and
        ``updateFramePlacement`` update ``data.oMf`` for theirs). ``q`` that is not a finite float64 array of shape
        (nq,) raises the :class:`InputError` that names it.
        """
        model, data, plan = self.model, self._data, self._plan
        if not (type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (model.nq,)):
            q = _checked("q", q, model.nq)
        pin.computeJointJacobians(model, data, q)
        jacobian, place, local_world = pin.getFrameJacobian, pin.updateFramePlacement, pin.LOCAL_WORLD_ALIGNED
        jacobians = [jacobian(model, data, frame, local_world) for frame in plan.jacobian_frames]
        translations = [place(model, data, frame).translation for frame in plan.position_frames]
        evaluated = plan.assemble(jacobians, translations, q, self.config.sampling_time, self._limits)
        if evaluated is None:
            _checked("q", q, model.nq)  # raises: q holds NaN or inf
        return evaluated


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
