"""The README's Python snippets run, and its quick-start test command is the one CI runs."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
SNIPPETS = re.findall(r"```python\n(.*?)```", README, flags=re.DOTALL)


def test_readme_has_snippets():
    assert len(SNIPPETS) >= 2


@pytest.mark.parametrize("index", range(len(SNIPPETS)))
def test_readme_snippet_runs(index, capsys):
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        exec(compile(SNIPPETS[index], f"README.md snippet {index}", "exec"), {})
    finally:
        os.chdir(cwd)
    assert capsys.readouterr().out  # each snippet prints what it shows


def test_quick_start_has_two_commands_and_ci_runs_the_test_one():
    quick_start = README.split("## Quick start")[1].split("##")[0]
    commands = [
        line
        for line in re.findall(r"```bash\n(.*?)```", quick_start, re.DOTALL)[0].splitlines()
        if line and not line.startswith("#")
    ]
    assert len(commands) == 2
    assert "sns-pin" in commands[0] and "pytest" in commands[1]
    assert commands[1] in (ROOT / ".ci" / "run").read_text()
