"""The ``sns-pin`` command line."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from sns_pin.constraints.assembly import C_ASSEMBLY
from sns_pin.controller import Controller
from sns_pin.exceptions import SNSPinError
from sns_pin.solver import SNSStatus, sns
from sns_pin.solver.numerics import max_violation

#: More joint reversals at speed than this per second of a run get a warning (Trajectory.reversals).
REVERSALS = 10.0


def _interval(low: float, high: float) -> str:
    if not np.isfinite(low) and not np.isfinite(high):
        return "-"
    return f"[{low:.4g}, {high:.4g}]"


def check(path: str, console: Console) -> None:
    """Validate a configuration, run what ``simulate`` checks first, and print what it resolves to."""
    from sns_pin.simulation.preflight import preflight

    controller = Controller.from_yaml(path)
    findings = preflight(controller, meshes=True)
    robot, config, model = controller.robot, controller.config, controller.model
    source = config.robot.example_robot_data and f"example-robot-data '{config.robot.example_robot_data}'"
    console.print(f"[bold]{path}[/bold]: valid" + (f", {len(findings)} warning(s)" if findings else ""))
    console.print(f"robot      {robot.name} ({source or robot.urdf}), nq = {model.nq}, nv = {model.nv}")
    stack = "highest priority first: a level moves the arm only in what the levels above leave free"
    for level, (task, size) in enumerate(zip(config.tasks, controller.task_sizes, strict=True), start=1):
        gain = f", gain {' '.join(f'{g:g}' for g in task.gain)}" if task.gain else ""
        if task.is_posture:
            target = "the reference posture" if task.posture is None else "its q"
            joints = " ".join(task.components) if task.components else "every joint"
            what = f"posture towards {target}, {joints}"
        else:
            what = f"frame '{task.frame}', components {' '.join(task.components)}"
        console.print(f"task {level}     {what} (m = {size}{gain})")
    if controller.stacked:
        console.print(f"           {stack}")
    console.print(f"T          {controller.sampling_time:g} s")
    if controller.level == "acceleration":
        console.print(
            f"level      acceleration: ddq with J ddq = s (xddot - Jdot dq); null-space damping"
            f" {controller.null_space_damping:g} 1/s"
        )
    if config.simulation.q0 is not None:
        where = config.simulation.where
        line = f", line {where.line}" if where and where.line else ""
        console.print(f"start      simulation.q0 ({config.file or 'the config'}{line})")
    else:
        console.print(f"start      the reference posture: {robot.q_reference_source}")
    if not C_ASSEMBLY:
        console.print("assembly   [yellow]numpy[/yellow] (the C assembly was not built at install; same answers)")
    if sns.C_KERNEL:
        console.print(f"solver     SNS kernel in C ({sns.KERNEL_BUILD} build)")
    else:
        console.print(
            "solver     [yellow]numpy reference[/yellow] (the C kernel was not built at install: no C compiler"
            " or Python headers; same answers, much slower)"
        )
    counts = " + ".join(f"{len(block)} {block.kind.replace('_', '-')}" for block in controller.blocks)
    console.print(f"rows       {len(controller.rows)} = {counts}")

    limits = controller.limits
    for block, rows in controller.block_rows():
        cartesian = block.rows.cartesian.any()
        table = Table(title=block.title)
        columns = ("row", "frame", "direction (world)") if cartesian else ("row",)
        acceleration = "acceleration" if controller.level == "acceleration" else "braking acc."
        for column in (*columns, "position", "velocity", acceleration, "margin"):
            table.add_column(column)
        for i, r in enumerate(rows):
            where = (block.rows.frames[i], _direction(block.rows.directions[i])) if cartesian else ()
            table.add_row(
                block.rows.names[i],
                *where,
                _interval(limits.position_min[r], limits.position_max[r]),
                _interval(limits.velocity_min[r], limits.velocity_max[r]),
                _interval(limits.acceleration_min[r], limits.acceleration_max[r]),
                f"{limits.margin[r]:g}",
            )
        console.print(table)
    for finding in findings:
        console.print(f"[yellow]warning:[/yellow] {finding}", highlight=False)


def _direction(n: np.ndarray) -> str:
    """An axis by its name, any other unit vector by its components."""
    for k, axis in enumerate("xyz"):
        if n[k] == 1.0 and np.count_nonzero(n) == 1:
            return axis
    return "[" + ", ".join(f"{v:.4g}" for v in n) + "]"


class _Interrupts:
    """A SIGINT handler that counts Ctrl-Cs instead of raising them where they land."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, signum, frame) -> None:
        self.count += 1


