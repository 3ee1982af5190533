"""The desired task path: a polyline at constant speed per segment, then a hold."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sns_pin.config.schema import SimulationSpec


@dataclass(frozen=True)
class TaskPath:
    """Knot times (s) and points (m) of the path of the task's linear components.

    Attributes:
        times: Knot times, shape (k,), starting at 0 s.
        points: Knot points, shape (k, d), world frame, m.
        hold: Time the last point is held after ``times[-1]``, s.
    """

    times: np.ndarray
    points: np.ndarray
    hold: float

    @classmethod
    def from_spec(cls, spec: SimulationSpec, start: np.ndarray) -> TaskPath:
        """Resolve a scenario against the task position ``start`` (m) at ``q0``.

        Relative points are offsets from ``start``; a single ``duration`` is
        split over the segments in proportion to their lengths.
        """
        if not spec.waypoints:
            return cls(np.zeros(1), start[None, :].copy(), spec.hold)
        points = np.array([start + p.value if p.relative else p.value for p in spec.waypoints], dtype=float)
        if len(spec.durations) == 1:
            lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
            share = lengths / lengths.sum() if lengths.sum() > 0 else np.full(len(lengths), 1 / len(lengths))
            durations = spec.durations[0] * share
        else:
            durations = np.array(spec.durations)
        return cls(np.concatenate([[0.0], np.cumsum(durations)]), points, spec.hold)

    @property
    def duration(self) -> float:
        """Whole duration, hold included, s."""
        return float(self.times[-1] + self.hold)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired position (m) and velocity (m/s) at time ``t`` (s)."""
        if t >= self.times[-1]:
            return self.points[-1].copy(), np.zeros(self.points.shape[1])
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        span = self.times[k + 1] - self.times[k]
        velocity = (self.points[k + 1] - self.points[k]) / span
        return self.points[k] + velocity * (t - self.times[k]), velocity
