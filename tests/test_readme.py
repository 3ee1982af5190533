"""The Python snippets of the README and the user guide run and print what their comments show; the
quick-start test command is CI's."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
PAGES = {"README.md": README, "docs/guide.md": (ROOT / "docs" / "guide.md").read_text()}
SNIPPETS = [
    (page, index, code)
    for page, text in PAGES.items()
    for index, code in enumerate(re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL))
]


@pytest.mark.parametrize("page", PAGES)
def test_page_has_snippets(page):
    assert sum(name == page for name, _, _ in SNIPPETS) >= 2


@pytest.mark.parametrize(("page", "index", "code"), SNIPPETS, ids=[f"{p}-{i}" for p, i, _ in SNIPPETS])
def test_snippet_runs(page, index, code, capsys):
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        exec(compile(code, f"{page} snippet {index}", "exec"), {})
    finally:
        os.chdir(cwd)
    printed = capsys.readouterr().out.splitlines()
    shown = re.findall(r"^print\(.*\)\s+# (.*)$", code, flags=re.MULTILINE)
    assert printed and len(printed) == len(shown), (printed, shown)  # each snippet prints what it shows
    for line, comment in zip(printed, shown, strict=True):  # a print's comment starts with what it prints
        assert " ".join(comment.split()).startswith(" ".join(line.split())), f"{page} snippet {index}: {line!r}"


def _anchors(markdown: str) -> set[str]:
    """GitHub's anchors of a page's headings: lower case, punctuation dropped, spaces as hyphens."""
    headings = re.findall(r"^#+ (.*)$", markdown, flags=re.MULTILINE)
    return {re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-") for heading in headings}


def test_links_between_the_pages_resolve():
    """Every relative link of the README and the guide names a file that exists, and a heading of it."""
    for page, text in PAGES.items():
        base = (ROOT / page).parent
        for target, anchor in re.findall(r"\]\(([^)#:]*)(?:#([^)]*))?\)", text):
            path = (base / target) if target else ROOT / page
            assert path.exists(), f"{page}: link to {target}"
            if anchor:
                assert anchor in _anchors(path.read_text()), f"{page}: no heading #{anchor} in {path.name}"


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


def test_the_yaml_format_block_is_a_config_the_reader_takes():
    """The README's YAML reference (a planar arm's frames beside a Panda's: parsed, not built), as written and
    with each commented top-level option switched on; its folders point at existing ones."""
    import yaml

    from sns_pin.config import parse_config
    from sns_pin.config.reader import Node

    block = re.search(r"## The YAML format.*?```yaml\n(.*?)```", README, flags=re.DOTALL).group(1)
    block = block.replace("package_dirs: [../meshes]", "package_dirs: [.]")
    options = [line for line in block.splitlines() if re.match(r"# (?!task:)[a-z_]+: ", line)]
    assert len(options) >= 2, options
    for text in [block] + [block.replace(line, line[2:]) for line in options]:
        config = parse_config(Node.from_data(yaml.safe_load(text), file=ROOT / "robots" / "readme.yaml"))
        assert [point.name for point in config.control_points] == ["cp2", "wrist"]
        assert config.simulation.hold == 0.5 and config.tasks[0].components == ("x", "y")
