r"""Check an optimal answer's KKT multipliers: :func:`certificate`, in O(c n + m n).

For ``SNSOptions(optimal=True)`` the result carries :class:`~sns_pin.solver.result.Multipliers`.
They prove two things, each by weak duality, which needs nothing but products with ``J`` and ``A``:

- **The scale is the largest.** ``J^T y + A^T v = 0`` and ``-xdot^T y >= 1 - t`` bound
  every feasible scale by ``D = sum_{v>0} v b_max + sum_{v<0} v b_min + t``; the
  scale gap ``D - s`` is 0 for the optimum.
- **dq has the smallest norm.** ``x = J^T lam + A^T mu`` gives the dual value
  ``-|x|^2/2 + lam^T (s xdot) + sum_{mu>0} mu b_min + sum_{mu<0} mu b_max``, a lower
  bound of ``|dq'|^2/2`` for every ``dq'`` with ``J dq' = s xdot`` inside the boxes;
  the norm gap ``|dq|^2/2`` minus that value is 0 for the minimum-norm velocity.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sns_pin.exceptions import InputError
from sns_pin.solver.inputs import coerced
from sns_pin.solver.numerics import max_violation
from sns_pin.solver.result import SNSResult


class Certificate(NamedTuple):
    """What :func:`certificate` found; every field is a non-negative float, 0 for an exact proof.

    Attributes:
        max_violation: Largest bound violation of ``A dq``, in row units.
        task_residual: ``|J dq - s xdot|``, in task units.
        scale_gap: ``D - s``, the room the scale multipliers leave above the returned scale (dimensionless);
            ``inf`` when a multiplier leans on an infinite bound.
        scale_stationarity: ``|J^T y + A^T v| |dq| + max(0, 1 - t + xdot^T y)``: how far the scale
            multipliers are from a proof (dimensionless).
        norm_gap: ``|dq|^2/2`` minus the dual value, relative to ``|dq|^2/2`` (dimensionless; ``inf``
            when a multiplier leans on an infinite bound).
        norm_stationarity: ``|dq - J^T lam - A^T mu| / |dq|`` (dimensionless).
    """

    max_violation: float
    task_residual: float
    scale_gap: float
    scale_stationarity: float
    norm_gap: float
    norm_stationarity: float

    def holds(self, tolerance: float = 1e-9) -> bool:
        """Whether every gap, stationarity and relative residual is within ``tolerance``."""
        return max(self.scale_gap, self.scale_stationarity, self.norm_gap, self.norm_stationarity) <= tolerance


def _side_sum(weights, b_min, b_max) -> float:
    """``sum_{w>0} w b_max + sum_{w<0} w b_min`` (``inf`` where a weight meets an infinite bound)."""
    upper, lower = weights > 0.0, weights < 0.0
    with np.errstate(invalid="ignore", over="ignore"):
        total = float(weights[upper] @ b_max[upper] + weights[lower] @ b_min[lower])
    return total if np.isfinite(total) else np.inf


def certificate(result: SNSResult, J, xdot, A, b_min, b_max) -> Certificate:
    """Check the multipliers of an optimal ``result`` of ``solve(J, xdot, A, b_min, b_max)``.

    Raises:
        InputError: The arguments are malformed (as for :func:`sns_pin.solve`), or ``result`` carries no
            multipliers (it was not solved with ``SNSOptions(optimal=True)``, or its status is not OK or SCALED).
    """
    J, xdot, A, b_min, b_max = coerced(J, xdot, A, b_min, b_max)
    if result.multipliers is None:
        raise InputError(
            "result", f"carries no multipliers (status {result.status.value}); solve it with SNSOptions(optimal=True)"
        )
    with np.errstate(over="ignore", invalid="ignore"):
        figures = _figures(result, J, xdot, A, b_min, b_max)
    # where a magnitude overflowed (velocities beyond 1e154) nothing is proven: a figure that is not a number is inf
    return Certificate(*(value if np.isfinite(value) else np.inf for value in figures))


def _figures(result, J, xdot, A, b_min, b_max) -> tuple[float, ...]:
    y, v, t, lam, mu = result.multipliers.parts()
    dq, s = np.asarray(result.dq), result.scale
    a_dot = A @ dq
    violation = max_violation(a_dot, b_min, b_max)
    residual = float(np.linalg.norm(J @ dq - s * xdot))
    size = max(float(np.linalg.norm(dq)), 1e-300)
    stationarity = float(np.linalg.norm(J.T @ y + A.T @ v)) * size + max(0.0, 1.0 - t + float(xdot @ y))
    scale_gap = abs(_side_sum(v, b_min, b_max) + t - s)
    x = J.T @ lam + A.T @ mu
    primal = 0.5 * float(dq @ dq)
    dual = -0.5 * float(x @ x) + float(lam @ (s * xdot)) + _side_sum(mu, b_max, b_min)
    norm_gap = abs(primal - dual) / max(primal, 1e-300) if np.isfinite(dual) else np.inf
    if primal == 0.0 and dual == 0.0:
        norm_gap = 0.0
    norm_stationarity = float(np.linalg.norm(dq - x)) / size if primal > 0.0 else float(np.linalg.norm(x))
    return violation, residual, scale_gap, stationarity, norm_gap, norm_stationarity
