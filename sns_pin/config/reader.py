"""Typed, located reading of YAML data: every value knows its key path and line.

A :class:`Node` wraps one value of a document loaded with ``yaml.safe_load``;
its accessors check the type and raise :class:`~sns_pin.exceptions.ConfigError`
naming the file, the key path, the line and what was expected.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path

import yaml

from sns_pin.exceptions import ConfigError, close_matches

# YAML 1.1 (PyYAML) reads 1e-3 as text; an engineer means a number.
_EXPONENT_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")


def _line_map(node: yaml.Node, path: tuple, lines: dict, file: Path) -> None:
    """Fill ``lines`` with the 1-based line of every key path under ``node``.

    Raises:
        ConfigError: A key appears twice in a mapping (PyYAML keeps the last
            silently), or a number is written in YAML 1.1's base 60 (``1:30``).
    """
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.ScalarNode) and node.tag.endswith((":int", ":float")) and ":" in node.value:
        raise ConfigError(
            f"{node.value!r} reads as a base-60 number in YAML 1.1",
            file=file,
            key_path=_key_path(path),
            line=lines[path],
            expected="a plain number (quote it if text)",
        )
    if isinstance(node, yaml.MappingNode):
        seen = set()
        for key, value in node.value:
            child = path + (key.value,)
            if key.value in seen:
                raise ConfigError(
                    f"the key {key.value!r} appears twice",
                    file=file,
                    key_path=_key_path(child),
                    line=key.start_mark.line + 1,
                    expected="each key once",
                )
            seen.add(key.value)
            _line_map(value, child, lines, file)
            lines[child] = key.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for index, value in enumerate(node.value):
            _line_map(value, path + (index,), lines, file)


#: A configuration file is refused beyond these: bytes, nesting depth, nodes once aliases are expanded,
#: characters of one scalar. A real robot's file is far below each; a hostile one is refused by the first it passes.
MAX_BYTES = 256 << 10
MAX_DEPTH = 64
MAX_NODES = 20_000
MAX_SCALAR = 10_000
#: libyaml's parser where PyYAML has it (its wheels do), else PyYAML's own: the same documents, faster.
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(path: str | Path) -> Node:
    """Read a YAML file (UTF-8, YAML 1.1 safe types) and return its root node.

    Raises:
        ConfigError: The file is missing, unreadable, larger than 256 KiB, not
            UTF-8, invalid YAML, empty, nested deeper than 64 levels, or more
            than 20,000 values once its aliases are expanded.
    """
    path = Path(path)
    try:
        with path.open("rb") as file:
            raw = file.read(MAX_BYTES + 1)
    except OSError as error:
        raise ConfigError(
            f"cannot read the file ({error.strerror})", file=path, expected="a readable YAML file"
        ) from None
    if len(raw) > MAX_BYTES:
        raise ConfigError("the file is larger than 256 KiB", file=path, expected="a configuration of at most 256 KiB")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        line = raw[: error.start].count(b"\n") + 1
        raise ConfigError(
            f"byte {raw[error.start]:#04x} is not UTF-8", file=path, line=line, expected="a UTF-8 text file"
        ) from None
    try:
        _check_size(text, path)
        loader = _LOADER(text)
        try:
            root = loader.get_single_node()
            data = None if root is None else loader.construct_document(root)
        finally:
            loader.dispose()
    except ConfigError:
        raise
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(error, "problem", None) or str(error)
        raise ConfigError(f"invalid YAML: {problem}", file=path, line=line, expected="valid YAML") from None
    except (ValueError, OverflowError, RecursionError) as error:  # PyYAML's int() of a huge literal, say
        raise ConfigError(f"invalid YAML value: {error}", file=path, expected="plain numbers and text") from None
    if data is None:
        raise ConfigError("the file is empty", file=path, line=1, expected="a mapping of configuration keys")
    lines: dict = {}
    _line_map(root, (), lines, path)
    return Node(data, (), path, lines)


def _check_size(text: str, path: Path) -> None:
    """Refuse, from PyYAML's event stream (iterative, nothing built), nesting and alias expansion beyond bounds."""
    depth, sizes, stack = 0, {}, [[0, None]]  # per open collection: [values in it so far, its anchor]

    def refuse(event, problem: str, expected: str):
        raise ConfigError(problem, file=path, line=event.start_mark.line + 1, expected=expected)

    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, yaml.AliasEvent):
            stack[-1][0] += sizes.get(event.anchor, 1)
        elif isinstance(event, yaml.ScalarEvent):
            if len(event.value) > MAX_SCALAR:
                refuse(event, f"a value of {len(event.value)} characters", f"values of at most {MAX_SCALAR}")
            stack[-1][0] += 1
            if event.anchor is not None:
                sizes[event.anchor] = 1
        elif isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                refuse(event, f"values nested {depth} levels deep", f"at most {MAX_DEPTH} levels")
            stack.append([1, event.anchor])
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
            size, anchor = stack.pop()
            if anchor is not None:
                sizes[anchor] = size
            stack[-1][0] += size
        if sum(frame[0] for frame in stack) > MAX_NODES:
            refuse(event, f"more than {MAX_NODES:,} values once aliases are expanded", "a configuration's few values")


