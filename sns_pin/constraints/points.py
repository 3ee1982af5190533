"""Control points: frames of the robot body, named in the config, whose world position is bounded."""

from __future__ import annotations

from dataclasses import dataclass

from sns_pin.config.schema import ControlPointSpec
from sns_pin.robot.model import Robot


@dataclass(frozen=True)
class ControlPoint:
    """A resolved control point: its frame in the controller's model and its spec."""

    name: str
    frame_id: int
    spec: ControlPointSpec

    @property
    def frame(self) -> str:
        """Where the point is, as the config wrote it: ``frame``, or ``parent + offset``."""
        spec = self.spec
        return spec.frame or f"{spec.parent} + xyz {list(spec.xyz)} rpy {list(spec.rpy)}"


def control_points(robot: Robot, specs: tuple[ControlPointSpec, ...]) -> tuple[ControlPoint, ...]:
    """Resolve control points against the model, adding the frames they define.

    Raises:
        FrameNotFound: An unknown ``frame`` or ``parent``, with the closest names.
    """
    points = []
    for spec in specs:
        where = spec.where.kwargs() if spec.where else None
        if spec.frame is not None:
            frame_id = robot.frame_id(spec.frame, where)
        else:
            parent = robot.frame_id(spec.parent, where)
            frame_id = robot.add_frame(spec.name, parent, spec.xyz, spec.rpy, where)
        points.append(ControlPoint(spec.name, frame_id, spec))
    return tuple(points)
