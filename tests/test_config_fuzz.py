"""Broken and hostile configuration files: 1,200 mutations of the shipped ones, each refused clearly.

Every mutated file either loads (and builds a controller) or raises an
:class:`~sns_pin.SNSPinError` naming the file; none raises anything else, and
none runs away (an alias bomb, a 5000-digit integer, deep nesting): each takes
milliseconds, and ``RUNAWAY`` is far above that, so that a loaded machine does
not fail the test (how fast loading is, is not this test's business).
"""

from __future__ import annotations

import random
import shutil
import time
from pathlib import Path

import pytest

from sns_pin import Controller, SNSPinError, load_config
from sns_pin.exceptions import ConfigError

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
SOURCES = ("planar_6r.yaml", "panda.yaml", "panda_wall.yaml")
MUTATIONS = 1200
RUNAWAY = 10.0  # s: a load or refusal this long has run away (they take milliseconds)

HOSTILE_VALUES = (
    "1e400",
    "-1e400",
    "1" * 500,  # an integer beyond any float (and beyond Python's 4300-digit int() only at 4301)
    "9" * 5000,
    ".nan",
    ".inf",
    "null",
    "true",
    "[]",
    "{}",
    "[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13]",
    "'text'",
    "!!python/object/apply:os.system ['true']",
    "!custom 3",
    "!!binary aGVsbG8=",
    "!!timestamp 2001-12-14",
    "&anchor 1",
    "*undefined",
    "1:30",
    "0x1F",
    "1e-3",
    "[" * 300 + "]" * 300,
    "{a: " * 80 + "1" + "}" * 80,
    "[" + ", ".join(["0.5"] * 120_000) + "]",
    "x" * 20_000,
)

BOMB = """\
bomb_a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]
bomb_b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]
bomb_c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]
bomb_d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]
bomb_e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]
bomb_f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]
bomb_g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]
"""


def mutate(text: str, rng: random.Random) -> bytes:
    """One random mutation of a YAML text: lines deleted, duplicated, swapped, values replaced, bytes broken."""
    lines = text.splitlines(keepends=True)
    kind = rng.randrange(9)
    i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
    if kind == 0:
        del lines[i]
    elif kind == 1:
        lines.insert(i, lines[i])
    elif kind == 2:
        lines[i], lines[j] = lines[j], lines[i]
    elif kind in (3, 4):  # a value (after a colon, or a list item) replaced
        line = lines[i]
        cut = line.find(": ") if ": " in line else line.find("- ")
        if cut >= 0:
            lines[i] = line[: cut + 2] + rng.choice(HOSTILE_VALUES) + "\n"
    elif kind == 5:  # indentation broken
        lines[i] = " " * rng.randrange(1, 5) + lines[i]
    elif kind == 6:  # the alias bomb, or an unknown key
        lines.insert(i, BOMB if rng.random() < 0.3 else f"{rng.choice(['x', 'task', 'robot', 'gain'])}: 1\n")
    elif kind == 7:  # invalid UTF-8 in a line
        raw = lines[i].encode()
        k = rng.randrange(len(raw) + 1)
        return (
            b"".join(line.encode() for line in lines[:i])
            + raw[:k]
            + b"\xff\xfe"
            + raw[k:]
            + b"".join(line.encode() for line in lines[i + 1 :])
        )
    else:  # a number changed by orders of magnitude, or its sign
        for _ in range(10):
            words = lines[i].split()
            numbers = [w for w in words if w.strip(",[]{}").replace(".", "", 1).replace("-", "", 1).isdigit()]
            if numbers:
                word = rng.choice(numbers)
                lines[i] = lines[i].replace(
                    word, rng.choice(["-", ""]) + word.strip(",[]{}") + "e" + str(rng.randrange(-9, 400)), 1
                )
                break
            i = rng.randrange(len(lines))
    return "".join(lines).encode()


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    rng = random.Random(17)
    texts = {name: (ROBOTS / name).read_text() for name in SOURCES}
    folder = tmp_path_factory.mktemp("fuzz")
    shutil.copy(ROBOTS / "planar_6r.urdf", folder)  # the relative URDF path of planar_6r.yaml
    for name in SOURCES:  # the imports of a first load (example-robot-data, yourdfpy) are not a file's cost
        Controller(load_config(ROBOTS / name))
    results = []
    for k in range(MUTATIONS):
        source = SOURCES[k % len(SOURCES)]
        path = folder / f"fuzz_{k}.yaml"
        path.write_bytes(mutate(texts[source], rng))
        start = time.perf_counter()
        try:
            Controller(load_config(path))
            outcome = "ok"
        except SNSPinError as error:
            outcome = error
        except Exception as error:  # noqa: BLE001 - what this test exists to catch
            outcome = ("raw", f"{type(error).__name__}: {error}", path.read_bytes()[:300])
        results.append((source, outcome, time.perf_counter() - start, path.read_bytes()))
    return results


def test_no_mutation_gets_a_raw_traceback(outcomes):
    raw = [outcome for _, outcome, _, _ in outcomes if isinstance(outcome, tuple)]
    assert not raw, raw[:5]


def test_every_refusal_names_the_file(outcomes):
    errors = [outcome for _, outcome, _, _ in outcomes if isinstance(outcome, SNSPinError)]
    assert len(errors) > MUTATIONS // 3  # the mutations do break files
    located = [e for e in errors if isinstance(e, ConfigError) and e.file is not None and "fuzz_" in str(e)]
    unlocated = [str(e) for e in errors if e not in located]
    assert not unlocated, unlocated[:5]


def test_no_load_or_refusal_runs_away(outcomes):
    slow = [(round(seconds, 2), data[:200]) for _, _, seconds, data in outcomes if seconds > RUNAWAY]
    assert not slow, slow[:3]


PLANAR = (ROBOTS / "planar_6r.yaml").read_text()


@pytest.mark.parametrize(
    ("name", "data", "message"),
    [
        ("deep nesting", (PLANAR + "x: " + "[" * 5000 + "]" * 5000 + "\n").encode(), "nest"),
        ("invalid UTF-8", PLANAR.encode().replace(b"# T, s", b"# T, \xff s"), "byte 0xff is not UTF-8"),
        (
            "a 400-digit integer",
            PLANAR.replace("sampling_time: 0.001", "sampling_time: " + "1" * 400).encode(),
            "digits",
        ),
        (
            "a 5000-digit integer",
            PLANAR.replace("sampling_time: 0.001", "sampling_time: " + "1" * 5000).encode(),
            "digits",
        ),
        ("an alias bomb", (BOMB + PLANAR).encode(), "values once aliases are expanded"),
        ("a huge file", (PLANAR + "# padding\n" * 30_000).encode(), "larger than 256 KiB"),
        ("a python tag", PLANAR.replace("0.001", "!!python/object/apply:os.getcwd []").encode(), "invalid YAML"),
        (
            "an offset of 1e300 m",
            PLANAR.replace("{name: cp2, frame: joint2,", "{name: cp2, parent: joint2, offset: {xyz: [1e300, 0, 0]},"),
            "an offset within 100 m",
        ),
    ],
)
def test_a_hostile_file_is_refused_with_its_name_and_does_not_run_away(tmp_path, name, data, message):
    shutil.copy(ROBOTS / "planar_6r.urdf", tmp_path)
    path = tmp_path / "hostile.yaml"
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=message) as caught:
        Controller(load_config(path))
    assert time.perf_counter() - start < RUNAWAY, name
    assert str(caught.value.file) == str(path)
