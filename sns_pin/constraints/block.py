r"""The one interface of a block of constraint rows, and the two forms a row can take.

A control step stacks the rows of every block into ``A`` (c, nv) and their
values into ``a`` (c,); each row ``h`` is a hard bound on its velocity
``A_h dq`` (eqs. (5)-(7) from ``a_h`` and the row's :class:`RowLimits`).
A block says how its rows read one step's kinematics through its
:attr:`~ConstraintBlock.form`, which is one of

* :class:`JointForm`: ``a_r = g_r q_{i(r)} + o_r``, ``A_r = g_r e_{v(r)}``
  (joint coordinates, mimic joints);
* :class:`FrameForm`: ``a_r = n_r \cdot p_{f(r)}``, ``A_r = n_r^T J^{lin}_{f(r)}``
  with ``p_f`` the world position (m) of frame ``f`` and ``J^{lin}_f`` the
  linear rows of its ``LOCAL_WORLD_ALIGNED`` Jacobian: world-axis boxes
  (``n = e_x, e_y, e_z``), half-spaces (any unit ``n``).

The compiled assembler (:mod:`sns_pin.constraints.assembly`) evaluates both
forms in one pass; :meth:`ConstraintBlock.evaluate` is the same in numpy.
A new kind of row is a module with a :class:`ConstraintBlock` and a line in
:data:`sns_pin.constraints.BLOCKS`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, ClassVar, NamedTuple, get_origin, get_type_hints

import numpy as np

if TYPE_CHECKING:
    from sns_pin.config.schema import Config
    from sns_pin.constraints.points import ControlPoint
    from sns_pin.robot.model import Robot


def _read_only(value) -> None:
    for item in value.__dict__.values():
        if isinstance(item, np.ndarray):
            item.flags.writeable = False


def _stacked(cls, blocks):
    """One instance of dataclass ``cls`` whose every field is the concatenation of the blocks' (tuples or arrays)."""
    values, hints = {}, get_type_hints(cls)
    for field in fields(cls):
        parts = [getattr(block, field.name) for block in blocks]
        if get_origin(hints[field.name]) is tuple:
            values[field.name] = sum(parts, ())
        else:
            values[field.name] = np.concatenate(parts) if parts else np.zeros(0)
    return cls(**values)


@dataclass(frozen=True)
class RowLimits:
    """Limits of a block of rows, arrays of shape (rows,); inf where unbounded. Read-only.

    Attributes:
        position_min, position_max: Position box of the row's value ``a``, rad / m.
        velocity_min, velocity_max: Velocity box of ``A dq``, rad/s / m/s, contains 0.
        acceleration_min, acceleration_max: Acceleration box of the row, rad/s^2 / m/s^2 (``< 0``, ``> 0``;
            ``-inf`` / ``inf`` = none). At the velocity level the braking terms: ``-acceleration_min``
            towards ``position_max``, ``acceleration_max`` towards ``position_min``. At the acceleration level
            the hard bounds of the row's acceleration.
        margin: Distance kept from the position box, rad / m.
    """

    position_min: np.ndarray
    position_max: np.ndarray
    velocity_min: np.ndarray
    velocity_max: np.ndarray
    acceleration_min: np.ndarray
    acceleration_max: np.ndarray
    margin: np.ndarray

    def __post_init__(self) -> None:
        _read_only(self)

    @classmethod
    def stack(cls, *blocks: RowLimits) -> RowLimits:
        return _stacked(cls, blocks)

    def as_array(self) -> np.ndarray:
        """The limits as one (7, rows) array, rows in the order of the fields."""
        return np.array([getattr(self, field.name) for field in fields(self)], dtype=float).reshape(7, -1)


