"""The generalised-constraint SNS solver on raw matrices."""

from sns_pin.solver.certificate import Certificate, certificate
from sns_pin.solver.reference import row_tolerances, scale_intervals
from sns_pin.solver.result import Multipliers, SNSOptions, SNSResult, SNSStatus
from sns_pin.solver.sns import solve
from sns_pin.solver.stack import StackResult, solve_stack

__all__ = [
    "Certificate",
    "Multipliers",
    "SNSOptions",
    "SNSResult",
    "SNSStatus",
    "StackResult",
    "certificate",
    "row_tolerances",
    "scale_intervals",
    "solve",
    "solve_stack",
]
