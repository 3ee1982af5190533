"""The robot model layer (Pinocchio)."""

from sns_pin.robot.model import MimicJoint, Robot, load_robot

__all__ = ["MimicJoint", "Robot", "load_robot"]
