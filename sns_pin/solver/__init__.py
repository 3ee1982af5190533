"""The generalised-constraint SNS solver on raw matrices."""

from sns_pin.solver.reference import row_tolerances, scale_intervals
from sns_pin.solver.result import SNSOptions, SNSResult, SNSStatus
from sns_pin.solver.sns import solve

__all__ = ["SNSOptions", "SNSResult", "SNSStatus", "row_tolerances", "scale_intervals", "solve"]
