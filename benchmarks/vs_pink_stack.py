r"""The stack of ``robots/panda_stack.yaml`` against pink with the same tasks weighted, on the Franka Panda.

    python benchmarks/vs_pink_stack.py                  # every step, 3 rounds of the timing
    python benchmarks/vs_pink_stack.py --quick          # every 10th step, one round (CI)
    python benchmarks/vs_pink_stack.py --json run.json

Pink has no priorities: its ``solve_ik`` minimises a weighted sum of the tasks' errors under its limits and
barriers. Here, as in the SNS stack, for the control period ``T`` (s):

* a ``FrameTask`` on the TCP, position cost 1 and orientation cost 1 (m and rad weighted alike), gain 1,
  targeting the pose one period ahead of the SNS levels' commands: ``p + T (xdot_d + K_p e_p)`` and
  ``exp(T K_o e_R) R`` (``K_p`` = 50 1/s, ``K_o`` = 20 1/s, the levels' gains; ``e_R = log3(R_d R^T)``);
* a ``PostureTask`` towards the reference posture, cost 1e-3, gain ``5 T`` (the posture level's 5 1/s);
* the SNS control points' boxes as ``PositionBarrier`` s (``vs_pink.point_barriers``), pink's default
  joint limits.

Two measures:

* **time**: the whole step (kinematics, bounds, solve) of both at the states of the SNS closed loop, taking
  turns in a shuffled order (medians, us);
* **what the weights leave**: both closed loops run the scenario, and the report gives the TCP position
  error (mm) of each over the window where the SNS orientation level gives way (the path goes beyond what a
  vertical gripper reaches), and the orientation error (deg) of each there and at the end.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pink
import pinocchio as pin
import qpsolvers
from timing import figures, machine
from vs_pink import SOLVERS, point_barriers

from sns_pin import Controller
from sns_pin.simulation.path import TaskPath
from sns_pin.simulation.run import simulate

ROOT = Path(__file__).resolve().parent.parent
POSTURE_COST = 1e-3


class PinkStack:
    """Pink's weighted version of the stack: ``(q, position command, angular command) -> v`` (nv,), rad/s."""

    def __init__(self, controller: Controller, solver: str) -> None:
        model = controller.model
        self.solver, self.T = solver, controller.sampling_time
        self.frame = controller.config.task.frame
        self.configuration = pink.Configuration(model, model.createData(), controller.robot.q_reference)
        self.pose = pink.FrameTask(self.frame, position_cost=1.0, orientation_cost=1.0)
        self.posture = pink.PostureTask(cost=POSTURE_COST, gain=5.0 * self.T)
        self.posture.set_target(controller.robot.q_reference)
        self.barriers = point_barriers(controller)

    def __call__(self, q, velocity, omega) -> np.ndarray:
        self.configuration.update(q)
        target = self.configuration.get_transform_frame_to_world(self.frame)
        target.translation = target.translation + velocity * self.T
        target.rotation = pin.exp3(omega * self.T) @ target.rotation
        self.pose.set_target(target)
        return pink.solve_ik(
            self.configuration, [self.pose, self.posture], self.T, solver=self.solver, barriers=self.barriers
        )


def sns_run(controller: Controller):
    """The SNS closed loop, and each step's state and concatenated command (for the timing)."""
    steps, solve = [], controller.solve

    def record(problem, command):
        steps.append((problem.q, np.array(command)))
        return solve(problem, command)

    controller.solve = record
    trajectory = simulate(controller, progress=False)
    del controller.solve
    return trajectory, steps


