r"""One control step, phase by phase: where ``Controller.step``'s time goes, on the planar arm and the Panda.

    python benchmarks/profile_step.py            # every step of both replays, 3 rounds
    python benchmarks/profile_step.py --quick    # every 10th step, one round (CI)
    python benchmarks/profile_step.py --json run.json

Each scene runs its closed-loop scenario once with SNS; the ``(q, xdot)`` of
every step are then replayed. On each replayed step, in one interleaved run,
the phases of the step run one after the other, each timed alone:

* ``kinematics``: ``pin.computeJointJacobians`` (Pinocchio);
* ``jacobians``: ``pin.getFrameJacobian`` of every task and control-point frame (Pinocchio), which also
  places each frame in ``data.oMf``;
* ``assembly``: the plan's C assembly of ``J``, ``A`` and the row values, less ``bounds``; it reads the
  control points' positions through the controller's views of ``data.oMf`` (no call per frame);
* ``bounds``: equations (5)-(7) on the row values (the same C code, called alone);
* ``solve``: ``sns_pin.solve`` (the C kernel and its result);

and then the whole ``Controller.step(q, xdot)``, whose time beyond the sum
of the phases is ``glue`` (Python between the calls, argument checks). The
two (phases and whole step) alternate on every step in a shuffled order.
Times are medians over the steps, in microseconds, less the timer's own
cost. The target: everything beyond Pinocchio's calls (assembly, bounds,
solve, glue) costs less than those calls on the Panda step.

Then the two control levels on the Panda's table scenario (``robots/panda.yaml``
and ``robots/panda_acceleration.yaml``): the whole ``Controller.step`` of
each, step ``k`` of one run against step ``k`` of the other, alternating in
a shuffled order. The acceleration level adds a second-order Pinocchio pass
(the drifts) and the null-space damping; the target is at most 1.5x the
velocity level's median.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from scenes import ROOT, panda_controller, replay
from timing import machine

from sns_pin import Controller, solve
from sns_pin.constraints import assembly

PINOCCHIO = ("kinematics", "jacobians")
OURS = ("assembly", "bounds", "solve", "glue")
PHASES = PINOCCHIO + OURS


def clock_cost() -> float:
    """The cost of one pair of ``perf_counter_ns`` calls, ns (median of many)."""
    clock = time.perf_counter_ns
    samples = []
    for _ in range(20000):
        start = clock()
        samples.append(clock() - start)
    return float(np.median(samples))


def phases(controller: Controller, q: np.ndarray, xdot: np.ndarray, clock, cost: float) -> dict[str, float]:
    """The step of ``controller`` at ``q`` run phase by phase; each phase's time, ns."""
    model, data, plan = controller.model, controller._data, controller._plan
    T, limits = controller.sampling_time, controller._limits
    local_world = pin.LOCAL_WORLD_ALIGNED
    times = {}
    start = clock()
    pin.computeJointJacobians(model, data, q)
    times["kinematics"] = clock() - start
    start = clock()
    jacobians = [pin.getFrameJacobian(model, data, frame, local_world) for frame in plan.jacobian_frames]
    times["jacobians"] = clock() - start
    start = clock()
    J, A, values, b_min, b_max = plan.assemble(jacobians, controller._positions, q, T, limits)
    assembled = clock() - start
    start = clock()
    _assembly_bounds(values, limits, T)
    times["bounds"] = clock() - start
    times["assembly"] = assembled - times["bounds"]
    start = clock()
    solve(J, xdot, A, b_min, b_max, options=controller.options)
    times["solve"] = clock() - start
    return {name: value - cost for name, value in times.items()}


def _assembly_bounds(values, limits, T):
    if assembly._assembly is not None:
        return assembly._assembly.bounds(values, limits, T)
    return assembly.velocity_bounds(values, *limits[:4], T, *limits[4:])


def profile(controller: Controller, steps, rounds: int, rng, clock, cost: float) -> dict[str, list[float]]:
    samples = {name: [] for name in (*PHASES, "step")}
    for _ in range(rounds):
        for k in rng.permutation(len(steps)):
            q, xdot = steps[k]
            for turn in rng.permutation(2):
                if turn == 0:
                    parts = phases(controller, q, xdot, clock, cost)
                else:
                    start = clock()
                    controller.step(q, xdot)
                    whole = clock() - start - cost
            for name, value in parts.items():
                samples[name].append(value)
            samples["step"].append(whole)
            samples["glue"].append(whole - sum(parts.values()))
    return samples


def levels(rounds: int, step: int, rng, clock, cost: float) -> dict[str, float]:
    """Median whole-step times (us) of the Panda's table scenario at both control levels, paired by step."""
    runs = {}
    for level, name in (("velocity", "panda.yaml"), ("acceleration", "panda_acceleration.yaml")):
        controller = Controller.from_yaml(ROOT / "robots" / name)
        runs[level] = (controller, replay(controller)[::step])
    count = min(len(steps) for _, steps in runs.values())
    samples = {level: [] for level in runs}
    for _ in range(rounds):
        for k in rng.permutation(count):
            for level in rng.permutation(list(runs)):
                controller, steps = runs[level]
                start = clock()
                controller.step(*steps[k])
                samples[level].append(clock() - start - cost)
    medians = {level: float(np.median(values)) / 1e3 for level, values in samples.items()}
    ratio = medians["acceleration"] / medians["velocity"]
    print(f"\npanda, both levels: {count} paired steps x {rounds}; whole Controller.step, median us")
    print(f"  velocity {medians['velocity']:8.2f}   acceleration {medians['acceleration']:8.2f}   ratio {ratio:.2f}")
    return {**medians, "ratio": ratio}


def report(name: str, samples: dict[str, list[float]]) -> dict[str, float]:
    medians = {key: float(np.median(values)) / 1e3 for key, values in samples.items()}
    pinocchio = sum(medians[p] for p in PINOCCHIO)
    ours = sum(medians[p] for p in OURS)
    print(f"\n{name}: {len(samples['step'])} steps; median per phase, us")
    print(f"  {'phase':12s} {'median':>8s}")
    for phase in PHASES:
        print(f"  {phase:12s} {medians[phase]:8.2f}")
    print(f"  {'step':12s} {medians['step']:8.2f}   (Controller.step, whole)")
    print(f"  Pinocchio's calls {pinocchio:.2f} us; the rest {ours:.2f} us; rest / Pinocchio = {ours / pinocchio:.2f}")
    return {**medians, "pinocchio": pinocchio, "rest": ours}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="every 10th step, one round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=Path, help="also write the medians here")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    clock = time.perf_counter_ns
    cost = clock_cost()
    print(f"machine: {machine()}; timer cost {cost:.0f} ns (subtracted)")
    print(f"assembly in {'C' if assembly.C_ASSEMBLY else 'numpy'}")
    results = {}
    for name, controller in (
        ("planar6r", Controller.from_yaml(ROOT / "robots" / "planar_6r.yaml")),
        ("panda", panda_controller()),
    ):
        steps = replay(controller)[:: 10 if args.quick else 1]
        samples = profile(controller, steps, 1 if args.quick else args.rounds, rng, clock, cost)
        results[name] = report(name, samples)
    results["levels"] = levels(1 if args.quick else args.rounds, 10 if args.quick else 1, rng, clock, cost)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"machine": machine(), "scenes": results}, indent=2))


if __name__ == "__main__":
    main()
