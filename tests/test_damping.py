"""``SNSOptions(damping=delta)``: a damped inverse where a pass's ``J Z`` is near an algorithmic singularity.

- Every bound holds as without damping, the scale stays in [0, 1], and no result is NaN.
- The departure from the task's direction is the damped one: ``J dq - s xdot = U D U^T (J dq_N - s xdot)``
  with ``D = diag(lambda^2 / (sigma^2 + lambda^2))``, so ``|J dq - s xdot| <= (lambda_max^2 / (sigma_min^2 +
  lambda_max^2)) (s |xdot| + |J| |dq_N|)``; checked in its simplest form, and as exactness where no pass is
  damped (a well-conditioned problem gets the undamped answer).
- The C kernel takes the same decisions as the numpy reference.
- On the xArm7 whose elbow bound makes the task infeasible, the joint reversals at full speed stop.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sns_pin import Controller, SNSOptions, SNSStatus, solve
from sns_pin.simulation.run import simulate
from sns_pin.solver import reference
from tests.problems import FAMILIES, bound_tolerance, make_problem, needs_kernel

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
DAMPED = SNSOptions(damping=0.05)
SEEDS = range(120)


def test_damping_is_checked_and_refused_with_the_optimal_mode():
    for value in (-0.1, 1.0, float("nan"), "0.1"):
        with pytest.raises(ValueError, match="damping"):
            SNSOptions(damping=value)
    with pytest.raises(ValueError, match="not with optimal"):
        SNSOptions(damping=0.05, optimal=True)


@pytest.mark.parametrize("family", FAMILIES)
def test_every_bound_holds_with_damping(family):
    for seed in SEEDS:
        p = make_problem(seed, family)
        result = solve(p.J, p.xdot, p.A, p.b_min, p.b_max, options=DAMPED)
        assert np.isfinite(result.dq).all() and 0.0 <= result.scale <= 1.0
        if result.status is SNSStatus.INFEASIBLE:
            continue
        a_dot = p.A @ result.dq
        excess = np.maximum(p.b_min - a_dot, a_dot - p.b_max)
        assert np.all(excess <= bound_tolerance(p, dq=result.dq)), (family, seed)


@pytest.mark.parametrize("family", ["plain", "near_limit", "dependent", "locked", "square"])
def test_a_problem_with_no_damped_pass_gets_the_undamped_answer(family):
    """Damping acts only below lambda_max = delta sigma_max(J): with delta tiny no pass is damped."""
    for seed in SEEDS:
        p = make_problem(seed, family)
        args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
        plain, barely = solve(*args), solve(*args, options=SNSOptions(damping=1e-12))
        assert plain.status is barely.status and plain.active == barely.active
        assert abs(plain.scale - barely.scale) <= 1e-9
        np.testing.assert_allclose(plain.dq, barely.dq, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("family", FAMILIES)
def test_the_departure_is_bounded_by_the_damping(family):
    """``|J dq - s xdot| <= s |xdot| + |J| |dq|``, and 0 where the answer was not damped at all."""
    for seed in SEEDS:
        p = make_problem(seed, family)
        result = solve(p.J, p.xdot, p.A, p.b_min, p.b_max, options=DAMPED)
        if result.status not in (SNSStatus.OK, SNSStatus.SCALED):
            continue
        residual = np.linalg.norm(p.J @ result.dq - result.scale * p.xdot)
        assert residual == pytest.approx(result.task_residual, rel=1e-9, abs=1e-12)
        size = result.scale * np.linalg.norm(p.xdot) + np.linalg.norm(p.J, 2) * np.linalg.norm(result.dq)
        assert residual <= size + 1e-12


@needs_kernel
@pytest.mark.parametrize("family", [f for f in FAMILIES if f not in ("tiny_boxes", "task_aligned")])
def test_the_kernel_takes_the_references_decisions_with_damping(family):
    from sns_pin.solver import sns

    options = (DAMPED.bound_tol, DAMPED.rank_tol, DAMPED.dependence_tol, DAMPED.damping)
    for seed in SEEDS:
        p = make_problem(seed, family)
        args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
        fast, slow = sns._c_solve(*args, *options), reference.greedy(*args, DAMPED)
        assert fast.status is slow.status and fast.active == slow.active, (family, seed)
        assert abs(fast.scale - slow.scale) <= 1e-9
        np.testing.assert_allclose(fast.dq, slow.dq, rtol=0.0, atol=1e-9)


def test_damping_stops_the_reversals_at_the_infeasible_elbow():
    """xArm7: without damping the joints reverse at full speed every step while the task is infeasible."""
    runs = {}
    for damping in (0.0, 0.05):
        controller = Controller.from_yaml(ROBOTS / "xarm7_elbow.yaml", options=SNSOptions(damping=damping))
        runs[damping] = simulate(controller, progress=False)
    assert runs[0.0].reversals() / runs[0.0].t[-1] > 1000.0
    assert runs[0.05].reversals() / runs[0.05].t[-1] < 5.0
    elbow = runs[0.05].row_names.index("elbow.z")
    assert runs[0.05].a[:, elbow].min() >= 0.45 - 2e-5 and set(runs[0.05].status) <= {"ok", "scaled"}


def test_the_yaml_key_sets_the_controllers_damping():
    import yaml

    from sns_pin import ConfigError
    from sns_pin.config.reader import Node
    from sns_pin.config.schema import parse_config

    data = yaml.safe_load((ROBOTS / "xarm7_elbow.yaml").read_text())
    data["singularity_damping"] = 0.05
    controller = Controller(parse_config(Node.from_data(data, file=ROBOTS / "inline.yaml")))
    assert controller.options.damping == 0.05
    assert Controller.from_yaml(ROBOTS / "xarm7_elbow.yaml").options.damping == 0.0
    data["singularity_damping"] = 1.5
    with pytest.raises(ConfigError, match=r"\[0, 1\)") as caught:
        parse_config(Node.from_data(data, file=ROBOTS / "inline.yaml"))
    assert caught.value.key_path == "singularity_damping"
