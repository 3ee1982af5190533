r"""The paper's closed loop: track a task path with SNS under every bound, at either control level.

At each period ``T`` (s), with ``x`` the task position and ``x_d``, ``\dot x_d``
the path, at the velocity level

.. math::

    \dot x = \dot x_d + K_p (x_d - x), \qquad \dot q = \mathrm{SNS}(J, \dot x, A, b_{min}, b_{max}),
    \qquad q \leftarrow q \oplus \dot q\, T

(``pin.integrate``), and at the acceleration level (a double integrator, exact for the joints)

.. math::

    \ddot x_c = K_d (\dot x_d - J \dot q) + K_p (x_d - x), \qquad
    \ddot q = \mathrm{SNS}(J, \ddot x_c - \dot J \dot q, A, b_{min}, b_{max}), \qquad
    q \leftarrow q \oplus (T \dot q + \tfrac{T^2}{2} \ddot q), \quad \dot q \leftarrow \dot q + T \ddot q.

The path is a polyline at constant speed per segment, so ``\ddot x_d = 0``
between its knots. Angular task components track the orientation ``R_d(t)``
of the path (held at ``q0``'s without ``orientations``) with the world-frame
error ``e_R = log3(R_d R^T)`` (rad) and the path's angular velocity
``omega_d`` as feed-forward: ``omega = omega_d + K_p e_R`` (velocity level),
``K_d (omega_d - omega) + K_p e_R`` (acceleration level).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from sns_pin.config.schema import ANGULAR, DEFAULT_GAIN, LINEAR, PathSpec, SimulationSpec
from sns_pin.controller import Controller
from sns_pin.simulation.path import TaskPath
from sns_pin.simulation.preflight import initial_configuration, initial_velocity
from sns_pin.simulation.trajectory import RECORDED, Trajectory
from sns_pin.solver import StackResult

#: Runs with at least this many steps show a progress bar (about a second at 1 ms a step).
PROGRESS_STEPS = 1000


def simulate(
    controller: Controller,
    spec: SimulationSpec | None = None,
    *,
    progress: bool | None = None,
    on_step: Callable[[int, np.ndarray], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> Trajectory:
    """Run the closed loop and return its log.

    Args:
        controller: The configured controller.
        spec: The scenario; default: the ``simulation:`` section of the controller's config.
        progress: Show a progress bar; default: for runs of at least 1000 steps.
        on_step: Called as ``on_step(k, q)`` after each step (a live viewer, or a program that
            changes the controller's bounds for the next step: the log keeps those in force at each step).

        stop: Polled before each step; ``True`` ends the run as Ctrl-C does (``sns-pin simulate``
            turns Ctrl-C into this, so that no ``KeyboardInterrupt`` lands inside a step).

    Returns:
        The :class:`Trajectory`. Ctrl-C stops the run cleanly: the steps
        computed so far are returned with ``interrupted=True``.
    """
    spec = controller.config.simulation if spec is None else spec
    model, T = controller.model, controller.sampling_time
    components = controller.task_components
    linear = [LINEAR.index(c) for c in components if c in LINEAR]
    angular = [ANGULAR.index(c) for c in components if c in ANGULAR]
    second_order = controller.level == "acceleration"

    q = initial_configuration(controller, spec)
    dq = initial_velocity(controller, spec) if second_order else None
    first = controller.problem(q, dq)
    trackers = _trackers(controller, spec, first)
    duration = max(tracker.path.duration for tracker in trackers if tracker.path is not None)  # every path's end
    steps = int(round(duration / T)) + 1
    log = {name: [] for name in RECORDED}
    rows = len(controller.row_names)
    show = steps >= PROGRESS_STEPS if progress is None else progress
    interrupted = False
    with Progress(
        TextColumn("simulating"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} steps"),
        TimeRemainingColumn(),
        disable=not show,
        transient=True,
    ) as bar:
        task_id = bar.add_task("run", total=steps)
        try:
            for k in range(steps):
                if stop is not None and stop():
                    interrupted = True
                    break
                t = k * T
                problem = first if k == 0 else controller.problem(q, dq)
                limits = controller.limits  # in force at this step (a program may change them between steps)
                tracked = [
                    tracker.command(t, level, second_order)
                    for tracker, level in zip(trackers, problem.tasks, strict=True)
                ]
                result = controller.solve(problem, np.concatenate([level.command for level in tracked]))
                x_des, rotation_des, rotation_error = (
                    tracked[0].position,
                    tracked[0].rotation,
                    tracked[0].rotation_error,
                )
                if second_order:
                    motion = {
                        "dq": problem.dq,
                        "ddq": result.ddq,
                        "a_dot": problem.row_velocity,
                        "a_ddot": problem.A @ result.ddq + problem.row_drift,
                    }
                else:
                    motion = {"dq": result.dq, "ddq": (), "a_dot": problem.A @ result.dq, "a_ddot": ()}
                levels = _levels(result)
                active = np.zeros(rows, dtype=bool)
                active[list(levels["active"])] = True
                limiting = np.zeros(rows, dtype=bool)
                limiting[list(levels["limiting"])] = True
                for name, value in (
                    ("t", t),
                    ("q", problem.q),
                    ("dq", motion["dq"]),
                    ("ddq", motion["ddq"]),
                    ("scale", levels["scales"][0]),
                    ("x", problem.task_position[linear]),
                    ("x_des", x_des),
                    ("orientation_error", rotation_error[angular]),
                    ("rotation_des", rotation_des),
                    ("a", problem.row_position),
                    ("a_dot", motion["a_dot"]),
                    ("a_ddot", motion["a_ddot"]),
                    ("b_min", problem.b_min),
                    ("b_max", problem.b_max),
                    ("active", active),
                    ("limiting", limiting),
                    ("status", levels["statuses"][0]),
                    ("iterations", result.iterations),
                    ("recovery", problem.recovery),
                    ("position_min", limits.position_min),
                    ("position_max", limits.position_max),
                    ("velocity_min", limits.velocity_min),
                    ("velocity_max", limits.velocity_max),
                    ("acceleration_min", limits.acceleration_min),
                    ("acceleration_max", limits.acceleration_max),
                    ("row_directions", controller.rows.directions),
                    ("level_scale", levels["scales"]),
                    ("level_error", [level.error for level in tracked]),
                    ("level_target", [level.target for level in tracked]),
                    ("level_residual", levels["residuals"]),
                    ("level_status", levels["statuses"]),
                ):
                    log[name].append(value)
                if second_order:
                    q = pin.integrate(model, q, T * dq + (T * T / 2.0) * result.ddq)
                    dq = dq + T * result.ddq
                else:
                    q = pin.integrate(model, q, result.dq * T)
                if on_step is not None:
                    on_step(k, q)
                bar.advance(task_id)
        except KeyboardInterrupt:
            interrupted = True

    while True:  # a Ctrl-C while the log is put together: the steps done are complete, build it again
        try:
            return _trajectory(controller, log, len(linear), components, interrupted, trackers)
        except KeyboardInterrupt:
            interrupted = True


class _Tracked(NamedTuple):
    """A level's command at one step, and what it tracks there.

    Attributes:
        command: The level's command (m_k,): task velocity, or task acceleration at the acceleration level.
        error: The norm of the level's error vector (m, rad, or the joints' units).
        target: The level's desired pose (4, 4), world frame (see :meth:`_Tracker.command`).
        position, rotation: A frame level's path sample, (d,) m and (3, 3); ``None`` for a posture.
        rotation_error: A frame level's ``log3(R_d R^T)``, (3,) rad, world axes; ``None`` for a posture.
    """

    command: np.ndarray
    error: float
    target: np.ndarray
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    rotation_error: np.ndarray | None = None


class _Tracker:
    """One task level's feedback: its command from its error and its path's feed-forward.

    A frame level tracks its path's position (linear components) and orientation (angular ones, error
    ``log3(R_d R^T)``, world axes); a posture level its target configuration (``TaskLevel.error``), at rest.
    Velocity level: ``xdot_d + K_p e``; acceleration level: ``xddot_d + K_d (xdot_d - J dq) + K_p e``.
    """

    def __init__(self, name: str, components, gain, damping, path: TaskPath | None) -> None:
        size = len(components)
        self.name = name
        self.path = path
        self.linear = [LINEAR.index(c) for c in components if c in LINEAR] if path is not None else []
        self.angular = [ANGULAR.index(c) for c in components if c in ANGULAR] if path is not None else []
        self.is_linear = np.array([c in LINEAR for c in components]) if path is not None else np.zeros(size, bool)
        self.gain = np.broadcast_to(np.array(gain, dtype=float), (size,))
        self.damping = np.broadcast_to(
            2.0 * np.sqrt(self.gain) if damping is None else np.array(damping, dtype=float), (size,)
        )

    def command(self, t: float, level, second_order: bool) -> _Tracked:
        """The level's :class:`_Tracked` at time ``t`` (s) for its evaluated :class:`TaskLevel`; the target is a
        frame level's desired pose (its frame's own position or orientation where the level has no such
        component), the identity for a posture."""
        target, sample = np.eye(4), {}
        if self.path is None:  # a posture: its error, held at rest
            error, feedforward = np.asarray(level.error), np.zeros(len(level.error))
        else:
            x_des, xdot_des = self.path.sample(t)
            rotation_des, omega_des = self.path.sample_rotation(t)
            rotation_error = pin.log3(rotation_des @ level.rotation.T)  # rad, world axes
            target[:3, :3] = rotation_des if len(self.angular) else level.rotation
            target[:3, 3] = level.position
            target[self.linear, 3] = x_des
            error = np.empty(len(self.is_linear))
            error[self.is_linear] = x_des - level.position[self.linear]
            error[~self.is_linear] = rotation_error[self.angular]
            feedforward = np.empty(len(self.is_linear))
            feedforward[self.is_linear] = xdot_des
            feedforward[~self.is_linear] = omega_des[self.angular]
            sample = {"position": x_des, "rotation": rotation_des, "rotation_error": rotation_error}
        if second_order:  # the commanded task acceleration, with the path's own (its time law's ramps)
            command = self.damping * (feedforward - level.velocity) + self.gain * error
            if self.path is not None and self.path.blend > 0.0:
                linear, angular = self.path.feedforward(t)
                command[self.is_linear] += linear
                command[~self.is_linear] += angular[self.angular]
        else:
            command = feedforward + self.gain * error
        return _Tracked(command, float(np.linalg.norm(error)), target, **sample)


def _trackers(controller: Controller, spec: SimulationSpec, first) -> list[_Tracker]:
    """Each level's :class:`_Tracker`: level 1 on ``spec``'s path and gains, the others on their own (a frame
    level without a path holds its pose at ``q0``)."""
    level = controller.level
    trackers = []
    for k, (task, evaluated) in enumerate(zip(controller.config.tasks, first.tasks, strict=True)):
        if task.is_posture:
            gain = task.gain or (DEFAULT_GAIN[level],)
            trackers.append(_Tracker("posture", evaluated.components, gain, task.damping, None))
            continue
        linear = [LINEAR.index(c) for c in task.components if c in LINEAR]
        path_spec = spec if k == 0 else (task.path or PathSpec())
        path = TaskPath.from_spec(path_spec, evaluated.position[linear], evaluated.rotation)
        gain, damping = (spec.gain, spec.damping) if k == 0 else (task.gain or (DEFAULT_GAIN[level],), task.damping)
        trackers.append(_Tracker(f"{task.frame}: {' '.join(task.components)}", task.components, gain, damping, path))
    return trackers


def _levels(result) -> dict:
    """What the log keeps of a step's :class:`SNSResult` or :class:`StackResult`, per level."""
    if isinstance(result, StackResult):
        active = sorted({row for rows in result.active for row in rows})
        return {
            "scales": list(result.scales),
            "statuses": [status.value for status in result.statuses],
            "residuals": list(result.residuals),
            "active": active,
            "limiting": (),
        }
    return {
        "scales": [result.scale],
        "statuses": [result.status.value],
        "residuals": [result.task_residual],
        "active": result.active,
        "limiting": result.limiting,
    }


