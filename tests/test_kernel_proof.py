"""The kernel's proof of its own answer (``sns_solve(..., proof)``, ``prove`` in ``_kernel.c``).

``SNSOptions(optimal=True)`` asks the kernel for the multipliers that prove its greedy answer optimal,
from the factors of the pass that gave it; where it has them, the result is that answer. A test copy of
the kernel (``tests/kernel_copy.py``) is asked directly, since a result looks the same whichever way it was
proven (the active-set method, where the kernel has no proof, reaches the same answer). On every family:

- what the kernel proves passes ``sns_pin.certificate`` (to 1e-9) and, where the numpy specification
  (``exact._Exact._certified``, from an SVD) proves it too, has the specification's multipliers;
- the kernel proves nearly every answer the specification proves: a proof that never came would make the
  optimal mode slow, not wrong;
- both builds (portable, x86-64-v3) give the same bits.
"""

from __future__ import annotations

import numpy as np
import pytest

from sns_pin import certificate
from sns_pin.solver import exact
from sns_pin.solver.numerics import misses_direction
from sns_pin.solver.result import DEFAULT_OPTIONS, Multipliers, SNSResult, SNSStatus
from tests.kernel_copy import built, solved
from tests.problems import FAMILIES, USER_FAMILIES, make_problem

SEEDS = range(80)
#: The share of the specification's proofs the kernel must give too (they differ only where a rank or a
#: sign sits at its threshold).
AGREEMENT = 0.95


@pytest.fixture(scope="module")
def kernel(tmp_path_factory):
    return built(tmp_path_factory.mktemp("proof"))


def _result(dq, active, report, proof=None) -> SNSResult:
    """The kernel's answer as an SNSResult: its limiting row, or the proof's limiting rows and multipliers."""
    multipliers = None
    if proof is not None:
        multipliers = Multipliers.of(proof["y"], proof["v"], proof["t"], proof["lam"], proof["mu"])
    status = tuple(SNSStatus)[report.status]
    limiting = (report.limiting,) if status is SNSStatus.SCALED and report.limiting >= 0 else ()
    if proof is not None and status is SNSStatus.SCALED:
        limiting = tuple(int(h) for h in proof["limiting"])
    return SNSResult(
        dq, report.scale, status, tuple(int(h) for h in active), report.iterations, report.task_rank,
        report.max_violation, report.task_residual, limiting, multipliers,
    )  # fmt: skip


def _compared(kernel, family: str, joints: int | None = None) -> tuple[int, int, int]:
    """Asks the kernel for a proof on the family's problems and checks each (module docstring); returns how
    many the specification proves, how many of those the kernel proves too, and how many of them are SCALED."""
    wanted = given = scaled = 0
    for seed in SEEDS:
        p = make_problem(seed, family, joints)
        args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
        proof: dict = {}
        dq, active, report = solved(kernel.sns_solve, *args, proof=proof)
        greedy = _result(dq, active, report)
        if greedy.status not in (SNSStatus.OK, SNSStatus.SCALED) or misses_direction(
            p.J, p.xdot, dq, greedy.scale, greedy.task_residual
        ):
            assert not proof["certified"] or greedy.status in (SNSStatus.OK, SNSStatus.SCALED), (family, seed)
            continue
        expected = exact._Exact(*args, DEFAULT_OPTIONS)._certified(greedy)
        wanted += expected is not None
        if not proof["certified"]:
            continue
        given += expected is not None
        scaled += expected is not None and greedy.status is SNSStatus.SCALED
        proven = _result(dq, active, report, proof)
        check = certificate(proven, *args)
        assert check.holds(1e-9), (family, seed, check)
        if expected is not None:
            scale = np.abs(expected.multipliers.flat).max(initial=1.0)
            np.testing.assert_allclose(proven.multipliers.flat, expected.multipliers.flat, atol=1e-8 * scale)
            assert proven.limiting == expected.limiting, (family, seed)
    return wanted, given, scaled


@pytest.mark.parametrize("family", FAMILIES + USER_FAMILIES)
def test_the_kernel_proves_what_the_specification_proves(kernel, family):
    wanted, given, _ = _compared(kernel, family)
    assert given >= AGREEMENT * wanted, (family, given, wanted)


@pytest.mark.parametrize("joints", [8, 16])
def test_wider_arms_too_and_scaled_answers_are_compared(kernel, joints):
    """The product form of the kernel's basis (8 joints on), and SCALED proofs, whose scale multipliers
    the specification must give too."""
    compared = [_compared(kernel, family, joints) for family in ("plain", "tight", "task_aligned")]
    for wanted, given, _ in compared:
        assert given >= AGREEMENT * wanted, compared
    assert sum(scaled for _, _, scaled in compared) >= 20, compared


def test_both_builds_prove_with_the_same_bits(kernel):
    if not hasattr(kernel, "sns_solve_x86_64_v3"):
        pytest.skip("this compiler builds no x86-64-v3 kernel")
    from tests.test_kernel_builds import cpu_has_x86_64_v3

    if not cpu_has_x86_64_v3():
        pytest.skip("this CPU does not run x86-64-v3")
    for family in FAMILIES:
        for seed in range(20):
            p = make_problem(seed, family)
            args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
            portable, v3 = {}, {}
            solved(kernel.sns_solve_portable, *args, proof=portable)
            solved(kernel.sns_solve_x86_64_v3, *args, proof=v3)
            assert portable["certified"] == v3["certified"], (family, seed)
            if portable["certified"]:
                for name in ("y", "v", "lam", "mu", "limiting"):
                    assert portable[name].tobytes() == v3[name].tobytes(), (family, seed, name)
                assert portable["t"] == v3["t"]
