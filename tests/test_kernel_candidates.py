"""The kernel keeps the candidate the loop's rule keeps (E9, E10), though it checks the candidates after the loop.

The rule, in pass order: a candidate replaces the kept one when its scale is more than ``TIE`` above and it
holds every row. The kernel checks the candidates only when the loop ends below scale 1, largest scale
first, and runs the rule in pass order only when another candidate that holds comes within ``TIE`` of
it. A test copy built with ``SNS_TEST_CANDIDATES_IN_ORDER=1`` always runs the rule in pass order; both
must give the same bits. With ``SNS_TEST_ALPHA_FACTOR=0.1`` (row velocities under-reported) many
candidates break the boxes, so that the largest is often refused and the next ones are checked.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.kernel_copy import built, solved
from tests.problems import FAMILIES, make_problem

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
