"""The kernel keeps the candidate the loop's rule keeps (E9, E10), though it checks the candidates after the loop.

The rule, in pass order: a candidate replaces the kept one when its scale is more than ``TIE`` above and it
holds every row. The kernel checks the candidates only when the loop ends below scale 1, largest scale
first, and runs the rule in pass order only when another candidate that holds comes within ``TIE`` of
it. A test copy built with ``SNS_TEST_CANDIDATES_IN_ORDER=1`` always runs the rule in pass order; both
must give the same bits. With ``SNS_TEST_ALPHA_FACTOR=0.1`` (row velocities under-reported) many
candidates break the boxes (the solves that then keep a candidate mostly keep scale 0, so the probe test
below holds the function itself to the rule, on scales within TIE of each other).
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sns_pin.solver.numerics import TIE
from tests.kernel_copy import built, probe_built, solved
from tests.problems import FAMILIES, make_problem

#: best_candidate on candidates of one joint, checked against one joint row with the box [-1, 1]:
#: a candidate velocity of 0 holds, one of 10 does not.
PROBE = """
int64_t best_of(const double *scales, const double *dqs, int64_t count) {
    double A[1] = {1.0}, norm[1] = {1.0}, tol[1] = {0.0}, b_min[1] = {-1.0}, b_max[1] = {1.0};
    int64_t unit[1] = {0}, held[64];
    for (int64_t i = 0; i < count; i++)
        held[i] = -1;
    return best_candidate(A, 1, 1, unit, norm, tol, b_min, b_max, scales, dqs, held, count);
}
"""


@pytest.fixture(scope="module")
def best_of(tmp_path_factory):
    function = probe_built(tmp_path_factory.mktemp("probe"), "best_candidate", PROBE).best_of
    function.restype = ctypes.c_int64
    function.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double), ctypes.c_int64]
    return function


def rule_in_pass_order(scales: list[float], holds: list[bool]) -> int:
    """The loop's rule: a candidate replaces the kept one when more than TIE above it and holding."""
    kept = -1
    for i, (scale, held) in enumerate(zip(scales, holds, strict=True)):
        if (kept < 0 or scale > scales[kept] + TIE) and held:
            kept = i
    return kept


#: Scales near each other: steps of TIE / 4 around a few bases, exact repeats, and 0.
SCALES = st.builds(
    lambda base, steps: base + steps * TIE / 4, st.sampled_from([0.0, 0.25, 0.5, 1.0]), st.integers(0, 8)
)


@settings(max_examples=1000, deadline=None, derandomize=True)
@given(st.lists(st.tuples(SCALES, st.booleans()), min_size=1, max_size=12))
def test_best_candidate_keeps_what_the_rule_in_pass_order_keeps(best_of, candidates):
    scales, holds = [scale for scale, _ in candidates], [held for _, held in candidates]
    velocities = np.array([0.0 if held else 10.0 for held in holds])
    scales_array = np.array(scales)
    kept = best_of(
        scales_array.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
        velocities.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
        len(scales),
    )
    assert kept == rule_in_pass_order(scales, holds)


FIELDS = ("status", "iterations", "task_rank", "count", "scale", "max_violation", "task_residual")


@pytest.mark.parametrize(("factor", "least_scaled"), [(1.0, 100), (0.1, 5)])
def test_the_shortcut_keeps_the_candidate_of_the_rule_in_pass_order(tmp_path, factor, least_scaled):
    alpha = f"SNS_TEST_ALPHA_FACTOR={factor!r}"
    shortcut = built(tmp_path, alpha).sns_solve
    in_order = built(tmp_path, alpha, "SNS_TEST_CANDIDATES_IN_ORDER=1").sns_solve
    scaled = 0
    for family in FAMILIES:
        for seed in range(100):
            p = make_problem(seed, family)
            args = (p.J, p.xdot, p.A, p.b_min, p.b_max)
            (dq, active, report), (dq_rule, active_rule, rule) = solved(shortcut, *args), solved(in_order, *args)
            assert dq.tobytes() == dq_rule.tobytes(), (family, seed)
            assert active.tolist() == active_rule.tolist(), (family, seed)
            for field in FIELDS:
                first, second = getattr(report, field), getattr(rule, field)
                assert first == second or (np.isnan(first) and np.isnan(second)), (family, seed, field)
            scaled += 0.0 < report.scale < 1.0
    assert scaled >= least_scaled  # a candidate was kept (0 < scale < 1), not only scale 1 or the fallback 0
