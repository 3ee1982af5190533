r"""The whole control step against pink's differential IK on the Franka Panda, interleaved in one process.

    python benchmarks/vs_pink.py                  # every step of the replay, 3 rounds
    python benchmarks/vs_pink.py --quick          # every 10th step, one round (CI)
    python benchmarks/vs_pink.py --json run.json  # also save the figures

The Panda scene of ``scenes.py`` (elbow, wrist and hand boxes) runs once in
closed loop with SNS; the configuration ``q`` and task velocity ``xdot`` (m/s)
of each step are then replayed to

* ``Controller.step(q, xdot)``: kinematics, Jacobians, bounds and SNS solve;
* pink at the same ``q``: ``Configuration.update(q)``, the TCP target, ``solve_ik``.

In each round the two take turns on each step in a shuffled order. Times are
per step in microseconds (median, p95, p99, max). Pink's barriers reuse their
Jacobian and value while ``q`` stays ``np.allclose`` to the last one (the final
hold), which saves it a little there.

The pink problem, for the control period ``T`` (s):

* a ``FrameTask`` on the TCP, position cost 1, orientation cost 0, gain 1,
  targeting ``p(q) + xdot T``: its cost is ``|J v - xdot|^2 T^2``;
* no ``PostureTask``: ``solve_ik``'s Tikhonov damping (1e-12) keeps the QP
  strictly convex and, as SNS's pseudo-inverse, picks the least-norm ``v``;
* a ``PositionBarrier`` per control point on its axes, its box shrunk by the
  point's margin, gain 1 and class-K function ``alpha(h) = min(h / T, v_max)``
  (m/s), so that ``J v >= -alpha(h)`` is the SNS point box of eqs. (5)-(7)
  (the points have no braking term). Outside the box pink demands the whole
  way back in one period where SNS allows standing still;
* pink's default limits: the URDF velocity limits (as SNS) and
  ``Delta q <= 0.5 (q_max - q)`` (SNS: 0.01 rad margin, 10 rad/s^2 braking);
* the QP solver with the lowest median step among daqp, quadprog and proxqp,
  timed interleaved on every 10th step before the run.

Pink's answers are checked on the first round: exceptions, non-finite ``v``,
joint velocity limits, and the distance to SNS's ``dq``, apart on the steps
where SNS scales the task (there a QP trades the task's direction).
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import time
from pathlib import Path

import numpy as np
import pink
import qpsolvers
from pink.barriers import PositionBarrier
from scenes import panda_controller, replay
from timing import figures, machine

from sns_pin import Controller

SOLVERS = ("daqp", "quadprog", "proxqp")
VELOCITY_TOLERANCE = 1e-6  # rad/s above a joint velocity limit that counts as breaking it


def saturated(T: float, v_max: float):
    """Class-K function ``h -> min(h / T, v_max)``: the SNS bound (m/s) at distance ``h`` (m) from a limit."""
    return lambda h: min(h / T, v_max)


def point_barriers(controller: Controller) -> list:
    """A pink ``PositionBarrier`` per control point of the controller, as SNS bounds it (see the module's text)."""
    model, limits, T = controller.model, controller.limits, controller.sampling_time
    barriers = []
    points = np.array(controller.rows.points)
    for point in controller.control_points:
        rows = np.flatnonzero(points == point.name)
        axes = [int(np.argmax(controller.rows.directions[r])) for r in rows]
        # One saturation per barrier: the point's velocity box must be the same on every side.
        (v_max,) = set(np.concatenate([-limits.velocity_min[rows], limits.velocity_max[rows]]))
        barrier = PositionBarrier(
            model.frames[point.frame_id].name,
            indices=axes,
            p_min=limits.position_min[rows] + limits.margin[rows],
            p_max=limits.position_max[rows] - limits.margin[rows],
            gain=1.0,
        )
        barrier.gain_function = saturated(T, float(v_max))
        barriers.append(barrier)
    return barriers


class PinkStep:
    """Pink's equivalent of ``Controller.step``, on its own data of the controller's model.

    Args:
        controller: The SNS controller whose task, control points and period are copied.
        solver: qpsolvers backend name.
    """

    def __init__(self, controller: Controller, solver: str) -> None:
        model = controller.model
        self.solver = solver
        self.T = controller.sampling_time
        self.frame = controller.config.task.frame
        self.configuration = pink.Configuration(model, model.createData(), controller.robot.q_reference)
        self.task = pink.FrameTask(self.frame, position_cost=1.0, orientation_cost=0.0)
        self.barriers = point_barriers(controller)

    def __call__(self, q: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """Joint velocity (nv,), rad/s, for task velocity ``xdot`` (3,), m/s, at ``q`` (nq,)."""
        self.configuration.update(q)
        target = self.configuration.get_transform_frame_to_world(self.frame)
        target.translation = target.translation + xdot * self.T
        self.task.set_target(target)
        return pink.solve_ik(self.configuration, [self.task], self.T, solver=self.solver, barriers=self.barriers)


def attempt(step: PinkStep, q, xdot) -> np.ndarray | Exception:
    """Pink's answer, or the exception it raised."""
    try:
        return step(q, xdot)
    except Exception as error:  # counted in the report, not hidden
        return error


def fastest_solver(controller: Controller, steps, rng) -> tuple[str, dict[str, dict]]:
    """The backend of the lowest median pink step over ``steps`` (interleaved); each one's median (us), exceptions."""
    backends = {s: PinkStep(controller, s) for s in SOLVERS if s in qpsolvers.available_solvers}
    times = {solver: [] for solver in backends}
    failures = dict.fromkeys(backends, 0)
    for q, xdot in steps:
        for solver in rng.permutation(list(backends)):
            start = time.perf_counter()
            answer = attempt(backends[solver], q, xdot)
            times[solver].append(time.perf_counter() - start)
            failures[solver] += isinstance(answer, Exception)
    trial = {
        solver: {"median": float(np.median(times[solver]) * 1e6), "exceptions": failures[solver]} for solver in backends
    }
    return min(trial, key=lambda solver: trial[solver]["median"]), trial


def run(controller: Controller, pink_step: PinkStep, steps, rounds: int, rng) -> dict:
    """Interleaved timings of both steps, and checks of pink's first-round answers against SNS."""
    methods = {"sns": controller.step, "pink": functools.partial(attempt, pink_step)}
    times = {name: [] for name in methods}
    v_max = controller.model.velocityLimit
    exceptions = collections.Counter()
    non_finite = over_limit = 0
    worst_excess = 0.0  # rad/s
    distance = {"unscaled": [], "scaled": []}  # max |dq_pink - dq_sns| per step, rad/s
    for round_index in range(rounds):
        for q, xdot in steps:
            answers = {}
            for name in rng.permutation(list(methods)):
                start = time.perf_counter()
                answers[name] = methods[name](q, xdot)
                times[name].append(time.perf_counter() - start)
            if round_index:
                continue
            sns, dq = answers["sns"], answers["pink"]
            if isinstance(dq, Exception):
                exceptions[type(dq).__name__] += 1
            elif not np.isfinite(dq).all():
                non_finite += 1
            else:
                excess = float(np.max(np.abs(dq) - v_max))
                over_limit += excess > VELOCITY_TOLERANCE
                worst_excess = max(worst_excess, excess)
                distance["scaled" if sns.scale < 1.0 else "unscaled"].append(float(np.abs(dq - sns.dq).max()))
    stats = {name: figures(values) for name, values in times.items()}
    stats["ratio_pink_over_sns"] = stats["pink"]["median"] / stats["sns"]["median"]
    stats["pink_checks"] = {
        "steps": len(steps),
        "exceptions": dict(exceptions),
        "non_finite": non_finite,
        "over_velocity_limit": int(over_limit),
        "worst_velocity_excess": worst_excess,
        "unscaled_steps": len(distance["unscaled"]),
        "max_distance_to_sns_unscaled": max(distance["unscaled"], default=0.0),
        "scaled_steps": len(distance["scaled"]),
        "max_distance_to_sns_scaled": max(distance["scaled"], default=0.0),
    }
    return stats


def print_report(stats: dict, solver: str, rounds: int) -> None:
    """The table of times (us) and the checks of pink's answers."""
    checks = stats["pink_checks"]
    print(
        f"\npanda: {checks['steps']} steps x {rounds} rounds, whole step;"
        f" median ratio pink/SNS = {stats['ratio_pink_over_sns']:.2f}"
    )
    print(f"  {'method':16} {'median':>9} {'p95':>9} {'p99':>9} {'max':>9}")
    for name, label in (("sns", "sns"), ("pink", f"pink ({solver})")):
        row = stats[name]
        print(f"  {label:16} {row['median']:9.1f} {row['p95']:9.1f} {row['p99']:9.1f} {row['max']:9.1f}")
    failures = ", ".join(f"{count} {name}" for name, count in checks["exceptions"].items()) or "0"
    print(
        f"pink's answers (first round): exceptions: {failures}; non-finite: {checks['non_finite']};"
        f" over a joint velocity limit by > {VELOCITY_TOLERANCE:g} rad/s: {checks['over_velocity_limit']}"
        f" (worst excess {checks['worst_velocity_excess']:.2g} rad/s)"
    )
    print(
        f"  max |dq_pink - dq_sns|: {checks['max_distance_to_sns_unscaled']:.2g} rad/s on the"
        f" {checks['unscaled_steps']} steps SNS does not scale, {checks['max_distance_to_sns_scaled']:.3g} rad/s"
        f" on the {checks['scaled_steps']} it scales"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description="SNS controller step against pink's solve_ik")
    parser.add_argument("--quick", action="store_true", help="every 10th step, one round (CI)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", help="save the figures to this file")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    rounds = 1 if args.quick else args.rounds
    print(f"machine: {machine()}; times in microseconds")
    controller = panda_controller()
    recorded = replay(controller)
    steps = recorded[::10] if args.quick else recorded
    solver, trial = fastest_solver(controller, recorded[::10], rng)
    print(
        f"pink {pink.__version__}, qpsolvers {qpsolvers.__version__}; median pink step on every 10th step: "
        + ", ".join(f"{name} {row['median']:.1f} ({row['exceptions']} exceptions)" for name, row in trial.items())
        + f" -> {solver}"
    )
    stats = run(controller, PinkStep(controller, solver), steps, rounds, rng)
    print_report(stats, solver, rounds)
    if args.json:
        report = {
            "machine": machine(),
            "pink": pink.__version__,
            "solver": solver,
            "solver_trial": trial,
            "rounds": rounds,
            "figures": stats,
        }
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
