"""Exceptions raised by sns_pin.

Every error the package raises on purpose derives from :class:`SNSPinError`, so
user code can catch them all with one ``except`` clause. The subclasses carry
the data needed to fix the problem (file, key path, line, valid names).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from pathlib import Path


class SNSPinError(Exception):
    """Base class of the errors raised by sns_pin."""


class InputError(SNSPinError, ValueError):
    """A numeric argument has the wrong shape or holds NaN/inf.

    Attributes:
        argument: Name of the offending argument (e.g. ``"xdot"``).
    """

    def __init__(self, argument: str, message: str) -> None:
        self.argument = argument
        super().__init__(f"{argument}: {message}")


def close_matches(name: str, candidates: Iterable[str], count: int = 5) -> list[str]:
    """Names among ``candidates`` that look like ``name``, best first."""
    return difflib.get_close_matches(name, list(candidates), n=count, cutoff=0.4)


class ConfigError(SNSPinError, ValueError):
    """A YAML configuration is invalid.

    The message reads ``FILE:LINE: KEY_PATH: PROBLEM (expected ...)``; ``PROBLEM (expected ...)`` alone for
    a name a program asked for, with neither file nor key (:class:`RowNotFound`).

    Attributes:
        file: Path of the configuration file, or ``None`` for in-memory data.
        key_path: Dotted/indexed path of the offending key, e.g.
            ``"control_points[2].position.min"``; empty for the whole file.
        line: 1-based line of the key in the file, or ``None`` when unknown.
        problem: What is wrong.
        expected: What was expected instead, or ``None``.
    """

    def __init__(
        self,
        problem: str,
        *,
        file: str | Path | None = None,
        key_path: str = "",
        line: int | None = None,
        expected: str | None = None,
    ) -> None:
        self.file = str(file) if file is not None else None
        self.key_path = key_path
        self.line = line
        self.problem = problem
        self.expected = expected
        where = self.file or "<config>"
        if line is not None:
            where += f":{line}"
        located = file is not None or key_path or line is not None
        text = f"{where}: {key_path or '<root>'}: {problem}" if located else problem
        if expected:
            text += f" (expected {expected})"
        super().__init__(text)


class NameNotFound(ConfigError):
    """A name in the configuration is not in the robot model.

    Attributes:
        name: The name that was asked for.
        close: The closest valid names, best first.
        names: All valid names.
    """

    kind = "name"
    within = "the robot model"

    def __init__(self, name: str, names: Iterable[str], **location) -> None:
        self.name = name
        self.names = list(names)
        self.close = close_matches(name, self.names)
        hint = ", ".join(self.close) if self.close else ", ".join(self.names[:10])
        super().__init__(
            f"no {self.kind} named {name!r} in {self.within}",
            expected=f"one of the {self.kind}s of {self.within}; closest: {hint}",
            **location,
        )


class FrameNotFound(NameNotFound):
    """A frame named in the configuration does not exist in the robot model."""

    kind = "frame"

    @property
    def frame(self) -> str:
        return self.name


class JointNotFound(NameNotFound):
    """A joint named in the configuration does not exist in the robot model."""

    kind = "joint"

    @property
    def joint(self) -> str:
        return self.name


class RowNotFound(NameNotFound):
    """A row, control point or block kind named in a program is not the controller's."""

    kind = "row"
    within = "the controller (rows, control points, block kinds)"


class LogError(SNSPinError, ValueError):
    """A simulation log (``trajectory.npz``) cannot be read.

    Attributes:
        path: The file.
    """

    def __init__(self, path, problem: str, expected: str) -> None:
        self.path = path
        super().__init__(f"{path}: {problem} (expected {expected})")


class ViewerError(SNSPinError, RuntimeError):
    """The viewer's server could not start (a port taken, say)."""
