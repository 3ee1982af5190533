"""sns_pin: Saturation in the Null Space with generalised inequality constraints.

The solver works on raw matrices (:func:`solve`); the :class:`Controller`
builds them for a robot configured in YAML (:func:`load_config`).
"""

from importlib.metadata import version

from sns_pin.config import Config, load_config
from sns_pin.controller import Controller, ControlProblem
from sns_pin.exceptions import (
    ConfigError,
    FrameNotFound,
    InputError,
    JointNotFound,
    LogError,
    NameNotFound,
    RowNotFound,
    SNSPinError,
    ViewerError,
)
from sns_pin.robot import Robot, load_robot
from sns_pin.solver import (
    Certificate,
    Multipliers,
    SNSOptions,
    SNSResult,
    SNSStatus,
    StackResult,
    certificate,
    solve,
    solve_stack,
)

__version__ = version("sns-pin")  # pyproject.toml's

__all__ = [
    "Certificate",
    "Config",
    "ConfigError",
    "ControlProblem",
    "Controller",
    "FrameNotFound",
    "InputError",
    "JointNotFound",
    "LogError",
    "Multipliers",
    "NameNotFound",
    "Robot",
    "RowNotFound",
    "SNSOptions",
    "SNSPinError",
    "SNSResult",
    "SNSStatus",
    "StackResult",
    "ViewerError",
    "certificate",
    "load_config",
    "load_robot",
    "solve",
    "solve_stack",
]
