"""Constraint blocks: the rows of ``A``, their values, limits and names.

:data:`BLOCKS` is the registry of row kinds; a controller builds each from
its configuration, in this order, and stacks their rows. A new kind of row is
a module with a :class:`~sns_pin.constraints.block.ConstraintBlock` and a line here.
"""

from sns_pin.constraints.block import ConstraintBlock, FrameForm, JointForm, Kinematics, RowInfo, RowLimits
from sns_pin.constraints.half_space import HalfSpaces
from sns_pin.constraints.joint_limits import JointLimits
from sns_pin.constraints.point_box import PointBox
from sns_pin.constraints.points import ControlPoint, control_points

#: The kinds of constraint rows, in the order their rows are stacked.
BLOCKS: tuple[type[ConstraintBlock], ...] = (
    JointLimits,
    PointBox,
    HalfSpaces,
)

__all__ = [
    "BLOCKS",
    "ConstraintBlock",
    "ControlPoint",
    "FrameForm",
    "HalfSpaces",
    "JointForm",
    "JointLimits",
    "Kinematics",
    "PointBox",
    "RowInfo",
    "RowLimits",
    "control_points",
]