def simulate_command(path: str, out: str, console: Console, animation: bool = True) -> int:
    """Run the configured scenario; write the log, the figures and the animation into ``out``.

    Ctrl-C ends the loop at the next step, and the log of the steps done is
    written whole (a Ctrl-C while it is written waits for it); a Ctrl-C while
    the figures or the animation are written stops them. Returns the exit
    code: 0, or 130 after a Ctrl-C.
    """
    from sns_pin.simulation import simulate
    from sns_pin.simulation.figures import save_figures
    from sns_pin.simulation.preflight import preflight

    controller = Controller.from_yaml(path)
    for finding in preflight(controller, meshes=animation):  # a ConfigError stops here, before the first step
        console.print(f"[yellow]warning:[/yellow] {finding}", highlight=False)
    folder = Path(out)
    interrupts = _Interrupts()
    previous = signal.signal(signal.SIGINT, interrupts)
    stop = lambda: interrupts.count > 0  # noqa: E731 - polled between steps, figures and frames
    try:
        trajectory = simulate(controller, stop=stop)
        log = trajectory.save(folder / "trajectory.npz") if len(trajectory) else None
        if log is None:
            console.print("interrupted (Ctrl-C) before the first step: nothing written")
            return 130
        if interrupts.count:
            console.print(f"interrupted (Ctrl-C) after {len(trajectory)} steps; their log: {log}")
            return 130
        figures = save_figures(trajectory, controller, folder / "figures", stop)
        html = None
        if animation:
            from sns_pin.viewer import export_html

            html = export_html(controller, trajectory, folder / "animation.html", stop=stop)
        if interrupts.count:
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        console.print(f"interrupted (Ctrl-C) while writing the figures and the animation; the whole log: {log}")
        return 130
    finally:
        signal.signal(signal.SIGINT, previous)
    error = np.linalg.norm(trajectory.x_des - trajectory.x, axis=1)
    console.print(f"ran {len(trajectory)} steps ({trajectory.t[-1]:.3f} s at T = {trajectory.sampling_time:g} s)")
    console.print(
        f"  task error: {error[0] * 1e3:.2f} mm at start, max {error[trajectory.t > 0.1].max(initial=0) * 1e3:.3f} mm"
        f" after 0.1 s; scale < 1 on {np.count_nonzero(trajectory.scale < 1)} steps"
    )
    if trajectory.angular_components:
        angle = np.degrees(np.linalg.norm(trajectory.orientation_error, axis=1))
        console.print(
            f"  orientation error: {angle[0]:.3f} deg at start, max {angle[trajectory.t > 0.1].max(initial=0):.3f} deg"
            f" after 0.1 s, {angle[-1]:.4f} deg at the end"
        )
    counts = {status.value: int(np.count_nonzero(trajectory.status == status.value)) for status in SNSStatus}
    console.print("  steps by status: " + ", ".join(f"{name} {count}" for name, count in counts.items() if count))
    for level in range(1, len(trajectory.level_names)):
        statuses = trajectory.level_status[:, level]
        met = np.isin(statuses, ("ok", "scaled"))
        console.print(
            f"  level {level + 1} ({trajectory.level_names[level]}): exact (ok) on"
            f" {np.count_nonzero(statuses == 'ok')} steps, met on {np.count_nonzero(met)};"
            f" error {trajectory.level_error[-1, level]:.2e} at the end,"
            f" max {trajectory.level_error[:, level].max():.2e} (m or rad)"
        )
    excess, (position_error, velocity_error) = trajectory.excess(), trajectory.prediction_errors()
    for rows, what in ((trajectory.joint_rows, "joint"), (trajectory.cartesian_rows, "Cartesian")):
        if rows.size:
            largest = ", ".join(f"{kind} {max(float(e[rows].max()), 0.0):.2e}" for kind, e in excess.items())
            console.print(f"  largest {what} violation: {largest}")
    if trajectory.cartesian_rows.size:
        rows = trajectory.cartesian_rows
        velocity = "" if velocity_error is None else f", {velocity_error[rows].max():.2e} m/s"
        checked = "" if velocity_error is None else "; a velocity held at its box is checked at the next state"
        console.print(
            f"  Cartesian prediction error in one period: {position_error[rows].max():.2e} m{velocity}"
            f" (a position bound can be passed by that much for a step{checked})"
        )
    if trajectory.control_level != "acceleration":
        largest = max_violation(trajectory.a_dot, trajectory.b_min, trajectory.b_max)
        console.print(f"  largest bound violation of A dq: {largest:.2e}")
    paced = trajectory.recovery < 1.0
    if paced.any():
        console.print(
            f"  recovery paced on {np.count_nonzero(paced)} steps: rows beyond their position limits moved back at"
            f" least at {trajectory.recovery.min():.1%} of their demand, the most the other limits allowed"
        )
    if counts["infeasible"]:
        console.print(
            f"  [yellow]warning:[/yellow] on {counts['infeasible']} steps the limits held no velocity at all"
            " (infeasible): each step took the one of least violation, and the violations above show how far"
            " the limits were passed"
        )
    reversals = trajectory.reversals(steps=trajectory.status != "infeasible")  # infeasible steps: warned above
    if reversals > REVERSALS * trajectory.t[-1]:
        console.print(
            f"  [yellow]warning:[/yellow] joints reversed at speed {reversals} times"
            f" ({reversals / trajectory.t[-1]:.0f} a second): near an algorithmic singularity the answer flips"
            " from step to step; singularity_damping (docs/guide.md) stops that"
        )
    if error[-1] > 1e-3:
        why = (
            "it was infeasible on some steps"
            if counts["infeasible"]
            else f"no scale kept its direction on {counts['relaxed']} steps"
            if counts["relaxed"]
            else f"it was scaled down on {np.count_nonzero(trajectory.scale < 1)} steps"
        )
        console.print(
            f"  [yellow]warning:[/yellow] the task ends {error[-1] * 1e3:.1f} mm from the path: the limits"
            f" did not let it through ({why})"
        )
    console.print(f"log        {log}")
    for figure in figures:
        console.print(f"figure     {figure}")
    if html is not None:
        console.print(f"animation  {html}  (open it in a browser; it plays offline)")
    console.print(f"live view  sns-pin view {folder}")
    return 0


