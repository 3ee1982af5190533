"""The paper's Figs. 1-4, and Fig. 5 for a stack, from a trajectory (matplotlib figures, saved as PNG).

The functions return ``matplotlib.figure.Figure`` objects (no pyplot state):
a notebook shows them as the value of a cell.

1. Initial and final configurations, the desired path, the Cartesian
   limits seen edge-on (dashed lines ``n . x = P``) and the control-point traces.
2. Task position errors and the scale factor over time.
3. Joint positions and velocities with their bounds.
4. Cartesian rows (control-point coordinates, half-spaces ``n . p``) and their velocities, with their bounds.
5. A stack of tasks: each level's error and scale over time, and its status.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure

from sns_pin.controller import Controller
from sns_pin.simulation.trajectory import Trajectory

AXES = "xyz"


def plane_axes(trajectory: Trajectory) -> tuple[int, int]:
    """World axes of Fig. 1: the task's two linear components, else the x-z side view."""
    axes = sorted(AXES.index(c) for c in trajectory.task_components)
    return (axes[0], axes[1]) if len(axes) == 2 else (0, 2)


def _chain(controller: Controller, q: np.ndarray, task_frame: int) -> np.ndarray:
    """Joint origins and the task frame position at ``q``, shape (k, 3), m."""
    model = controller.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    points = [data.oMi[j].translation for j in range(1, model.njoints)]
    return np.array(points + [data.oMf[task_frame].translation])


def _bound_lines(ax, t, low, high, color="red"):
    """A row's bounds in force over time (N,): a horizontal line while constant, else a step line."""
    for values in (low, high):
        if not np.isfinite(values).any():
            continue
        if np.all(values == values[0]):
            ax.axhline(values[0], color=color, linestyle=":", linewidth=1.2)
        else:
            ax.step(t, np.where(np.isfinite(values), values, np.nan), where="post", color=color, linestyle=":")


def figure_configurations(trajectory: Trajectory, controller: Controller):
    h, v = plane_axes(trajectory)
    fig = Figure(figsize=(7, 5.5))
    ax = fig.subplots()
    task_frame = controller.robot.frame_id(controller.config.task.frame)
    for q, color, label in ((trajectory.q[0], "black", "initial"), (trajectory.q[-1], "0.6", "final")):
        chain = _chain(controller, q, task_frame)
        ax.plot(chain[:, h], chain[:, v], "-", color=color, linewidth=3, label=f"{label} configuration", zorder=2)
        ax.plot(chain[:, h], chain[:, v], "o", color="red", markersize=6, markerfacecolor="none", zorder=3)
    linear = list(trajectory.task_components)
    if AXES[h] in linear and AXES[v] in linear:
        ax.plot(
            trajectory.x_des[:, linear.index(AXES[h])],
            trajectory.x_des[:, linear.index(AXES[v])],
            color="tab:blue",
            linewidth=2,
            label="desired path",
        )
    drawn = set()
    for r, k in ((r, k) for k in dict.fromkeys((0, len(trajectory) - 1)) for r in trajectory.cartesian_rows):
        n = trajectory.row_directions[k, r]  # the bounds in force at the start, and at the end if they moved
        off_plane = np.delete(n, [h, v])
        if np.any(off_plane != 0.0):
            continue  # the plane n . x = P is not seen edge-on in this view
        for value in (trajectory.position_min[k, r], trajectory.position_max[k, r]):
            key = (n[h], n[v], value)
            if np.isfinite(value) and key not in drawn:
                drawn.add(key)
                # The line n_h x_h + n_v x_v = P: through P n (n is a unit vector), along (-n_v, n_h).
                through = np.array([n[h], n[v]]) * value
                ax.axline(
                    through,
                    through + [-n[v], n[h]],
                    color="red",
                    linestyle="--",
                    linewidth=1.2,
                    label="Cartesian limits" if len(drawn) == 1 else None,
                )
    for i, point in enumerate(controller.control_points):
        trace = _point_trace(controller, trajectory, point.frame_id)
        ax.plot(
            trace[:, h],
            trace[:, v],
            "--",
            color="tab:green",
            linewidth=1,
            label="control-point paths" if i == 0 else None,
        )
    ax.set_xlabel(f"{AXES[h]} [m]")
    ax.set_ylabel(f"{AXES[v]} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Fig. 1: initial and final configurations")
    return fig


def _point_trace(controller: Controller, trajectory: Trajectory, frame_id: int, samples: int = 400) -> np.ndarray:
    """World position of a frame along the trajectory (subsampled), m."""
    model = controller.model
    data = model.createData()
    picks = np.unique(np.linspace(0, len(trajectory) - 1, min(samples, len(trajectory))).astype(int))
    trace = []
    for k in picks:
        pin.framesForwardKinematics(model, data, trajectory.q[k])
        trace.append(data.oMf[frame_id].translation.copy())
    return np.array(trace)


