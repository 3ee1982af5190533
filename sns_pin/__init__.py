"""sns_pin: Saturation in the Null Space with generalised inequality constraints."""

from sns_pin.exceptions import (
    ConfigError,
    FrameNotFound,
    InputError,
    JointNotFound,
    SNSPinError,
)
from sns_pin.solver import SNSOptions, SNSResult, SNSStatus, solve

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "FrameNotFound",
    "InputError",
    "JointNotFound",
    "SNSOptions",
    "SNSPinError",
    "SNSResult",
    "SNSStatus",
    "solve",
]
