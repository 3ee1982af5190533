r"""A stack of tasks against the QP cascade a user would write, with daqp, quadprog and proxsuite.

    python benchmarks/vs_qp_stack.py                 # every set, 3 rounds, interleaved (cold calls)
    python benchmarks/vs_qp_stack.py --block 100     # the paired loop: 100 problems a turn of each method
    python benchmarks/vs_qp_stack.py --quick         # fewer problems, one round (CI)
    python benchmarks/vs_qp_stack.py --json run.json

The cascade solves one QP per level, highest first, each keeping what the levels above got as equalities:

.. math::

    \dot q_k = \arg\min_{\dot q} |J_k \dot q - \dot x_k|^2 + \epsilon |\dot q|^2 \quad \text{s.t.} \quad
    J_i \dot q = J_i \dot q_i \; (i < k), \quad b_{min} \le A \dot q \le b_{max}

(``epsilon`` as in ``qp_baselines.py``), timed from the same inputs as :func:`sns_pin.solve_stack`: the
matrices of each QP are built from ``(levels, A, b_min, b_max)`` inside the timed call. A QP answer leaves a
level's direction where the bounds bind; the report counts the stacks where the cascade's answer breaks the
direction of a level that the stack meets (``J_k dq`` more than 0.1 degrees off ``xdot_k``), and the worst angle.

Sets: ``panda_stack`` (the steps of ``robots/panda_stack.yaml``'s closed loop: position, orientation and
posture, 7 joints, 13 rows) and random ``n = 7`` stacks of 2, 3 and 4 levels (1-3 rows each) over the joints
and 8 random rows. With ``--block 1`` each problem runs every method in a shuffled order, per round; with
``--block N`` each method runs N problems in a row per turn (a control loop), the turns shuffled and each
method's turn next to one of the stack's (``timing.schedule``), its ratio against those stack calls. Times are
medians (us). ``solve`` is level 1 alone (``sns_pin.solve``): the stack's cost over one level's.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import daqp
import numpy as np
import proxsuite
import quadprog
from qp_baselines import EPS_ABS, cost, finite
from timing import figures, machine, schedule

import sns_pin
from sns_pin import Controller, SNSStatus, solve_stack

ROOT = Path(__file__).resolve().parent.parent
MET = (SNSStatus.OK, SNSStatus.SCALED)
#: A cascade's answer breaks a level's direction when ``J_k dq`` is this far (degrees) off ``xdot_k``'s.
BROKEN = 0.1


def _daqp_level(J, xdot, E, e, A, b_min, b_max):
    H, f = cost(J, xdot)
    rows = np.vstack([E, A])
    upper, lower = np.concatenate([e, b_max]), np.concatenate([e, b_min])
    sense = np.concatenate([np.full(len(e), 5, dtype=np.int32), np.zeros(len(b_min), dtype=np.int32)])
    x, _, exitflag, _ = daqp.solve(H, f, rows, upper, lower, sense)
    return x if exitflag >= 1 else None


def _quadprog_level(J, xdot, E, e, A, b_min, b_max):
    H, f = cost(J, xdot)
    C = np.vstack([E, A, -A]).T
    b = np.concatenate([e, finite(b_min, -1.0), -finite(b_max, 1.0)])
    try:
        return quadprog.solve_qp(H, -f, C, b, len(e))[0]
    except ValueError:
        return None


def _proxsuite_level(J, xdot, E, e, A, b_min, b_max):
    H, f = cost(J, xdot)
    equal = (E, e) if len(e) else (None, None)
    result = proxsuite.proxqp.dense.solve(H, f, *equal, A, finite(b_min, -1.0), finite(b_max, 1.0), eps_abs=EPS_ABS)
    return result.x if result.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED else None


def cascade(level_qp):
    """The cascade of ``level_qp``: ``(levels, A, b_min, b_max) -> dq``, or None when a QP fails."""

    def solve(levels, A, b_min, b_max):
        n = A.shape[1]
        E, e, dq = np.zeros((0, n)), np.zeros(0), None
        for J, xdot in levels:
            dq = level_qp(J, xdot, E, e, A, b_min, b_max)
            if dq is None:
                return None
            E, e = np.vstack([E, J]), np.concatenate([e, J @ dq])
        return dq

    return solve


METHODS = {
    "stack": lambda levels, A, b_min, b_max: solve_stack(levels, A, b_min, b_max).dq,
    "solve": lambda levels, A, b_min, b_max: sns_pin.solve(*levels[0], A, b_min, b_max).dq,
    "daqp cascade": cascade(_daqp_level),
    "quadprog cascade": cascade(_quadprog_level),
    "proxsuite cascade": cascade(_proxsuite_level),
}
CASCADES = [name for name in METHODS if name.endswith("cascade")]


def panda_stack(quick: bool) -> list:
    """The stack problems of ``robots/panda_stack.yaml``'s closed loop, one per step (every 10th with quick)."""
    from sns_pin.simulation.run import simulate

    controller = Controller.from_yaml(ROOT / "robots" / "panda_stack.yaml")
    problems, solve = [], controller.solve
    sizes = np.cumsum((0, *controller.task_sizes))

    def record(problem, command):
        levels = [(level.J, command[sizes[k] : sizes[k + 1]]) for k, level in enumerate(problem.tasks)]
        problems.append((levels, problem.A, problem.b_min, problem.b_max))
        return solve(problem, command)

    controller.solve = record
    simulate(controller, progress=False)
    return problems[:: 10 if quick else 2]