def _trajectory(controller: Controller, log: dict, linear: int, components, interrupted: bool, trackers) -> Trajectory:
    """The :class:`Trajectory` of the recorded lists (a Ctrl-C can land between two appends: whole steps only)."""
    model, rows = controller.model, len(controller.rows)
    steps_done = min(len(values) for values in log.values())
    widths = {
        "q": model.nq,
        "dq": model.nv,
        "ddq": model.nv if controller.level == "acceleration" else 0,
        "x": linear,
        "x_des": linear,
        "orientation_error": len([c for c in components if c in ANGULAR]),
        "rotation_des": (3, 3),
        "a": rows,
        "a_dot": rows,
        "a_ddot": rows if controller.level == "acceleration" else 0,
        "b_min": rows,
        "b_max": rows,
        "active": rows,
        "limiting": rows,
        "position_min": rows,
        "position_max": rows,
        "velocity_min": rows,
        "velocity_max": rows,
        "acceleration_min": rows,
        "acceleration_max": rows,
        "row_directions": (rows, 3),
        "level_scale": len(trackers),
        "level_error": len(trackers),
        "level_residual": len(trackers),
        "level_status": len(trackers),
        "level_target": (len(trackers), 4, 4),
    }
    arrays = {
        name: np.array(values[:steps_done]) if steps_done else np.zeros((0, *np.atleast_1d(widths.get(name, ()))))
        for name, values in log.items()
    }
    info = controller.rows
    return Trajectory(
        **arrays,
        joint_names=controller.velocity_names,
        row_names=info.names,
        row_kinds=info.kinds,
        row_points=info.points,
        row_cartesian=info.cartesian,
        level_names=tuple(tracker.name for tracker in trackers),
        task_components=tuple(c for c in components if c in LINEAR),
        angular_components=tuple(c for c in components if c in ANGULAR),
        sampling_time=controller.sampling_time,
        control_level=controller.level,
        config=str(controller.config.file.resolve()) if controller.config.file else "",
        interrupted=interrupted,
    )
