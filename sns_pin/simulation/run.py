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

import numpy as np
import pinocchio as pin
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from sns_pin.config.schema import ANGULAR, LINEAR, SimulationSpec
from sns_pin.controller import Controller
from sns_pin.simulation.path import TaskPath
from sns_pin.simulation.preflight import initial_configuration, initial_velocity
from sns_pin.simulation.trajectory import RECORDED, Trajectory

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
    is_linear = np.array([c in LINEAR for c in components])
    gain = np.broadcast_to(np.array(spec.gain, dtype=float), (len(components),))
    second_order = controller.level == "acceleration"
    damping = np.broadcast_to(
        2.0 * np.sqrt(gain) if spec.damping is None else np.array(spec.damping, dtype=float), (len(components),)
    )

    q = initial_configuration(controller, spec)
    dq = initial_velocity(controller, spec) if second_order else None
    first = controller.problem(q, dq)
    path = TaskPath.from_spec(spec, first.task_position[linear], first.task_rotation)
    steps = int(round(path.duration / T)) + 1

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
                x_des, xdot_des = path.sample(t)
                rotation_des, omega_des = path.sample_rotation(t)
                rotation_error = pin.log3(rotation_des @ problem.task_rotation.T)  # rad, world axes
                error = np.empty(len(components))
                error[is_linear] = x_des - problem.task_position[linear]
                error[~is_linear] = rotation_error[angular]
                feedforward = np.empty(len(components))
                feedforward[is_linear] = xdot_des
                feedforward[~is_linear] = omega_des[angular]
                if second_order:  # the commanded task acceleration (the path's is 0 between its knots)
                    result = controller.solve(
                        problem, damping * (feedforward - problem.tasks[0].velocity) + gain * error
                    )
                    motion = {
                        "dq": problem.dq,
                        "ddq": result.ddq,
                        "a_dot": problem.row_velocity,
                        "a_ddot": problem.A @ result.ddq + problem.row_drift,
                    }
                else:
                    result = controller.solve(problem, feedforward + gain * error)
                    motion = {"dq": result.dq, "ddq": (), "a_dot": problem.A @ result.dq, "a_ddot": ()}
                active = np.zeros(rows, dtype=bool)
                active[list(result.active)] = True
                limiting = np.zeros(rows, dtype=bool)
                limiting[list(result.limiting)] = True
                for name, value in (
                    ("t", t),
                    ("q", problem.q),
                    ("dq", motion["dq"]),
                    ("ddq", motion["ddq"]),
                    ("scale", result.scale),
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
                    ("status", result.status.value),
                    ("iterations", result.iterations),
                    ("position_min", limits.position_min),
                    ("position_max", limits.position_max),
                    ("velocity_min", limits.velocity_min),
                    ("velocity_max", limits.velocity_max),
                    ("acceleration_min", limits.acceleration_min),
                    ("acceleration_max", limits.acceleration_max),
                    ("row_directions", controller.rows.directions),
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
            return _trajectory(controller, log, len(linear), components, interrupted)
        except KeyboardInterrupt:
            interrupted = True


def _trajectory(controller: Controller, log: dict, linear: int, components, interrupted: bool) -> Trajectory:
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
        task_components=tuple(c for c in components if c in LINEAR),
        angular_components=tuple(c for c in components if c in ANGULAR),
        sampling_time=controller.sampling_time,
        control_level=controller.level,
        config=str(controller.config.file.resolve()) if controller.config.file else "",
        interrupted=interrupted,
    )
