"""The suite's two sizes: a contributor's run (the README's ``python -m pytest``) and CI's full run.

Without ``SNS_PIN_FULL=1`` the tests that compile copies of the C kernel (a
few seconds of gcc each) are skipped, and the property tests run 200
hypothesis examples instead of their full count; ``.ci/run`` sets the
variable, so CI runs everything at full size.
"""

from __future__ import annotations

import os

import pytest

#: Whether this run is the full one (CI's).
FULL = os.environ.get("SNS_PIN_FULL") == "1"

#: Test modules (or module::test prefixes) that compile kernel copies: CI only.
COMPILING = (
    "test_kernel_faults.py::test_a_loop_that_breaks_the_boxes_returns_zero_not_its_answer",
    "test_kernel_candidates.py",
    "test_kernel_downdate.py",
    "test_kernel_builds.py",
    "test_kernel_proof.py",
    "test_exact_algebra.py",
)


def pytest_collection_modifyitems(config, items):
    if FULL:
        return
    skip = pytest.mark.skip(reason="compiles kernel copies: runs with SNS_PIN_FULL=1 (CI)")
    for item in items:
        where = item.nodeid.split("tests/", 1)[-1]
        if where.startswith(COMPILING):
            item.add_marker(skip)