class Node:
    """One value of a configuration document, with its location."""

    def __init__(self, value, path: tuple, file: Path | None, lines: dict) -> None:
        self.value = value
        self.path = path
        self.file = file
        self._lines = lines

    @classmethod
    def from_data(cls, data, file: Path | None = None) -> Node:
        """A root node for data that did not come from a file (no lines)."""
        return cls(data, (), file, {})

    @property
    def key_path(self) -> str:
        """The path in the notation of the messages: ``control_points[2].position.min``."""
        return _key_path(self.path)

    @property
    def line(self) -> int | None:
        return self._lines.get(self.path)

    @property
    def base_dir(self) -> Path:
        """Folder against which relative paths in the file are resolved."""
        return self.file.parent if self.file is not None else Path.cwd()

    def error(self, problem: str, expected: str | None = None) -> ConfigError:
        """A ConfigError located at this node."""
        return ConfigError(problem, file=self.file, key_path=self.key_path, line=self.line, expected=expected)

    def location(self) -> dict:
        """Keyword arguments that locate an error at this node."""
        return {"file": self.file, "key_path": self.key_path, "line": self.line}

    def _child(self, key) -> Node:
        return Node(self.value[key], self.path + (key,), self.file, self._lines)

    # --- containers -----------------------------------------------------
    def mapping(self, allowed: Sequence[str], required: Sequence[str] = ()) -> dict[str, Node]:
        """The node as a mapping whose keys are among ``allowed``."""
        if not isinstance(self.value, dict):
            raise self.error(f"got {_describe(self.value)}", expected=f"a mapping with keys {', '.join(allowed)}")
        for key in self.value:
            if key not in allowed:
                hint = close_matches(str(key), allowed, count=1)
                raise self._child(key).error(
                    f"unknown key {key!r}" + (f" (did you mean {hint[0]!r}?)" if hint else ""),
                    expected=f"one of {', '.join(allowed)}",
                )
        for key in required:
            if key not in self.value:
                raise self.error(f"missing key {key!r}", expected=f"a mapping with keys {', '.join(required)}")
        return {key: self._child(key) for key in self.value}

    def named_mapping(self, expected: str) -> dict[str, Node]:
        """The node as a mapping whose keys are names (of joints, say), not fixed keywords."""
        if not isinstance(self.value, dict):
            raise self.error(f"got {_describe(self.value)}", expected=expected)
        for key in self.value:
            if not isinstance(key, str):
                raise self.error(f"got the key {key!r}", expected=f"{expected}, keyed by names")
        return {key: self._child(key) for key in self.value}

    def sequence(self, expected: str) -> list[Node]:
        """The node as a list."""
        if not isinstance(self.value, list):
            raise self.error(f"got {_describe(self.value)}", expected=f"a list of {expected}")
        return [self._child(index) for index in range(len(self.value))]

    # --- scalars --------------------------------------------------------
    def number(self, *, positive: bool = False, nonnegative: bool = False, unit: str = "") -> float:
        """The node as a finite float (YAML ints accepted)."""
        expected = "a positive number" if positive else "a non-negative number" if nonnegative else "a number"
        expected += f" in {unit}" if unit else ""
        value = self.value
        if isinstance(value, str) and _EXPONENT_NUMBER.match(value):
            value = float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(f"got {_describe(value)}", expected=expected)
        if isinstance(value, int) and abs(value).bit_length() > 1000:  # beyond float's range
            raise self.error(
                f"got an integer of about {int(abs(value).bit_length() * 0.30103)} digits", expected=expected
            )
        value = float(value)
        if not math.isfinite(value):
            raise self.error(f"got {value}", expected=f"a finite {expected.removeprefix('a ')}")
        if (positive and value <= 0.0) or (nonnegative and value < 0.0):
            raise self.error(f"got {value:g}", expected=expected)
        return value

    def numbers(self, length: int, *, unit: str = "", what: str = "") -> tuple[float, ...]:
        """A number (repeated ``length`` times) or a list of exactly ``length`` numbers."""
        if isinstance(self.value, list):
            if len(self.value) != length:
                raise self.error(
                    f"got a list of {len(self.value)}",
                    expected=f"a number or a list of {length} numbers{f' ({what})' if what else ''}",
                )
            return tuple(self._child(i).number(unit=unit) for i in range(length))
        return (self.number(unit=unit),) * length

    def string(self, choices: Sequence[str] | None = None) -> str:
        """The node as a non-empty string, optionally among ``choices``."""
        if not isinstance(self.value, str) or not self.value:
            expected = f"one of {', '.join(choices)}" if choices else "a non-empty string"
            raise self.error(f"got {_describe(self.value)}", expected=expected)
        if choices is not None and self.value not in choices:
            raise self.error(f"got {self.value!r}", expected=f"one of {', '.join(choices)}")
        return self.value

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error(f"got {_describe(self.value)}", expected="true or false")
        return self.value

    def path_value(self, *, must_exist: bool = True, what: str = "file") -> Path:
        """The node as a path, resolved against the configuration file's folder."""
        path = Path(self.string()).expanduser()
        if not path.is_absolute():
            path = (self.base_dir / path).resolve()
        if must_exist and not path.exists():
            raise self.error(f"no such {what}: {path}", expected=f"the path of an existing {what}")
        return path


def _key_path(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _describe(value) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"the boolean {value}"
    if isinstance(value, str):
        return f"the text {value!r}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, int | float):
        return f"the number {value!r}"
    return f"{type(value).__name__} {value!r}"