def pink_run(controller: Controller, stack: PinkStack, duration_steps: int):
    """Pink's closed loop on the same path and gains: per step the TCP position error (m) and orientation
    error (rad), and the largest joint velocity over its limit (rad/s)."""
    config, model = controller.config, controller.model
    gains = (config.simulation.gain[0], config.tasks[1].gain[0])
    q = controller.robot.q_reference.copy()
    first = controller.problem(q)
    path = TaskPath.from_spec(config.simulation, first.task_position, first.task_rotation)
    held = first.task_rotation.copy()
    position_error, orientation_error, excess = [], [], 0.0
    for k in range(duration_steps):
        problem = controller.problem(q)
        x_des, xdot_des = path.sample(k * controller.sampling_time)
        e_p = x_des - problem.task_position
        e_r = pin.log3(held @ problem.task_rotation.T)
        position_error.append(np.linalg.norm(e_p))
        orientation_error.append(np.linalg.norm(e_r))
        v = stack(q, xdot_des + gains[0] * e_p, gains[1] * e_r)
        excess = max(excess, float(np.max(np.abs(v) - model.velocityLimit)))
        q = pin.integrate(model, q, v * controller.sampling_time)
    return np.array(position_error), np.array(orientation_error), excess


def timing(controller: Controller, stack: PinkStack, steps, rounds: int, rng) -> dict:
    sizes = np.cumsum((0, *controller.task_sizes))
    times = {"sns": [], "pink": []}
    for _ in range(rounds):
        for q, command in steps:
            for name in rng.permutation(["sns", "pink"]):
                start = time.perf_counter()
                if name == "sns":
                    controller.step(q, command)
                else:  # the same commands: pink's pose one period ahead of them
                    stack(q, command[sizes[0] : sizes[1]], command[sizes[1] : sizes[2]])
                times[name].append(time.perf_counter() - start)
    stats = {name: figures(values) for name, values in times.items()}
    stats["ratio_pink_over_sns"] = stats["pink"]["median"] / stats["sns"]["median"]
    return stats


def main() -> None:
    parser = argparse.ArgumentParser(description="the SNS stack against pink's weighted tasks")
    parser.add_argument("--quick", action="store_true", help="every 10th step, one round (CI)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", help="save the figures to this file")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    controller = Controller.from_yaml(ROOT / "robots" / "panda_stack.yaml")
    solver = next(s for s in SOLVERS if s in qpsolvers.available_solvers)
    stack = PinkStack(controller, solver)
    trajectory, steps = sns_run(controller)
    timed = timing(controller, stack, steps[:: 10 if args.quick else 1], 1 if args.quick else args.rounds, rng)
    pink_position, pink_orientation, excess = pink_run(controller, stack, len(trajectory))
    window = trajectory.level_status[:, 1] != "ok"
    window &= trajectory.t >= 0.5
    sns_position, sns_orientation = trajectory.level_error[:, 0], trajectory.level_error[:, 1]
    report = {
        "machine": machine(),
        "pink": pink.__version__,
        "solver": solver,
        "timing": timed,
        "window_s": [float(trajectory.t[window].min()), float(trajectory.t[window].max())] if window.any() else [],
        "position_error_in_window_mm": {
            "sns": float(sns_position[window].max() * 1e3),
            "pink": float(pink_position[window].max() * 1e3),
        },
        "orientation_error_in_window_deg": {
            "sns": float(np.degrees(sns_orientation[window].max())),
            "pink": float(np.degrees(pink_orientation[window].max())),
        },
        "orientation_error_at_end_deg": {
            "sns": float(np.degrees(sns_orientation[-1])),
            "pink": float(np.degrees(pink_orientation[-1])),
        },
        "pink_worst_velocity_excess": excess,
    }
    print(f"machine: {machine()}; pink {pink.__version__} with {solver}; times in microseconds")
    for name in ("sns", "pink"):
        row = timed[name]
        print(f"  {name:5} step median {row['median']:8.1f}  p99 {row['p99']:8.1f}")
    print(f"  median ratio pink/SNS = {timed['ratio_pink_over_sns']:.2f}")
    low, high = report["window_s"] or (float("nan"), float("nan"))
    print(f"while the orientation is impossible ({low:.2f}-{high:.2f} s), largest errors:")
    for name in ("sns", "pink"):
        print(
            f"  {name:5} position {report['position_error_in_window_mm'][name]:8.3f} mm,"
            f" orientation {report['orientation_error_in_window_deg'][name]:6.2f} deg;"
            f" orientation at the end {report['orientation_error_at_end_deg'][name]:.4f} deg"
        )
    print(f"pink's largest joint velocity beyond its limit: {excess:.2g} rad/s")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
