"""Registry of benchmark problem sets: fixed lists of ``(J, xdot, A, b_min, b_max)``.

Each scene is generated once from a seed; ``quick`` gives a small version for CI.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sns_pin import Controller, load_config  # noqa: E402
from sns_pin.config.schema import Box, ControlPointSpec  # noqa: E402
from sns_pin.simulation import simulate  # noqa: E402
from tests.problems import Problem  # noqa: E402

SCENES: dict[str, Callable[[bool], list[Problem]]] = {}


def scene(name: str):
    def register(build):
        SCENES[name] = build
        return build

    return register


def _recorded(controller: Controller, name: str, quick: bool) -> list[Problem]:
    """The problems a closed-loop run of the controller's scenario solves, one per step."""
    problems = []
    solve = controller.solve

    def record(problem, xdot):
        problems.append(Problem(name, problem.J, np.array(xdot, dtype=float), problem.A, problem.b_min, problem.b_max))
        return solve(problem, xdot)

    controller.solve = record
    simulate(controller, progress=False)
    step = 10 if quick else 1
    return problems[::step]


def replay(controller: Controller) -> list[tuple[np.ndarray, ...]]:
    """The arguments of ``controller.step`` at every step of its closed-loop scenario: ``(q, xdot)`` (rad,
    m/s) at the velocity level, ``(q, dq, xddot)`` (rad, rad/s, m/s^2) at the acceleration level."""
    steps = []
    solve = controller.solve

    def record(problem, command):
        state = (problem.q.copy(),) if problem.dq is None else (problem.q.copy(), problem.dq.copy())
        steps.append((*state, np.array(command, dtype=float)))
        return solve(problem, command)

    controller.solve = record
    simulate(controller, progress=False)
    del controller.solve  # the class's method again
    return steps


@scene("planar6r")
def planar6r(quick: bool) -> list[Problem]:
    """The steps of the paper's experiment: 6 joints, 5 Cartesian rows."""
    return _recorded(Controller.from_yaml(ROOT / "robots" / "planar_6r.yaml"), "planar6r", quick)


def panda_controller() -> Controller:
    """The Panda's table scenario with elbow, wrist and hand boxes: 7 joints, 8 Cartesian rows."""
    config = load_config(ROOT / "robots" / "panda.yaml")
    hand = ControlPointSpec(
        name="hand",
        frame="panda_hand",
        parent=None,
        xyz=(0.0, 0.0, 0.0),
        rpy=(0.0, 0.0, 0.0),
        components=("x", "z"),
        position=Box((-0.6, 0.2), (0.8, 1.2)),
        velocity=Box((-1.0, -1.0), (1.0, 1.0)),
    )
    return Controller(dataclasses.replace(config, control_points=(*config.control_points, hand)))


@scene("panda")
def panda(quick: bool) -> list[Problem]:
    """The steps of :func:`panda_controller`'s closed-loop run."""
    return _recorded(panda_controller(), "panda", quick)


def random_problems(
    *, n: int, m: int, extra: int, count: int, seed: int, tight: float = 1.0, shifted: float = 0.0
) -> list[Problem]:
    """Joint rows plus ``extra`` random rows; boxes around the minimum-norm answer so that rows saturate.

    ``shifted``: the share of rows whose box is moved off 0 (by 10-50% of its width, to either side), as
    braking at the acceleration level or bounds changed online make them.
    """
    rng = np.random.default_rng(seed)
    problems = []
    for _ in range(count):
        J = rng.normal(size=(m, n))
        xdot = rng.normal(size=m)
        A = np.vstack([np.eye(n), rng.normal(size=(extra, n))])
        reference = np.abs(A @ np.linalg.pinv(J) @ xdot)
        size = tight * reference.max() * rng.uniform(0.3, 1.5, size=A.shape[0])
        b_min, b_max = -size * rng.uniform(0.5, 1.0, size=A.shape[0]), size
        for h in np.flatnonzero(rng.random(A.shape[0]) < shifted):
            width = b_max[h] - b_min[h]
            start = width * rng.uniform(0.1, 0.5)
            b_min[h], b_max[h] = (start, start + width) if rng.integers(2) else (-start - width, -start)
        problems.append(Problem(f"random_n{n}_m{m}_c{n + extra}", J, xdot, A, b_min, b_max))
    return problems


def _random(quick: bool, *, count: int, **kwargs) -> list[Problem]:
    return random_problems(count=max(count // 10, 5) if quick else count, **kwargs)


for _m in (3, 6):
    for _extra in (0, 8, 14):
        _name = f"random_n7_m{_m}_c{7 + _extra}"
        SCENES[_name] = partial(_random, n=7, m=_m, extra=_extra, count=500, seed=100 * _m + _extra)
SCENES["random_n30_m6_c70"] = partial(_random, n=30, m=6, extra=40, count=500, seed=30)
SCENES["near_limit_n7_m6_c15"] = partial(_random, n=7, m=6, extra=8, count=500, seed=7, tight=0.2)
SCENES["shifted_n7_m3_c15"] = partial(_random, n=7, m=3, extra=8, count=500, seed=15, shifted=0.2)
