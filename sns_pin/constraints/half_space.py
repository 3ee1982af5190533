r"""Half-spaces: a control point kept on one side of a plane (m, m/s, m/s^2).

Each entry of a control point's ``half_spaces`` is a row ``a = n . p`` with
``n`` the entry's unit normal (world frame) and ``p`` the point's world
position (m), bounded by the entry's ``min`` and/or ``max`` (the planes
``n . x = min``, ``n . x = max``). Its row of ``A`` is ``n^T J^{lin}``, a
:class:`FrameForm` row; velocity, acceleration and margin work as for any row.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sns_pin.config.schema import Config
from sns_pin.constraints.block import ConstraintBlock, FrameForm, RowInfo, RowLimits
from sns_pin.constraints.points import ControlPoint
from sns_pin.exceptions import InputError
from sns_pin.robot.model import Robot


@dataclass(frozen=True, eq=False)
class HalfSpaces(ConstraintBlock):
    """The ``half_spaces`` of every control point."""

    kind = "half_space"
    title = "half-spaces (n . p, world frame; m, m/s, m/s^2)"

    form: FrameForm
    limits: RowLimits
    rows: RowInfo

    @classmethod
    def from_config(cls, robot: Robot, config: Config, points: tuple[ControlPoint, ...]) -> HalfSpaces | None:
        rows = [(point, plane) for point in points for plane in point.spec.half_spaces]
        if not rows:
            return None
        normals = np.array([plane.normal for _, plane in rows], dtype=float)

        def column(get):
            return np.array([get(plane) for _, plane in rows], dtype=float)

        return cls(
            FrameForm(np.array([point.frame_id for point, _ in rows], dtype=np.int64), normals),
            RowLimits(
                position_min=column(lambda h: h.min),
                position_max=column(lambda h: h.max),
                velocity_min=column(lambda h: h.velocity.min[0]),
                velocity_max=column(lambda h: h.velocity.max[0]),
                acceleration_min=column(lambda h: -np.inf if h.acceleration is None else h.acceleration.min[0]),
                acceleration_max=column(lambda h: np.inf if h.acceleration is None else h.acceleration.max[0]),
                margin=column(lambda h: h.margin),
            ),
            RowInfo(
                names=tuple(f"{point.name}.{plane.name}" for point, plane in rows),
                kinds=(cls.kind,) * len(rows),
                points=tuple(point.name for point, _ in rows),
                frames=tuple(point.frame for point, _ in rows),
                directions=normals,
            ),
        )

    def with_direction(self, row: int, direction) -> HalfSpaces:
        """The block with plane ``row``'s normal set to ``direction`` (world frame, normalised here)."""
        n = np.array(direction, dtype=float).reshape(-1)
        length = float(np.linalg.norm(n)) if n.shape == (3,) else 0.0
        if not (np.isfinite(length) and length > 1e-9):
            raise InputError("normal", f"expected a non-zero finite 3-vector (world frame), got {direction!r}")
        directions = self.form.direction.copy()
        directions[row] = n / length
        return replace(
            self,
            form=FrameForm(self.form.frame_id, directions),
            rows=replace(self.rows, directions=directions),
        )
