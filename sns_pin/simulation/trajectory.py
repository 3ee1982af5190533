"""The log of a closed-loop run, saved as ``trajectory.npz``."""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from sns_pin.exceptions import LogError

#: Arrays recorded at every step of a run.
RECORDED = (
    "t",
    "q",
    "dq",
    "ddq",
    "scale",
    "x",
    "x_des",
    "orientation_error",
    "rotation_des",
    "a",
    "a_dot",
    "a_ddot",
    "b_min",
    "b_max",
    "active",
    "limiting",
    "status",
    "iterations",
    "recovery",
    "position_min",
    "position_max",
    "velocity_min",
    "velocity_max",
    "acceleration_min",
    "acceleration_max",
    "row_directions",
    "level_scale",
    "level_error",
    "level_residual",
    "level_status",
    "level_target",
)


@dataclass(frozen=True)
class Trajectory:
    """What a simulation computed, step by step (N steps of period T).

    Sample ``k`` is taken at ``t[k] = k T``: ``q[k]`` is the configuration then. At the velocity level
    ``dq[k]`` is the velocity applied from ``t[k]`` to ``t[k + 1]``; at the acceleration level ``dq[k]`` is
    the joint velocity at ``t[k]`` and ``ddq[k]`` the acceleration applied until ``t[k + 1]``.

    Attributes:
        t: Time, (N,), s.
        q: Configuration, (N, nq), rad or m.
        dq: Joint velocity, (N, nv), rad/s or m/s: commanded (velocity level) or the state's (acceleration level).
        ddq: Commanded joint acceleration, (N, nv), rad/s^2 or m/s^2; (N, 0) at the velocity level.
        scale: Task scaling factor, (N,).
        x: Task position (linear components), (N, d), m.
        x_des: Desired task position, (N, d), m.
        orientation_error: ``log3(R_d R^T)`` of the angular task components, world axes, (N, a), rad.
        rotation_des: Desired orientation of the task frame, (N, 3, 3), world frame.
        a: Value of every constraint row (joint position, Cartesian ``n . p``), (N, c), rad or m.
        a_dot: ``A dq``, (N, c), rad/s or m/s.
        a_ddot: The rows' accelerations ``A ddq + J̇_r dq``, (N, c), rad/s^2 or m/s^2; (N, 0) at the velocity level.
        b_min, b_max: Bounds of ``A dq`` (velocity level, rad/s or m/s: the paced boxes, see ``recovery``) or of
            ``A ddq`` (acceleration level: the rows' acceleration boxes minus their drifts, rad/s^2 or m/s^2),
            (N, c).
        active: Whether each row is saturated, (N, c).
        limiting: Whether each row bounds the step's scale (``SNSResult.limiting``), (N, c).
        status: Solver status of each step, (N,) strings.
        iterations: SNS iterations of each step, (N,).
        recovery: The pace of the rows beyond their position limits at each step, (N,): the fraction of their
            demand they move back at, at least (``ControlProblem.recovery``); 1 where none is, and at the
            acceleration level.
        position_min, position_max: Position box of every row in force at each step, (N, c).
        velocity_min, velocity_max: Velocity box of every row in force at each step, (N, c).
        acceleration_min, acceleration_max: Acceleration box of every row in force at each step (the
            braking terms at the velocity level), (N, c); infinite where none.
        joint_names: Name of each velocity coordinate (nv,).
        row_names: Name of each row of ``A`` (c,).
        row_kinds: The kind of block of each row (``joint``, ``point``, ``half_space``...) (c,).
        row_points: The control point of each Cartesian row, ``""`` for joint rows (c,).
        row_cartesian: Whether each row is measured in the world (``n . p``), (c,).
        row_directions: World unit vector ``n`` of each Cartesian row at each step (its value is
            ``n . p``), zeros for joint rows, (N, c, 3).
        level_scale: Each task level's scale, (N, L) (level 1's is ``scale``).
        level_error: Each task level's tracking error, the norm of its error vector (m for position
            components, rad for orientation and revolute joints), (N, L).
        level_residual: Each level's ``|J_k dq - s_k xdot_k|`` (the command in its units), (N, L).
        level_status: Each level's solver status, (N, L) strings.
        level_target: Each frame level's desired pose, world frame, (N, L, 4, 4) (the frame's own position
            or orientation where the level has no such component; the identity for a posture level).
        level_names: What each level is: ``frame: x y z``, ``posture``..., (L,).
        task_components: Names of the columns of ``x`` (d,).
        angular_components: Names of the columns of ``orientation_error`` (a,).
        sampling_time: T, s.
        control_level: ``velocity`` or ``acceleration``.
        config: Path of the configuration file that was run.
        interrupted: True when the run was stopped (Ctrl-C) before its end.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    scale: np.ndarray
    x: np.ndarray
    x_des: np.ndarray
    orientation_error: np.ndarray
    rotation_des: np.ndarray
    a: np.ndarray
    a_dot: np.ndarray
    a_ddot: np.ndarray
    b_min: np.ndarray
    b_max: np.ndarray
    active: np.ndarray
    limiting: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    recovery: np.ndarray
    position_min: np.ndarray
    position_max: np.ndarray
    velocity_min: np.ndarray
    velocity_max: np.ndarray
    acceleration_min: np.ndarray
    acceleration_max: np.ndarray
    joint_names: tuple[str, ...]
    row_names: tuple[str, ...]
    row_kinds: tuple[str, ...]
    row_points: tuple[str, ...]
    row_cartesian: np.ndarray
    row_directions: np.ndarray
    level_scale: np.ndarray
    level_error: np.ndarray
    level_residual: np.ndarray
    level_status: np.ndarray
    level_target: np.ndarray
    level_names: tuple[str, ...]
    task_components: tuple[str, ...]
    angular_components: tuple[str, ...]
    sampling_time: float
    control_level: str
    config: str
    interrupted: bool = False

    def __len__(self) -> int:
        return len(self.t)

    @property
    def joint_rows(self) -> np.ndarray:
        """Indices of the rows that are not measured in the world (joint rows)."""
        return np.flatnonzero(~self.row_cartesian)

    @property
    def cartesian_rows(self) -> np.ndarray:
        """Indices of the Cartesian rows (those with a world direction)."""
        return np.flatnonzero(self.row_cartesian)

    def excess(self) -> dict[str, np.ndarray]:
        """The largest excess of every row over its box of each kind over the run, (c,) per kind (negative:
        inside by that much): ``position`` (``a``), ``velocity`` (``a_dot``) and, at the acceleration level,
        ``acceleration`` (``a_ddot``), in the rows' units."""

        def largest(value, low, high):
            return np.maximum(value - high, low - value).max(axis=0, initial=-np.inf)

        kinds = {
            "position": largest(self.a, self.position_min, self.position_max),
            "velocity": largest(self.a_dot, self.velocity_min, self.velocity_max),
        }
        if self.control_level == "acceleration":
            kinds["acceleration"] = largest(self.a_ddot, self.acceleration_min, self.acceleration_max)
        return kinds

    def reversals(self, speed: float = 0.1, steps: np.ndarray | None = None) -> int:
        """How many times a joint's velocity changed sign from one step to the next by more than ``speed``
        (rad/s or m/s): a joint reversing at speed within one period (thrashing). ``steps``: a mask (N,) of the
        steps to count, a reversal counting where both its steps are in it (default: all)."""
        dq = self.dq
        flips = (np.sign(dq[1:]) * np.sign(dq[:-1]) < 0) & (np.abs(np.diff(dq, axis=0)) > speed)
        if steps is not None:
            flips &= (steps[1:] & steps[:-1])[:, None]
        return int(np.count_nonzero(flips))

    def saturation_changes(self) -> int:
        """How many steps saturated other rows (``active``) than the step before."""
        return int(np.count_nonzero(np.any(self.active[1:] != self.active[:-1], axis=1)))

    def prediction_errors(self) -> tuple[np.ndarray, np.ndarray | None]:
        """The largest one-period prediction error of every row over the run, ``(position, velocity)``, each (c,)
        in the rows' units. Acceleration level: ``|a⁺ - (a + T a_dot + T²/2 a_ddot)|`` and
        ``|a_dot⁺ - (a_dot + T a_ddot)|`` (0 for a joint row, whose double integrator is exact, up to rounding;
        a Cartesian row's own kinematics are second-order accurate). Velocity level: ``|a⁺ - (a + T a_dot)|``
        (first order; 0 for a joint row), and ``None`` for the velocity, which is the command itself."""
        T, a, v, u = self.sampling_time, self.a, self.a_dot, self.a_ddot
        if self.control_level != "acceleration":
            return np.abs(a[1:] - (a[:-1] + T * v[:-1])).max(axis=0, initial=0.0), None
        position = np.abs(a[1:] - (a[:-1] + T * v[:-1] + T * T / 2 * u[:-1])).max(axis=0, initial=0.0)
        velocity = np.abs(v[1:] - (v[:-1] + T * u[:-1])).max(axis=0, initial=0.0)
        return position, velocity

    def save(self, path: str | Path) -> Path:
        """Write the log as a compressed ``.npz`` (names as string arrays).

        The file is written beside ``path`` under a temporary name, then renamed:
        ``path`` is either the previous file or the complete new one, never a part.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {}
        for field in fields(self):
            value = getattr(self, field.name)
            arrays[field.name] = np.array(value, dtype=str) if isinstance(value, tuple) else np.asarray(value)
        partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
        try:
            with partial.open("wb") as file:
                np.savez_compressed(file, **arrays)
            os.replace(partial, path)
        finally:
            partial.unlink(missing_ok=True)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a log written by :meth:`save`.

        Raises:
            LogError: The file is missing, not a complete ``.npz`` or not a log of this version.
        """
        path = Path(path)
        if not path.is_file():
            raise LogError(path, "no such file", "the trajectory.npz that 'sns-pin simulate --out' writes")
        try:
            return cls._read(path)
        except LogError:
            raise
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
            raise LogError(
                path, f"not a complete log ({type(error).__name__}: {error})", "a log of sns-pin simulate"
            ) from None

    @classmethod
    def _read(cls, path: Path) -> Trajectory:
        with np.load(path) as data:
            missing = [field.name for field in fields(cls) if field.name not in data.files]
            if missing:
                expected = "a log written by this version of sns-pin (run sns-pin simulate again)"
                raise LogError(path, f"no {', '.join(missing)} in it", expected)
            values = {}
            for field in fields(cls):
                value = data[field.name]
                if field.name.endswith(("names", "kinds", "points", "components")):
                    values[field.name] = tuple(str(v) for v in value)
                elif value.ndim == 0:
                    values[field.name] = value.item()
                else:
                    values[field.name] = value
        values["status"] = values["status"].astype(str)
        values["level_status"] = values["level_status"].astype(str)
        return cls(**values)
