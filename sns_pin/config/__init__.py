"""The YAML configuration."""

from sns_pin.config.schema import (
    Box,
    Config,
    ControlPointSpec,
    JointLimitSpec,
    JointLimitsSpec,
    RobotSpec,
    TaskSpec,
    load_config,
    parse_config,
)

__all__ = [
    "Box",
    "Config",
    "ControlPointSpec",
    "JointLimitSpec",
    "JointLimitsSpec",
    "RobotSpec",
    "TaskSpec",
    "load_config",
    "parse_config",
]