def figure_error_scale(trajectory: Trajectory):
    angular = bool(trajectory.angular_components)
    fig = Figure(figsize=(7, 6.5 if angular else 5))
    axes = fig.subplots(3 if angular else 2, 1, sharex=True)
    ax_error, ax_scale = axes[0], axes[-1]
    error = (trajectory.x_des - trajectory.x) * 1e3
    for i, name in enumerate(trajectory.task_components):
        ax_error.plot(trajectory.t, error[:, i], label=f"e_{name}")
    ax_error.set_ylabel("position error [mm]")
    ax_error.legend(fontsize=8)
    ax_error.grid(alpha=0.3)
    ax_error.set_title("Fig. 2: end-effector errors and task scaling factor")
    if angular:  # log3(R_d R^T), world axes
        ax_rotation = axes[1]
        for i, name in enumerate(trajectory.angular_components):
            ax_rotation.plot(trajectory.t, np.degrees(trajectory.orientation_error[:, i]), label=f"e_{name}")
        ax_rotation.set_ylabel("orientation error [deg]")
        ax_rotation.legend(fontsize=8)
        ax_rotation.grid(alpha=0.3)
    ax_scale.plot(trajectory.t, trajectory.scale, color="tab:purple")
    ax_scale.set_ylabel("scale s [-]")
    ax_scale.set_xlabel("time [s]")
    ax_scale.set_ylim(-0.05, 1.05)
    ax_scale.grid(alpha=0.3)
    inset = ax_scale.inset_axes([0.55, 0.12, 0.4, 0.5])
    early = trajectory.t <= 0.05
    inset.plot(trajectory.t[early] * 1e3, trajectory.scale[early], color="tab:purple")
    inset.set_xlabel("time [ms]", fontsize=7)
    inset.tick_params(labelsize=7)
    inset.set_title("first 50 ms", fontsize=7)
    fig.tight_layout()
    return fig


def _rows_figure(
    trajectory: Trajectory,
    rows: list[int],
    values: np.ndarray,
    title: str,
    position_unit: str,
    velocity_unit: str,
    position_label: str,
):
    """Positions and velocities of ``rows`` with their bounds; at the acceleration level their accelerations too."""
    second_order = trajectory.control_level == "acceleration"
    fig = Figure(figsize=(7, 9.0 if second_order else 6.5))
    axes = fig.subplots(3 if second_order else 2, 1, sharex=True)
    panels = [
        (values, trajectory.position_min, trajectory.position_max, f"{position_label} [{position_unit}]"),
        (trajectory.a_dot[:, rows], trajectory.velocity_min, trajectory.velocity_max, f"velocity [{velocity_unit}]"),
    ]
    if second_order:
        label = f"acceleration [{velocity_unit}²]"
        panels.append((trajectory.a_ddot[:, rows], trajectory.acceleration_min, trajectory.acceleration_max, label))
    for ax, (shown, low, high, label) in zip(axes, panels, strict=True):
        for i, r in enumerate(rows):
            ax.plot(trajectory.t, shown[:, i], color=f"C{i % 10}", label=trajectory.row_names[r])
            _bound_lines(ax, trajectory.t, low[:, r], high[:, r])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(fontsize=7, ncol=min(len(rows), 4), loc="best")
    axes[0].set_title(title)
    fig.tight_layout()
    return fig


def figure_joints(trajectory: Trajectory):
    rows = list(trajectory.joint_rows)
    return _rows_figure(
        trajectory, rows, trajectory.a[:, rows], "Fig. 3: joints (dotted: bounds)", "rad", "rad/s", "joint position"
    )


def figure_control_points(trajectory: Trajectory):
    rows = list(trajectory.cartesian_rows)
    return _rows_figure(
        trajectory,
        rows,
        trajectory.a[:, rows],
        "Fig. 4: control points, n . p (dotted: bounds)",
        "m",
        "m/s",
        "coordinate n . p",
    )


def figure_levels(trajectory: Trajectory):
    """Fig. 5 (a stack of tasks): each level's tracking error (log scale: m for positions, rad for angles and
    joints) and scale, with the steps where a level is not met (neither ``ok`` nor ``scaled``) shaded."""
    levels = len(trajectory.level_names)
    fig = Figure(figsize=(7, 2.2 * levels + 0.6))
    axes = fig.subplots(levels, 1, sharex=True, squeeze=False)[:, 0]
    t = trajectory.t
    for k, ax in enumerate(axes):
        ax.semilogy(t, np.maximum(trajectory.level_error[:, k], 1e-12), color="tab:blue")
        ax.set_ylabel("|error|", color="tab:blue")
        ax.set_title(f"level {k + 1}: {trajectory.level_names[k]}", fontsize=9)
        ax.grid(alpha=0.3)
        missed = ~np.isin(trajectory.level_status[:, k], ("ok", "scaled"))
        if missed.any():
            ax.fill_between(t, 0, 1, where=missed, transform=ax.get_xaxis_transform(), color="0.85", label="not met")
            ax.legend(fontsize=7, loc="upper left")
        scale = ax.twinx()
        scale.plot(t, trajectory.level_scale[:, k], color="tab:purple")
        scale.set_ylim(-0.05, 1.05)
        scale.set_ylabel("scale", color="tab:purple")
    axes[0].figure.suptitle("Fig. 5: the stack of tasks, highest priority first")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def save_figures(
    trajectory: Trajectory, controller: Controller, folder: str | Path, stop: Callable[[], bool] | None = None
) -> list[Path]:
    """Write the figures (Fig. 4 with control points, Fig. 5 with a stack) as PNG files into ``folder``; returns
    their paths.

    ``stop`` is polled before each figure; when it returns True, ``KeyboardInterrupt`` is raised
    there (``sns-pin simulate`` turns Ctrl-C into it, so that none lands inside matplotlib).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    figures = {
        "fig1_configurations.png": lambda: figure_configurations(trajectory, controller),
        "fig2_error_scale.png": lambda: figure_error_scale(trajectory),
        "fig3_joints.png": lambda: figure_joints(trajectory),
    }
    if len(trajectory.cartesian_rows):
        figures["fig4_control_points.png"] = lambda: figure_control_points(trajectory)
    if len(trajectory.level_names) > 1:
        figures["fig5_levels.png"] = lambda: figure_levels(trajectory)
    paths = []
    for name, figure in figures.items():
        if stop is not None and stop():
            raise KeyboardInterrupt
        path = folder / name
        figure().savefig(path, dpi=120)
        paths.append(path)
    return paths
