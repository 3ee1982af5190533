"""The ``sns-pin`` command line."""

from __future__ import annotations

import argparse
import sys

import numpy as np
from rich.console import Console
from rich.table import Table

from sns_pin.controller import Controller
from sns_pin.exceptions import SNSPinError


def _interval(low: float, high: float) -> str:
    if not np.isfinite(low) and not np.isfinite(high):
        return "-"
    return f"[{low:.4g}, {high:.4g}]"


def _acceleration(value: float) -> str:
    return f"{value:.4g}" if np.isfinite(value) else "-"


def check(path: str, console: Console) -> None:
    """Validate a configuration and print what it resolves to."""
    controller = Controller.from_yaml(path)
    robot, config, model = controller.robot, controller.config, controller.model
    source = config.robot.example_robot_data and f"example-robot-data '{config.robot.example_robot_data}'"
    console.print(f"[bold]{path}[/bold]: valid")
    console.print(f"robot      {robot.name} ({source or robot.urdf}), nq = {model.nq}, nv = {model.nv}")
    console.print(
        f"task       frame '{config.task.frame}', components {' '.join(config.task.components)}"
        f" (m = {len(config.task.components)})"
    )
    console.print(f"T          {controller.sampling_time:g} s")
    console.print(
        f"rows       {len(controller.row_names)} = {controller.joint_row_count} joint"
        f" + {len(controller.row_names) - controller.joint_row_count} Cartesian"
    )

    limits = controller.limits
    joints = Table(title="joint rows (rad, rad/s, rad/s^2; m for prismatic joints)")
    for column in ("row", "position", "velocity", "braking acc.", "margin"):
        joints.add_column(column)
    for r, name in enumerate(controller.joint_rows.names):
        joints.add_row(
            name,
            _interval(limits.position_min[r], limits.position_max[r]),
            _interval(limits.velocity_min[r], limits.velocity_max[r]),
            _acceleration(limits.acceleration[r]),
            f"{limits.margin[r]:g}",
        )
    console.print(joints)

    if controller.control_points:
        points = Table(title="control points (world axes; m, m/s, m/s^2)")
        for column in ("row", "frame", "position", "velocity", "braking acc.", "margin"):
            points.add_column(column)
        r = controller.joint_row_count
        for point in controller.control_points:
            spec = point.spec
            frame = spec.frame or f"{spec.parent} + xyz {list(spec.xyz)} rpy {list(spec.rpy)}"
            for row_name in point.row_names:
                points.add_row(
                    row_name,
                    frame,
                    _interval(limits.position_min[r], limits.position_max[r]),
                    _interval(limits.velocity_min[r], limits.velocity_max[r]),
                    _acceleration(limits.acceleration[r]),
                    f"{limits.margin[r]:g}",
                )
                r += 1
        console.print(points)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sns-pin", description="SNS motion control with generalised constraints.")
    commands = parser.add_subparsers(dest="command", required=True)
    check_parser = commands.add_parser("check", help="validate a YAML configuration and print it resolved")
    check_parser.add_argument("config", help="path of the YAML configuration")
    args = parser.parse_args(argv)
    console = Console(width=160)
    try:
        check(args.config, console)
    except SNSPinError as error:
        Console(stderr=True, width=160).print(f"[red]error:[/red] {error}", markup=True, highlight=False)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