def view_command(folder: str, host: str, port: int | None, console: Console) -> None:
    """Serve the animation of ``folder/trajectory.npz`` until Ctrl-C."""
    from sns_pin.simulation import Trajectory
    from sns_pin.viewer import serve_trajectory

    trajectory = Trajectory.load(Path(folder) / "trajectory.npz")
    controller = Controller.from_yaml(trajectory.config)
    # SIGTERM ends the command as Ctrl-C does (the server also ends if this process is killed outright).
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        server = serve_trajectory(controller, trajectory, host=host, port=port)
        try:
            console.print(f"viewer at {server.web_url}  (Ctrl-C to stop)")
            server.process.wait()
        except KeyboardInterrupt:
            pass
        finally:
            server.close()
    finally:
        signal.signal(signal.SIGTERM, previous)


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sns-pin", description="SNS motion control with generalised constraints.")
    commands = parser.add_subparsers(dest="command", required=True)
    check_parser = commands.add_parser("check", help="validate a YAML configuration and print it resolved")
    check_parser.add_argument("config", help="path of the YAML configuration")
    sim_parser = commands.add_parser("simulate", help="run the configured scenario, write log, figures, animation")
    sim_parser.add_argument("config", help="path of the YAML configuration")
    sim_parser.add_argument("--out", required=True, help="output folder")
    sim_parser.add_argument("--no-animation", action="store_true", help="skip animation.html")
    view_parser = commands.add_parser("view", help="show a simulation folder in meshcat (browser)")
    view_parser.add_argument("folder", help="folder written by 'sns-pin simulate'")
    view_parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to listen on (default 127.0.0.1; 0.0.0.0 exposes it to the network)",
    )
    view_parser.add_argument("--port", type=int, default=None, help="HTTP port (default: first free from 7000)")
    args = parser.parse_args(argv)
    console = Console(width=160)
    try:
        if args.command == "check":
            check(args.config, console)
        elif args.command == "simulate":
            return simulate_command(args.config, args.out, console, animation=not args.no_animation)
        else:
            view_command(args.folder, args.host, args.port, console)
    except SNSPinError as error:
        Console(stderr=True, width=160).print(f"[red]error:[/red] {error}", markup=True, highlight=False)
        return 2
    except KeyboardInterrupt:
        Console(stderr=True, width=160).print(f"interrupted (Ctrl-C) during '{args.command}'", highlight=False)
        return 130
    return 0


def script() -> None:
    """The ``sns-pin`` command: :func:`main`, then exit with its code."""
    code = main()
    # The work is done or stopped: a Ctrl-C while the interpreter exits changes nothing. (Not in main(),
    # which a program may call: an ignored SIGINT would be inherited by the processes it starts.) A Ctrl-C
    # that lands between main()'s return and the handler's change raises here: the work is done all the same.
    while True:
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            break
        except KeyboardInterrupt:
            continue
    sys.exit(code)


if __name__ == "__main__":
    script()
