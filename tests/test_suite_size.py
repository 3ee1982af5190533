"""The contributor's run stays short: every test that compiles a kernel copy is one CI alone runs."""

from __future__ import annotations

import re
from pathlib import Path

from tests.conftest import COMPILING

TESTS = Path(__file__).resolve().parent


def test_every_module_that_compiles_a_kernel_copy_is_listed_for_ci_only():
    compiling = {
        path.name
        for path in TESTS.glob("test_*.py")
        if path.name != Path(__file__).name
        if re.search(r"kernel_copy import .*\bbuilt\b|kernel_copy\.built|probe_built", path.read_text())
    }
    listed = {entry.split("::")[0] for entry in COMPILING}
    assert compiling, "no test compiles a kernel copy: the pattern is stale"
    assert compiling <= listed, sorted(compiling - listed)
