"""Bounds a program changes between control steps: by row, control point or block kind.

:class:`LiveLimits` keeps the limits of every row as configured (or as last
set) and which rows are switched on; :meth:`LiveLimits.in_force` gives the
limits a step uses. A switched-off row is a row without bounds (its
velocity box is ``[-inf, inf]``); switched on again, it gets its limits back.
A change that puts a row's current value outside its new box is allowed: the
recovery policy of eqs. (5)-(7) (docs/errata.md E16) brings it back.
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from sns_pin.constraints.block import RowInfo, RowLimits
from sns_pin.exceptions import InputError, RowNotFound

#: The limits a program may set, by their names in :class:`RowLimits`; ``acceleration=a`` sets both ends to ``∓a``.
SETTABLE = tuple(field.name for field in fields(RowLimits))


class LiveLimits:
    """The limits of a controller's rows, changeable between steps.

    Args:
        rows: What every row is (names, kinds, points).
        limits: The configured limits of every row.
    """

    def __init__(self, rows: RowInfo, limits: RowLimits) -> None:
        self.rows = rows
        self._set = {name: np.array(getattr(limits, name), dtype=float) for name in SETTABLE}
        self._on = np.ones(len(rows), dtype=bool)
        self._in_force = limits

    def indices(self, name: str) -> np.ndarray:
        """The rows a name selects: a row (``elbow.z``), a control point (``elbow``) or a block kind (``joint``).

        Raises:
            RowNotFound: No row, point or kind has that name (the closest are listed).
        """
        rows = self.rows
        for names in (rows.names, rows.points, rows.kinds):
            selected = np.flatnonzero(np.array(names, dtype=object) == name)
            if selected.size:
                return selected
        known = list(dict.fromkeys((*rows.names, *(p for p in rows.points if p), *rows.kinds)))
        raise RowNotFound(name, known)

    def set(self, name: str, **limits: float) -> None:
        """Set limits of the rows ``name`` selects (same value for each); see :data:`SETTABLE`.

        ``position_min``/``position_max``: rad or m (``-inf``/``inf`` = none);
        ``velocity_min`` <= 0 <= ``velocity_max``: rad/s or m/s;
        ``acceleration_min`` < 0 < ``acceleration_max``: rad/s^2 or m/s^2 (``-inf``/``inf`` = none), or
        ``acceleration=a`` (> 0) for both, ``[-a, a]``;
        ``margin`` >= 0: rad or m, below half the position box.

        Raises:
            RowNotFound: An unknown name.
            InputError: An unknown limit, a NaN, a velocity box without 0, an
                empty position box or a margin that empties it. Nothing is
                changed then.
        """
        rows = self.indices(name)
        if "acceleration" in limits:
            a = float(limits.pop("acceleration"))
            limits = {"acceleration_min": -a, "acceleration_max": a, **limits}
        unknown = sorted(set(limits) - set(SETTABLE))
        if unknown:
            raise InputError(unknown[0], f"is not a limit; expected one of {', '.join(SETTABLE)}")
        new = {key: value.copy() for key, value in self._set.items()}
        for key, value in limits.items():
            value = float(value)
            if math.isnan(value):
                raise InputError(key, "is NaN")
            new[key][rows] = value
        for r in rows:
            what = f"{key} of {self.rows.names[r]!r}" if len(limits) == 1 else f"limits of {self.rows.names[r]!r}"
            low, high = new["position_min"][r], new["position_max"][r]
            if not new["velocity_min"][r] <= 0.0 <= new["velocity_max"][r]:
                box = f"[{new['velocity_min'][r]}, {new['velocity_max'][r]}]"
                raise InputError(what, f"the velocity box {box} excludes 0")
            if not new["acceleration_min"][r] < 0.0 < new["acceleration_max"][r] or not new["margin"][r] >= 0.0:
                raise InputError(what, "the acceleration box must hold 0 inside (inf: none) and margin be >= 0")
            if high - low < 2 * new["margin"][r]:
                raise InputError(what, f"the position box [{low}, {high}] is empty once the margin is kept")
        self._set = new
        self._update()

    def switch(self, name: str, on: bool) -> None:
        """Switch the rows ``name`` selects on (their limits apply) or off (no bound)."""
        self._on[self.indices(name)] = bool(on)
        self._update()

    @property
    def switched_on(self) -> np.ndarray:
        """Which rows are on, (c,); read-only copy."""
        on = self._on.copy()
        on.flags.writeable = False
        return on

    def in_force(self) -> RowLimits:
        """The limits a step uses: the set ones, none for the rows switched off."""
        return self._in_force

    def _update(self) -> None:
        off = ~self._on
        values = {key: value.copy() for key, value in self._set.items()}
        for key, fill in (
            ("position_min", -np.inf),
            ("position_max", np.inf),
            ("velocity_min", -np.inf),
            ("velocity_max", np.inf),
            ("acceleration_min", -np.inf),
            ("acceleration_max", np.inf),
            ("margin", 0.0),
        ):
            values[key][off] = fill
        self._in_force = RowLimits(**values)
