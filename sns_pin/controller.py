r"""The controller: one YAML file in, one SNS command per state out.

At the velocity level (the paper's), for a configuration ``q`` it evaluates,
with one Pinocchio kinematics pass, the task levels' Jacobians and poses, the
rows of every constraint block (:data:`sns_pin.constraints.BLOCKS`: joint
limits, point boxes, half-spaces) stacked into ``A``, and the velocity bounds
of equations (5)-(7), in one C call; then it solves with :func:`sns_pin.solve`
for ``dq``.

At the acceleration level (``control_level: acceleration``), for a state
``(q, dq)`` the same pass runs to second order: it adds the drift ``J̇ dq`` of
the task and of every Cartesian row (Pinocchio's classical frame acceleration
at zero ``ddq``), and the boxes are those of
:func:`~sns_pin.constraints.bounds.acceleration_bounds` minus the drifts, so
that they bound ``A ddq``. For a commanded task acceleration ``ẍ_c`` the
solver finds ``ddq`` with

.. math::

    J \ddot q = s\, (\ddot x_c - \dot J \dot q), \qquad
    b_{min} \le A \ddot q \le b_{max}, \qquad 0 \le s \le 1,

so that the scale keeps the direction of the joint-driven part of the task
acceleration, and ``s = 0`` asks for none of it (docs/solver.md, "The
acceleration level").
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from sns_pin.config.schema import ANGULAR, LINEAR, Config, TaskSpec, load_config
from sns_pin.constraints import BLOCKS, ConstraintBlock, ControlPoint, RowInfo, RowLimits, control_points
from sns_pin.constraints.assembly import Plan, null_shift
from sns_pin.constraints.joint_limits import dof_names
from sns_pin.constraints.live import LiveLimits
from sns_pin.exceptions import ConfigError, InputError
from sns_pin.robot.model import UNIT, Robot, load_robot, off_unit, unit_parts
from sns_pin.solver import SNSOptions, SNSResult, StackResult, solve, solve_stack
from sns_pin.solver.recovery import paced
from sns_pin.solver.result import DEFAULT_OPTIONS
from sns_pin.solver.sns import solve_acceleration

#: Row of a ``LOCAL_WORLD_ALIGNED`` frame Jacobian for each task component.
_TASK_ROWS = {name: index for index, name in enumerate(LINEAR + ANGULAR)}


@dataclass(frozen=True)
class TaskLevel:
    """One task level of a step: a frame's selected Jacobian rows and its pose, or a posture's joints and their
    error; arrays read-only.

    Attributes:
        frame: Name of the task frame; ``None`` for a posture level.
        components: A frame level's components among ``x y z wx wy wz`` (world axes), in the order of ``J``'s
            rows; a posture level's velocity coordinates (joint names).
        J: Selected rows of the frame's ``LOCAL_WORLD_ALIGNED`` Jacobian, shape (m_k, nv): m/s (or rad/s)
            per joint velocity unit; a posture level's rows of the identity.
        position: World position of the frame, (3,), m; ``None`` for a posture level.
        rotation: World orientation of the frame, (3, 3); ``None`` for a posture level.
        velocity: Acceleration level: the task velocity ``J dq``, (m_k,), m/s or rad/s; else ``None``.
        drift: Acceleration level: the task's drift ``J̇ dq``, (m_k,), m/s^2 or rad/s^2 (0 for a posture);
            else ``None``.
        error: A posture level's ``pin.difference(q, q_target)`` on its coordinates, (m_k,), rad or m; else
            ``None``.
    """

    frame: str | None
    components: tuple[str, ...]
    J: np.ndarray
    position: np.ndarray | None
    rotation: np.ndarray | None
    velocity: np.ndarray | None = None
    drift: np.ndarray | None = None
    error: np.ndarray | None = None

    def __post_init__(self) -> None:
        for value in (self.J, self.position, self.rotation, self.velocity, self.drift, self.error):
            if value is not None:
                value.flags.writeable = False


@dataclass(frozen=True)
class ControlProblem:
    """Everything the solver needs at one configuration; arrays are read-only.

    Attributes:
        q: Configuration, shape (nq,), rad or m (a continuous joint's cos and sin, a quaternion).
        tasks: The task levels, highest priority first.
        A: Constraint rows, shape (c, nv), in the order of ``Controller.rows``.
        row_position: Current value ``a`` of every row (joint rad or m, Cartesian m), shape (c,).
        b_min, b_max: Velocity level: the bounds of ``A dq``, rad/s or m/s. Acceleration level: the bounds
            of ``A ddq``, rad/s^2 or m/s^2 (the rows' acceleration boxes minus their drifts). Shape (c,).
        dq: Acceleration level: the joint velocity, (nv,), rad/s or m/s; velocity level: ``None``.
        row_velocity: Acceleration level: ``A dq`` of every row, (c,), rad/s or m/s; else ``None``.
        row_drift: Acceleration level: the drift ``J̇_r dq`` of every row (0 for joint rows), (c,), rad/s^2 or m/s^2,
            so that a row's acceleration is ``A_r ddq + row_drift_r``; else ``None``.
        recovery: Velocity level: the pace in [0, 1] of the rows beyond their position limits
            (:mod:`sns_pin.solver.recovery`): each moves back at that fraction of its demand at least, the
            most the other boxes allow; ``b_min`` and ``b_max`` are the paced boxes. 1: in full, or no row beyond.
    """

    q: np.ndarray
    tasks: tuple[TaskLevel, ...]
    A: np.ndarray
    row_position: np.ndarray
    b_min: np.ndarray
    b_max: np.ndarray
    dq: np.ndarray | None = None
    row_velocity: np.ndarray | None = None
    row_drift: np.ndarray | None = None
    recovery: float = 1.0

    def __post_init__(self) -> None:
        fields = (self.q, self.A, self.row_position, self.b_min, self.b_max, self.dq, self.row_velocity, self.row_drift)
        for value in fields:
            if value is not None:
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

    @property
    def task_drift(self) -> np.ndarray | None:
        """The first task level's drift ``J̇ dq``, (m,) (acceleration level; else ``None``)."""
        return self.tasks[0].drift


class Controller:
    """SNS controller of a configured robot, at the velocity or the acceleration level (``config.control_level``).

    Args:
        config: A validated configuration (see :func:`sns_pin.config.load_config`).
        robot: The robot, if already loaded; by default it is loaded from
            ``config.robot``. The controller works on its own copy of the
            model, to which it adds the control points' operational frames.
        options: Solver tolerances; None: the defaults, with the config's ``singularity_damping``.

    Attributes:
        blocks: The constraint blocks (:data:`sns_pin.constraints.BLOCKS` that have rows), in row order.
        rows: What every row of ``A`` is (names, kinds, points, directions).
        control_points: The resolved control points.

    The limits in force (:attr:`limits`) can be changed between steps with
    :meth:`set_bounds`, :meth:`switch` and :meth:`set_normal`.

    Raises:
        ConfigError: A frame or joint of the configuration is not in the model
            (the closest names are listed), a limit is inconsistent, or
            (acceleration level) a bounded row has no acceleration box.
    """

    def __init__(self, config: Config, robot: Robot | None = None, options: SNSOptions | None = None) -> None:
        self.config = config
        # The controller adds frames to its model: never to one it was given.
        self.robot = load_robot(config.robot) if robot is None else replace(robot, model=pin.Model(robot.model))
        if options is None:
            damping = config.singularity_damping
            options = SNSOptions(damping=damping) if damping > 0.0 else DEFAULT_OPTIONS
        self.options = options
        model = self.robot.model
        if model.nv == 0:
            raise ConfigError(
                "the model has no joint left to move",
                expected="at least one joint that is not locked",
                **(config.robot.where.kwargs() if config.robot.where else {}),
            )
        self._levels = tuple(self._level(task) for task in config.tasks)
        self.control_points: tuple[ControlPoint, ...] = control_points(self.robot, config.control_points)
        blocks = (kind.from_config(self.robot, config, self.control_points) for kind in BLOCKS)
        self.blocks: tuple[ConstraintBlock, ...] = tuple(block for block in blocks if block is not None)
        self.rows: RowInfo = RowInfo.stack(*(block.rows for block in self.blocks))
        self._live = LiveLimits(self.rows, RowLimits.stack(*(block.limits for block in self.blocks)))
        self._in_force()
        self.level = config.control_level
        self.null_space_damping = config.null_space_damping
        self.warm_start = config.warm_start
        self._previous: SNSResult | None = None  # the last answer, the next warm start
        if self.level == "acceleration":
            _check_acceleration_boxes(config, self.rows, self.limits)
        task_rows = [
            (frame, _TASK_ROWS[c])
            for frame, task in zip(self._levels, config.tasks, strict=True)
            if not task.is_posture
            for c in task.components
        ]
        self._task_rows = task_rows
        self._task_sizes = tuple(
            len(level.names) if isinstance(level, _Posture) else len(task.components)
            for level, task in zip(self._levels, config.tasks, strict=True)
        )
        self._command_size = sum(self._task_sizes)
        self._slices, self._frame_commands, row, start = [], [], 0, 0  # each level's rows of J and of the command
        for level, size in zip(self._levels, self._task_sizes, strict=True):
            part = slice(start, start + size)
            if isinstance(level, _Posture):
                self._slices.append((None, level.J, part))
            else:
                self._slices.append((slice(row, row + size), None, part))
                self._frame_commands += range(start, start + size)
                row += size
            start += size
        self._data = model.createData()
        self._use(Plan.build(task_rows, self.blocks, model))
        self._nq, self._nv = model.nq, model.nv  # read once: each read of a pin.Model attribute costs
        self._unit_parts = unit_parts(model)  # (cos, sin) pairs and quaternions in q, checked each step
        # Warm-up: nothing compiles here, but the first few steps still pay one-time costs
        # that belong here, not in a control loop.
        rest = (np.zeros(model.nv),) if self.level == "acceleration" else ()
        for _ in range(3):
            try:
                self.step(self.robot.q_reference, *rest, np.zeros(sum(self.task_sizes)))
            except InputError as error:  # a model or config the solver cannot take: say which file
                raise ConfigError(
                    f"at the reference posture the controller's matrices are unusable ({error})",
                    expected="a model and limits of a robot's size (m, rad, s)",
                    **({"file": config.file} if config.file else {}),
                ) from None
        self._previous = None  # the warm-up's answers start nothing

    def _level(self, task: TaskSpec):
        """A frame level's frame id, or a posture level's ``_Posture``."""
        where = task.where.kwargs() if task.where else None
        if not task.is_posture:
            return self.robot.frame_id(task.frame, where)
        model = self.robot.model
        target = self.robot.q_reference if task.posture is None else np.array(task.posture, dtype=float)
        if target.shape != (model.nq,):
            raise ConfigError(
                f"the posture has {target.size} values for the model's {model.nq}",
                expected=f"'q: reference' or {model.nq} values, rad or m",
                **(where or {}),
            )
        if task.components:
            columns = []
            for name in task.components:
                joint = self.robot.joint_id(name, where)
                if model.joints[joint].nv != 1:
                    raise ConfigError(
                        f"joint {name!r} has {model.joints[joint].nv} velocity coordinates",
                        expected="joints of one coordinate (revolute or prismatic) in 'joints'",
                        **(where or {}),
                    )
                columns.append(model.joints[joint].idx_v)
        else:
            columns = list(range(model.nv))
        names = tuple(self.velocity_names[c] for c in columns)
        return _Posture(target, np.array(columns), np.eye(model.nv)[columns], names)

    @classmethod
    def from_yaml(cls, path: str | Path, options: SNSOptions | None = None) -> Controller:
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
        """The first task level's components."""
        return self.config.task.components

    @property
    def stacked(self) -> bool:
        """Whether the configuration has more than one task level (a step then gives a :class:`StackResult`)."""
        return len(self._levels) > 1

    @property
    def task_sizes(self) -> tuple[int, ...]:
        """Each task level's dimension ``m_k``; a step's command is their concatenation."""
        return self._task_sizes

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
        self._in_force()

    def switch(self, name: str, on: bool) -> None:
        """Switch rows on (their limits apply) or off (no bound), by row, control point or kind name."""
        self._live.switch(name, on)
        self._in_force()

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
        self._use(Plan.build(self._task_rows, self.blocks, self.model))

    def _use(self, plan: Plan) -> None:
        """Assemble steps by ``plan``, reading the frames' positions where Pinocchio keeps them.

        ``data.oMf[f].translation`` and ``data.dJ`` are views of ``self._data``'s own storage, which its
        algorithms overwrite in place: held once, they are current after each step's Pinocchio calls
        (``getFrameJacobian`` places its frame in ``data.oMf``, and every frame whose position a step reads is
        a Jacobian frame), and the C assembly reads them without a Python call per frame.
        """
        self._plan = plan
        places = self._data.oMf
        self._positions = [places[frame].translation for frame in plan.position_frames]
        self._task_positions = [places[frame].translation for frame in plan.task_frames]
        self._drift_source = self._data.dJ

    def __getstate__(self) -> dict:
        """A copy or a pickle without :meth:`_use`'s views, which would copy stale numbers (``__setstate__``
        takes new ones of the copy's own data)."""
        state = self.__dict__.copy()
        for view in ("_positions", "_task_positions", "_drift_source"):
            del state[view]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._use(self._plan)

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
    def problem(self, q, dq=None) -> ControlProblem:
        """Task levels, constraint rows and boxes at configuration ``q`` (nq,), and joint velocity ``dq`` (nv,)
        at the acceleration level (where it is required; the velocity level takes none)."""
        q = _checked("q", q, self.model.nq)
        dq = self._velocity(dq)
        evaluated = self._evaluate(q, dq)
        J, A, position = evaluated[:3]
        motion = {}
        if dq is not None:
            motion = {"dq": dq, "row_velocity": evaluated[3], "row_drift": evaluated[4]}
            task_velocity, task_drift = J @ dq, evaluated[5]
        levels, row = [], 0
        for level, task in zip(self._levels, self.config.tasks, strict=True):
            if isinstance(level, _Posture):
                J_k = level.J.copy()
                second = {"velocity": dq[level.columns], "drift": np.zeros(len(level.names))} if dq is not None else {}
                error = pin.difference(self.model, q, level.target)[level.columns]
                levels.append(TaskLevel(None, level.names, J_k, None, None, error=error, **second))
                continue
            pose = self._data.oMf[level]
            rows = slice(row, row + len(task.components))
            second = {"velocity": task_velocity[rows], "drift": task_drift[rows]} if dq is not None else {}
            levels.append(
                TaskLevel(task.frame, task.components, J[rows], pose.translation.copy(), pose.rotation.copy(), **second)
            )
            row = rows.stop
        b_min, b_max, alpha = evaluated[-2], evaluated[-1], 1.0
        if dq is None:
            pace = paced(A, b_min, b_max, self.options)
            b_min, b_max, alpha = pace.b_min, pace.b_max, pace.alpha
        return ControlProblem(
            q=q, tasks=tuple(levels), A=A, row_position=position, b_min=b_min, b_max=b_max, recovery=alpha, **motion
        )

    def solve(self, problem: ControlProblem, command) -> SNSResult:
        """The SNS answer for an evaluated problem: ``dq`` for a task velocity ``command`` (m,) at the velocity
        level; ``ddq`` (``result.ddq``) for a commanded task acceleration ``ẍ_c`` at the acceleration level,
        with ``J ddq = s (ẍ_c - J̇ dq)``.

        ``solve`` checks ``command`` (shape, NaN/inf) and names it in its error.
        """
        if self.stacked:
            J = np.vstack(
                [level.J for level in problem.tasks if level.frame is not None] or [np.zeros((0, self.model.nv))]
            )
            drift = (
                None
                if problem.dq is None
                else np.concatenate([level.drift for level in problem.tasks if level.frame is not None])
            )
            return self._stack(J, problem.dq, command, drift, problem.A, problem.b_min, problem.b_max)
        if problem.dq is None:
            return self._velocity_step(problem.J, command, problem.A, problem.b_min, problem.b_max)
        J, A, b_min, b_max, shift = problem.J, problem.A, problem.b_min, problem.b_max, None
        if self.null_space_damping != 0.0:
            preferred = -self.null_space_damping * problem.dq
            shift, b_min, b_max = null_shift(J, A, b_min, b_max, preferred, self.options.rank_tol)
        step = (J, command, problem.task_drift, A, b_min, b_max, shift)
        result = self._accelerate(*step)
        if not (self._watched.isdisjoint(result.active) and self._watched.isdisjoint(result.limiting)):
            return self._held((problem.q, problem.dq, problem.row_velocity, problem.row_drift), step, result)
        return result

    def step(self, q, *command) -> SNSResult:
        """One control step without building the problem: the same as ``solve(problem(...), ...)``. At the
        velocity level it paces the recovery (``ControlProblem.recovery``) only after an INFEASIBLE answer,
        where ``problem()`` first asks the solver whether the boxes meet: the two differ only where that
        verdict lies within the solver's tolerance (boxes apart by about ``bound_tol``).

        Velocity level: ``step(q, xdot)``, joint velocity ``dq`` (nv,) for task velocity ``xdot`` (m,) at
        ``q`` (nq,). Acceleration level: ``step(q, dq, xddot)``, joint acceleration ``result.ddq`` (nv,) for
        the commanded task acceleration ``xddot`` (m,) at the state ``(q, dq)``.
        """
        if len(command) != (2 if self.level == "acceleration" else 1):
            expected = "step(q, dq, xddot)" if self.level == "acceleration" else "step(q, xdot)"
            raise TypeError(f"at the {self.level} level a step is {expected}")
        if self.level == "velocity":
            J, A, _, b_min, b_max = self._evaluate(q)
            previous = self._previous
            result = self._velocity_step(J, command[0], A, b_min, b_max)
            if result.feasible:
                return result
            pace = paced(A, b_min, b_max, self.options, apart=True)  # rows beyond asked for more than joints give
            if not pace.rows:
                return result
            self._previous = previous
            return self._velocity_step(J, command[0], A, pace.b_min, pace.b_max)
        dq = self._velocity(command[0])
        if self.stacked:
            J, A, _, _, _, task_drift, b_min, b_max = self._evaluate(q, dq)
            return self._stack(J, dq, command[1], task_drift, A, b_min, b_max)
        damped = self.null_space_damping != 0.0
        evaluated = self._evaluate(q, dq, damped)
        J, A, task_drift, b_min, b_max = evaluated[0], evaluated[1], evaluated[5], evaluated[6], evaluated[7]
        shift = evaluated[8] if damped else None
        result = self._accelerate(J, command[1], task_drift, A, b_min, b_max, shift)
        if (result.active or result.limiting) and not (
            self._watched.isdisjoint(result.active) and self._watched.isdisjoint(result.limiting)
        ):
            step = (J, command[1], task_drift, A, b_min, b_max, shift)
            return self._held((q, dq, evaluated[3], evaluated[4]), step, result)
        return result

    def _velocity_step(self, J, xdot, A, b_min, b_max) -> SNSResult | StackResult:
        """The velocity level's answer in these boxes: the stack's, or one solve (the warm start kept)."""
        if self.stacked:
            return self._stack(J, None, xdot, None, A, b_min, b_max)
        return self._kept(solve(J, xdot, A, b_min, b_max, options=self.options, start=self._start))

    def _stack(self, J, dq, command, drift, A, b_min, b_max) -> StackResult:
        """The stack's answer for the concatenated command of every level (``J``, ``drift``: the frame
        levels' rows, in order): :func:`sns_pin.solve_stack`, with the null-space damping ``-K_N dq`` as its
        rest at the acceleration level."""
        command = _vector("xdot" if dq is None else "xddot", command, self._command_size)
        if drift is not None:
            command = command.copy()
            command[self._frame_commands] -= drift
        levels = [(J[rows] if rows is not None else posture, command[part]) for rows, posture, part in self._slices]
        rest = None if dq is None or self.null_space_damping == 0.0 else -self.null_space_damping * dq
        try:
            return solve_stack(levels, A, b_min, b_max, options=self.options, rest=rest)
        except InputError as error:  # a command with NaN or inf: name it as step() takes it
            if error.argument.startswith("levels"):
                _checked("xdot" if dq is None else "xddot", command, self._command_size)
            raise

    def _in_force(self) -> None:
        """Read the limits in force: the assembly's packed array, and the Cartesian rows with a velocity box, whose
        next velocity the acceleration step checks (:meth:`_held`)."""
        limits = self.limits
        self._limits = limits.as_array()
        bounded = np.isfinite(limits.velocity_min) | np.isfinite(limits.velocity_max)
        self._watched = frozenset(np.flatnonzero(self.rows.cartesian & bounded).tolist())
        self._velocity_box = (limits.velocity_min, limits.velocity_max)
        # A row whose velocity v is farther than this from its limits cannot come near them in one period:
        # |v⁺ - v| <= T |a| within its acceleration box, plus the margin of the check.
        T = self.config.sampling_time
        with np.errstate(invalid="ignore"):  # inf - inf (no box, no acceleration limit): NaN, every row checked
            size = np.maximum(1.0, np.maximum(np.abs(limits.velocity_min), np.abs(limits.velocity_max)))
            step = T * np.maximum(np.abs(limits.acceleration_min), np.abs(limits.acceleration_max))
            self._velocity_room = VELOCITY_NEAR * T * T * size  # how near the check starts, m/s
            reach = step + self._velocity_room
            low, high = (limits.velocity_min + reach).tolist(), (limits.velocity_max - reach).tolist()
        self._velocity_window = {h: (low[h], high[h]) for h in self._watched}

    def _held(self, state, step, result: SNSResult) -> SNSResult:
        """The acceleration step's answer, with every Cartesian row it holds at its box inside its velocity box at
        the next sample.

        The step predicts a row's next velocity to first order, ``v⁺ = v + T (A_r ddq + J̇_r dq)``; the true one,
        ``A_r(q⁺) dq⁺``, differs by a second-order term in ``T``. Where the answer
        holds a Cartesian row (``active`` or ``limiting``) whose predicted ``v⁺`` lies within ``VELOCITY_NEAR T²``
        of a velocity limit (relative), the step evaluates the row at the next state ``q⁺ = q ⊕ (T dq + T²/2 ddq)``,
        ``dq⁺ = dq + T ddq`` (one kinematics pass) and, where ``v⁺`` exceeds the limit, lowers the row's box by the
        excess over ``T`` and solves again, up to :data:`CORRECTIONS` times. ``state``: ``(q, dq,
        row_velocity, row_drift)``; ``step``: :meth:`_accelerate`'s arguments; ``result``: its answer."""
        q, dq, velocity, drift = state
        window = self._velocity_window
        for _ in range(CORRECTIONS):
            held = set(result.active + result.limiting)
            rows = sorted(h for h in held if h in window and not window[h][0] < velocity[h] < window[h][1])
            if not rows:
                return result
            J, xddot, task_drift, A, b_min, b_max, shift = step
            T, low, high = self.config.sampling_time, *self._velocity_box
            ddq = result.dq
            predicted = velocity[rows] + T * (A[rows] @ ddq + drift[rows])
            room = self._velocity_room[rows]
            near = (predicted > high[rows] - room) | (predicted < low[rows] + room)
            if not near.any():
                return result
            rows = [h for h, close in zip(rows, near, strict=True) if close]
            q = _vector("q", q, self._nq)  # step() hands it on as given (a list, say)
            q_next = pin.integrate(self.model, q, T * dq + (T * T / 2.0) * ddq)
            actual = self._evaluate(q_next)[1][rows] @ (dq + T * ddq)
            over, under = actual - high[rows], low[rows] - actual
            if max(over.max(), under.max()) <= 0.0:
                return result
            y = A[rows] @ (ddq if shift is None else ddq - shift)  # the rows' values in the boxes of A y
            b_min, b_max = b_min.copy(), b_max.copy()
            for h, value, up, down in zip(rows, y, over, under, strict=True):
                guard = ROUNDING_GUARD * max(1.0, abs(high[h]), abs(low[h]))
                if up > 0.0:
                    b_max[h] = max(min(b_max[h], value - (up + guard) / T), b_min[h])
                if down > 0.0:
                    b_min[h] = min(max(b_min[h], value + (down + guard) / T), b_max[h])
            result = self._accelerate(J, xddot, task_drift, A, b_min, b_max, shift)
        return result

    @property
    def _start(self) -> SNSResult | None:
        """The warm start of the next solve: the last answer with ``warm_start``, else None."""
        return self._previous if self.warm_start else None

    def _kept(self, result: SNSResult) -> SNSResult:
        """``result``, kept as the next warm start where ``warm_start`` is on."""
        if self.warm_start:
            self._previous = result
        return result

    def reset(self) -> None:
        """Forget the last answer: the next step starts from no saturated row (``warm_start``)."""
        self._previous = None

    def _accelerate(self, J, xddot, task_drift, A, b_min, b_max, shift) -> SNSResult:
        """``ddq`` with ``J ddq = s (xddot - task_drift)`` in the boxes, nearest to the null-space damping
        ``P (-K_N dq)``: ``shift`` (None without damping), the boxes being already those of ``A y``.

        With ``P`` the projector onto ``null(J)`` and ``ddq = y + P ddq_N``, ``J ddq = J y``: the solver finds
        the least ``y`` in the boxes moved by ``A P ddq_N``, so the self-motion decays at ``K_N`` (1/s) where the
        boxes let it, and the task, its scale and every bound are those of ``ddq``. In one C call where the
        extension was built (``solve_acceleration``: the same operations); the path below converts, names
        errors, or runs without it.
        """
        start = self._start
        if solve_acceleration is not None:
            result = solve_acceleration(J, xddot, task_drift, A, b_min, b_max, self.options, shift, start)
            if result is not None:
                return self._kept(result)
        target = _vector("xddot", xddot, task_drift.size) - task_drift
        try:
            result = solve(J, target, A, b_min, b_max, options=self.options, start=start)
        except InputError as error:  # the drift is finite (dq is): what the solve refuses in the target is xddot's
            if error.argument == "xdot":
                bad = np.flatnonzero(~np.isfinite(target))
                message = f"holds NaN or inf at index [{bad[0]}]" if bad.size else str(error).removeprefix("xdot: ")
                raise InputError("xddot", message) from None
            raise
        self._kept(result)  # y's saturation set: the next step's boxes are again those of A y
        if shift is None:
            return result
        ddq = result.dq + shift  # a new array: a re-solve of the step (_held) takes shift again
        ddq.flags.writeable = False
        return SNSResult(ddq, *result[1:])

    def _velocity(self, dq) -> np.ndarray | None:
        """``dq`` checked for this level: required (nv,) at the acceleration level, refused at the velocity one."""
        if dq is not None and self.level == "acceleration":
            return _vector("dq", dq, self._nv)
        if self.level == "velocity":
            if dq is not None:
                raise InputError("dq", "the velocity level takes no joint velocity (control_level: velocity)")
            return None
        raise InputError("dq", "the acceleration level needs the joint velocity (nv,)")

    def _evaluate(self, q, dq=None, damped: bool = False):
        """The assembled step at ``q`` (and ``dq`` at the acceleration level): one kinematics pass, fresh arrays.

        Velocity level: ``(J, A, row_position, b_min, b_max)``; acceleration level: ``(J, A, row_position,
        row_velocity, row_drift, task_drift, b_min, b_max)`` (:meth:`Plan.assemble`), and with ``damped`` the
        boxes of ``A y`` and the null-space damping's ``shift`` last (``ddq = y + shift``). Only the frames a
        step needs are placed (``getFrameJacobian`` updates ``data.oMf`` for its frame; :meth:`_use`'s views read
        it). ``q`` that is not a finite float64 array of shape (nq,) raises the :class:`InputError` that
        names it.
        """
        model, data, plan = self.robot.model, self._data, self._plan
        q = _vector("q", q, self._nq)
        if self._unit_parts and not pin.isNormalized(model, q, UNIT):  # pinocchio would take it as is: a wrong pose
            part = off_unit(q, self._unit_parts)
            if part is not None:
                what, stop = "(cos, sin) pair" if part.size == 2 else "quaternion (x, y, z, w)", part.start + part.size
                raise InputError(
                    "q",
                    f"joint {part.joint!r}: its {what} q[{part.start}:{stop}] = {q[part.start : stop].tolist()} has"
                    f" norm {part.norm(q):.6g}, not 1 (pin.integrate keeps it 1; pin.normalize(model, q) makes it so)",
                )
        local_world = pin.LOCAL_WORLD_ALIGNED
        motion = damping = None
        if dq is None:
            pin.computeJointJacobians(model, data, q)
        else:  # J and J̇ in one pass; a q or dq with NaN or inf makes the assembly return None, below
            pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        jacobian = pin.getFrameJacobian  # which also places the frame: self._positions views it (_use)
        jacobians = [jacobian(model, data, frame, local_world) for frame in plan.jacobian_frames]
        if dq is not None:  # the frames' drifts from data.dJ in the assembly (frame_drift), not a call per frame
            motion = (dq, self._drift_source, self._task_positions)
            damping = (self.null_space_damping, self.options.rank_tol) if damped else None
        T = self.config.sampling_time
        evaluated = plan.assemble(jacobians, self._positions, q, T, self._limits, motion, damping)
        if evaluated is None:
            _checked("q", q, self._nq)  # raises: q holds NaN or inf
            _checked("dq", dq, self._nv)
        return evaluated


#: How near a held Cartesian row's predicted next velocity must come to its velocity limit for the acceleration
#: step to check it at the next state (:meth:`Controller._held`), 1/s^2: times T^2 (the prediction error's
#: order) and the limit (at least 1 m/s); 1e-3 m/s at T = 1 ms for limits up to 1 m/s.
VELOCITY_NEAR = 1e3
#: How many times the acceleration step re-solves a step whose held rows leave their velocity boxes.
CORRECTIONS = 3
#: How far inside the limit (relative, at least 1 m/s) a corrected row aims: its rounding.
ROUNDING_GUARD = 1e-12


@dataclass(frozen=True)
class _Posture:
    """A posture level: its target configuration (nq,), velocity coordinates, rows of the identity, names."""

    target: np.ndarray
    columns: np.ndarray
    J: np.ndarray
    names: tuple[str, ...]


def _check_acceleration_boxes(config: Config, rows: RowInfo, limits: RowLimits) -> None:
    """At the acceleration level every bounded row needs a finite acceleration box (its braking and its hard
    bound), both ends.

    Raises:
        ConfigError: The first row without one, with the key that gives it.
    """
    bounded = np.isfinite(
        np.array([limits.position_min, limits.position_max, limits.velocity_min, limits.velocity_max])
    )
    braked = np.isfinite(limits.acceleration_min) & np.isfinite(limits.acceleration_max)
    missing = np.flatnonzero(bounded.any(axis=0) & ~braked)
    if not missing.size:
        return
    r = int(missing[0])
    name = rows.names[r]
    if rows.kinds[r] == "joint":
        overridden = any(joint == name for joint, _ in config.joint_limits.joints)
        key_path = f"joint_limits.joints.{name}.acceleration" if overridden else "joint_limits.all.acceleration"
    else:
        index = next(i for i, point in enumerate(config.control_points) if point.name == rows.points[r])
        planes = [plane.name for plane in config.control_points[index].half_spaces]
        local = name.split(".", 1)[1]
        key_path = f"control_points[{index}]." + (
            f"half_spaces[{planes.index(local)}].acceleration" if local in planes else "acceleration"
        )
    box = f"[{limits.acceleration_min[r]:g}, {limits.acceleration_max[r]:g}]"
    raise ConfigError(
        f"row {name!r} is bounded but its acceleration box {box} is not finite ({len(missing)} such rows)",
        expected="an acceleration bound for every bounded row at 'control_level: acceleration': a positive "
        "number a (the box [-a, a]) or {min, max} with both ends, rad/s^2 or m/s^2",
        file=config.file,
        key_path=key_path,
    )


def _vector(name: str, value, size: int) -> np.ndarray:
    """``value`` itself when it is a C-contiguous float64 array of shape (size,), whose NaN/inf the C code
    refuses next (the step's fast path), else :func:`_checked`'s copy of it."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,) and value.flags.c_contiguous:
        return value
    return _checked(name, value, size)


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