@dataclass(frozen=True)
class RowInfo:
    """What each row of a block is, for tables, logs, figures and the viewer.

    Attributes:
        names: Row names, e.g. ``joint3``, ``elbow.z``, ``wrist.wall``.
        kinds: The kind of the block each row comes from (``ConstraintBlock.kind``).
        points: The control point a Cartesian row belongs to; ``""`` for joint rows.
        frames: Where a Cartesian row is measured, as written in the config
            (``frame`` or ``parent + offset``); ``""`` for joint rows.
        directions: World unit vector ``n`` of each Cartesian row (the row is
            ``n . p``, m), shape (rows, 3); zeros for joint rows. A finite
            position bound ``P`` of such a row is the plane ``n . x = P``.
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    points: tuple[str, ...]
    frames: tuple[str, ...]
    directions: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "directions", np.asarray(self.directions, dtype=float).reshape(-1, 3))
        _read_only(self)

    def __len__(self) -> int:
        return len(self.names)

    @classmethod
    def stack(cls, *blocks: RowInfo) -> RowInfo:
        return _stacked(cls, blocks)

    @property
    def cartesian(self) -> np.ndarray:
        """Mask of the rows measured in the world (those with a direction), (rows,)."""
        return np.any(self.directions != 0.0, axis=1)


class Kinematics(NamedTuple):
    """One step's kinematics, as the blocks read it.

    Attributes:
        q: Configuration, (nq,), rad or m.
        jacobians: ``LOCAL_WORLD_ALIGNED`` Jacobian (6, nv) of each frame id
            (linear rows first; m/s and rad/s per joint velocity unit).
        translations: World position (3,) of each frame id, m.
    """

    q: np.ndarray
    jacobians: dict[int, np.ndarray]
    translations: dict[int, np.ndarray]


def combination(direction: np.ndarray, vectors) -> np.ndarray:
    """``sum_k n_k v_k`` over the nonzero ``n_k`` only, from the first of them (so ``e_z . v`` is ``v_z`` exactly)."""
    terms = [n * v for n, v in zip(direction, vectors, strict=True) if n != 0.0]
    total = terms[0]
    for term in terms[1:]:
        total = total + term
    return total


@dataclass(frozen=True)
class JointForm:
    """Rows ``a_r = gain_r q[q_index_r] + offset_r`` with ``A_r = gain_r e[v_index_r]``.

    ``q_index_r = -1`` marks a row without a scalar position (continuous or
    multi-dof joint): its value is 0 and its position box unbounded.
    """

    v_index: np.ndarray
    q_index: np.ndarray
    gain: np.ndarray
    offset: np.ndarray

    def __post_init__(self) -> None:
        _read_only(self)

    def __len__(self) -> int:
        return len(self.v_index)

    def evaluate(self, kinematics: Kinematics, nv: int) -> tuple[np.ndarray, np.ndarray]:
        A = np.zeros((len(self), nv))
        A[np.arange(len(self)), self.v_index] = self.gain
        q = kinematics.q
        values = np.array(
            [g * q[i] + o if i >= 0 else 0.0 for i, g, o in zip(self.q_index, self.gain, self.offset, strict=True)]
        )
        return A, values.reshape(len(self))


@dataclass(frozen=True)
class FrameForm:
    """Rows ``a_r = n_r . p_{f_r}`` (m) with ``A_r = n_r^T J^{lin}_{f_r}``, ``n_r`` a world unit vector."""

    frame_id: np.ndarray
    direction: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", np.asarray(self.direction, dtype=float).reshape(-1, 3))
        _read_only(self)

    def __len__(self) -> int:
        return len(self.frame_id)

    def evaluate(self, kinematics: Kinematics, nv: int) -> tuple[np.ndarray, np.ndarray]:
        A = np.zeros((len(self), nv))
        values = np.zeros(len(self))
        for r, (frame, n) in enumerate(zip(self.frame_id, self.direction, strict=True)):
            A[r] = combination(n, kinematics.jacobians[int(frame)][:3])
            values[r] = combination(n, kinematics.translations[int(frame)])
        return A, values


class ConstraintBlock(ABC):
    """A block of rows of ``A``: how they read the kinematics, their limits, what they are.

    A subclass (a frozen dataclass, one module per kind) sets :attr:`kind` and
    :attr:`title`, holds the three attributes below and builds itself from a
    configuration with :meth:`from_config`.

    Attributes:
        form: How the rows read one step's kinematics (:class:`JointForm` or :class:`FrameForm`).
        limits: Position, velocity, braking and margin of every row.
        rows: Names and metadata of every row.
    """

    #: Short name of the kind of row, stored with every row (``RowInfo.kinds``).
    kind: ClassVar[str]
    #: Title of the block's table in ``sns-pin check``, with its units.
    title: ClassVar[str]

    form: JointForm | FrameForm
    limits: RowLimits
    rows: RowInfo

    @classmethod
    @abstractmethod
    def from_config(cls, robot: Robot, config: Config, points: tuple[ControlPoint, ...]) -> ConstraintBlock | None:
        """The block of a configuration, or ``None`` when it has no rows."""

    def evaluate(self, kinematics: Kinematics, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """The block's rows of ``A`` (rows, nv) and their values ``a`` (rows,), in numpy."""
        return self.form.evaluate(kinematics, nv)

    def with_direction(self, row: int, direction) -> ConstraintBlock:
        """The block with row ``row``'s world direction changed; kinds whose rows have a fixed one refuse."""
        raise TypeError(f"the rows of kind {self.kind!r} have a fixed direction")

    def __len__(self) -> int:
        return len(self.rows)
