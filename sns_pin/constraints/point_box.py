"""Point boxes: world-axis components of control points between bounds (m, m/s, m/s^2).

Each selected component ``x``, ``y`` or ``z`` of a control point is a row
``a = e_axis . p`` (a :class:`FrameForm` row with an axis as direction): the
matching row of the frame's ``LOCAL_WORLD_ALIGNED`` Jacobian.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sns_pin.config.schema import Config
from sns_pin.constraints.block import ConstraintBlock, FrameForm, RowInfo, RowLimits
from sns_pin.constraints.points import ControlPoint
from sns_pin.robot.model import Robot

AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True, eq=False)
class PointBox(ConstraintBlock):
    """The ``components`` boxes of every control point."""

    kind = "point"
    title = "control points (world axes; m, m/s, m/s^2)"

    form: FrameForm
    limits: RowLimits
    rows: RowInfo

    @classmethod
    def from_config(cls, robot: Robot, config: Config, points: tuple[ControlPoint, ...]) -> PointBox | None:
        rows = [(point, component) for point in points for component in point.spec.components]
        if not rows:
            return None

        def column(get):
            return np.array([value for point in points for value in get(point.spec)], dtype=float)

        count = len(rows)
        return cls(
            FrameForm(
                np.array([point.frame_id for point, _ in rows], dtype=np.int64),
                np.eye(3)[[AXES[component] for _, component in rows]],
            ),
            RowLimits(
                position_min=column(lambda s: s.position.min),
                position_max=column(lambda s: s.position.max),
                velocity_min=column(lambda s: s.velocity.min),
                velocity_max=column(lambda s: s.velocity.max),
                acceleration_min=column(
                    lambda s: s.acceleration.min if s.acceleration else (-np.inf,) * len(s.components)
                ),
                acceleration_max=column(
                    lambda s: s.acceleration.max if s.acceleration else (np.inf,) * len(s.components)
                ),
                margin=column(lambda s: (s.margin,) * len(s.components)),
            ),
            RowInfo(
                names=tuple(f"{point.name}.{component}" for point, component in rows),
                kinds=(cls.kind,) * count,
                points=tuple(point.name for point, _ in rows),
                frames=tuple(point.frame for point, _ in rows),
                directions=np.eye(3)[[AXES[component] for _, component in rows]],
            ),
        )