def random_stacks(levels: int, count: int, seed: int) -> list:
    """``n = 7`` joints and 8 random rows; ``levels`` levels of 1-3 rows, boxes around level 1's answer."""
    rng = np.random.default_rng(seed)
    problems = []
    for _ in range(count):
        n = 7
        stack = [(rng.normal(size=(m, n)), rng.normal(size=m)) for m in rng.integers(1, 4, size=levels)]
        A = np.vstack([np.eye(n), rng.normal(size=(8, n))])
        reference = np.abs(A @ np.linalg.pinv(stack[0][0]) @ stack[0][1])
        size = reference.max() * rng.uniform(0.3, 1.5, size=A.shape[0])
        problems.append((stack, A, -size * rng.uniform(0.5, 1.0, size=A.shape[0]), size))
    return problems


def direction_error(levels, dq, result) -> float:
    """The largest angle (degrees) between ``J_k dq`` and ``xdot_k`` over the levels the stack meets that ask
    something (``|xdot_k| > 1e-9``) and where the cascade reaches at least 1e-3 of it (a direction)."""
    worst = 0.0
    for (J, xdot), status in zip(levels, result.statuses, strict=True):
        reached = J @ dq
        norm = np.linalg.norm(reached) * np.linalg.norm(xdot)
        asked = np.linalg.norm(xdot)
        if status in MET and asked > 1e-9 and np.linalg.norm(reached) >= 1e-3 * asked and norm > 0.0:
            worst = max(worst, float(np.degrees(np.arccos(np.clip(reached @ xdot / norm, -1.0, 1.0)))))
    return worst


def run_set(problems, rounds: int, rng, block: int = 1) -> dict:
    """Times of every method on every problem, ``block`` problems per turn of a method (``timing.schedule``),
    and how the cascades' answers keep the levels' directions. With ``block`` > 1 a turn's first call (a cold
    one) is not counted, and each ratio is against the stack's calls timed next to that method's turn."""
    times = {name: [] for name in METHODS}
    paired = {name: ([], []) for name in METHODS if name != "stack"}  # (its times, the stack's next to them)
    others = list(paired)
    for _ in range(rounds):
        for first in range(0, len(problems), block):
            chunk = problems[first : first + block]
            turns, partners = schedule(list(METHODS), others, block, rng, own="stack")
            counted = []
            for name in turns:
                turn = []
                for problem in chunk:
                    start = time.perf_counter()
                    METHODS[name](*problem)
                    turn.append(time.perf_counter() - start)
                counted.append(turn[1:] if block > 1 else turn)
                times[name] += counted[-1]
            for index, partner in partners.items():
                paired[turns[index]][0].extend(counted[index])
                paired[turns[index]][1].extend(counted[partner])
    failures = dict.fromkeys(CASCADES, 0)
    broken, worst = dict.fromkeys(CASCADES, 0), dict.fromkeys(CASCADES, 0.0)
    for problem in problems:  # the answers, untimed
        result = solve_stack(*problem)
        for name in CASCADES:
            answer = METHODS[name](*problem)
            if answer is None:
                failures[name] += 1
            else:
                angle = direction_error(problem[0], answer, result)
                broken[name] += angle > BROKEN
                worst[name] = max(worst[name], angle)
    stats = {name: figures(values) for name, values in times.items()}
    fastest = min(CASCADES, key=lambda name: stats[name]["median"])

    def over_stack(name: str) -> float:  # the method's median over the stack's (next to it in the loop)
        stack = np.median(paired[name][1]) if block > 1 else np.median(times["stack"])
        return float(np.median(times[name]) / stack)

    return {
        "problems": len(problems),
        "block": block,
        "times": stats,
        "failures": failures,
        "direction_broken": broken,
        "worst_direction_deg": worst,
        "fastest_cascade": fastest,
        "cascade_over_stack": over_stack(fastest),
        "stack_over_solve": 1.0 / over_stack("solve"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer problems, one round (CI)")
    parser.add_argument("--rounds", type=int, default=None)
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    parser.add_argument(
        "--block", type=int, default=1, help="problems per turn of a method: 1 interleaved (cold), 100 the paired loop"
    )
    args = parser.parse_args()
    rounds = args.rounds or (1 if args.quick else 3)
    rng = np.random.default_rng(0)
    count = 40 if args.quick else 400
    sets = {"panda_stack": panda_stack(args.quick)}
    for levels in (2, 3, 4):
        sets[f"random_l{levels}_n7_c15"] = random_stacks(levels, count, seed=levels)
    print(machine())
    regime = "interleaved (cold)" if args.block == 1 else f"the paired loop, {args.block} problems a turn"
    print(f"{rounds} round(s), {regime}; medians in us (p99); ratio = fastest cascade / stack")
    report = {"machine": machine(), "rounds": rounds, "block": args.block, "sets": {}}
    header = f"{'set':<20} {'n':>5} {'stack':>14} {'solve':>12} " + " ".join(f"{name:>20}" for name in CASCADES)
    print(header + f" {'ratio':>7} {'stack/solve':>11}  direction broken (failed, worst)")
    for name, problems in sets.items():
        stats = run_set(problems, rounds, rng, args.block)
        report["sets"][name] = stats
        t = stats["times"]
        cells = " ".join(f"{t[c]['median']:>9.1f} ({t[c]['p99']:>7.1f})" for c in CASCADES)
        broken = ", ".join(
            f"{c.split()[0]} {stats['direction_broken'][c]}"
            f" ({stats['failures'][c]}, {stats['worst_direction_deg'][c]:.0f} deg)"
            for c in CASCADES
        )
        print(
            f"{name:<20} {stats['problems']:>5} {t['stack']['median']:>6.1f} ({t['stack']['p99']:>5.1f})"
            f" {t['solve']['median']:>5.1f} ({t['solve']['p99']:>4.1f}) {cells} {stats['cascade_over_stack']:>7.2f}"
            f" {stats['stack_over_solve']:>11.2f}  {broken}"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
