"""The generalised-constraint SNS solver on raw matrices."""

from sns_pin.solver.result import SNSOptions, SNSResult, SNSStatus
from sns_pin.solver.sns import row_tolerances, scale_intervals, solve

__all__ = ["SNSOptions", "SNSResult", "SNSStatus", "row_tolerances", "scale_intervals", "solve"]
