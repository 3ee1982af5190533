"""The rows of the augmented constraint vector ``a = (q, p_cp1, ..., p_cpr)``.

Two kinds of rows, each with a position box, a velocity box, an optional
braking acceleration and a margin:

* joint rows ``a_r = g_r q_{i(r)} + o_r``, whose row of ``A`` is ``g_r e_{v(r)}``:
  one per velocity coordinate of a limited joint (``g = 1, o = 0``), and one per
  mimic joint on the joint it follows (``g`` = its multiplier, ``o`` = its offset);
* point rows: one world-axis component of a control point's position, whose row
  of ``A`` is the matching row of the frame's ``LOCAL_WORLD_ALIGNED`` Jacobian.

Joint rows without any bound are left out. Continuous joints (``nq = 2``) get
a velocity box only; joints with ``nv > 1`` (floating base, spherical) get no
box unless ``joint_limits.joints`` names them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sns_pin.config.schema import ControlPointSpec, JointLimitSpec, JointLimitsSpec, Located
from sns_pin.exceptions import ConfigError
from sns_pin.robot.model import Robot

#: Pinocchio writes this for "no limit".
_PIN_UNLIMITED = 1e300

AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class RowLimits:
    """Limits of a block of rows, arrays of shape (rows,); inf where unbounded.

    Attributes:
        position_min, position_max: Position box, rad / m.
        velocity_min, velocity_max: Velocity box, rad/s / m/s, contains 0.
        acceleration: Braking acceleration, rad/s^2 / m/s^2; inf = none.
        margin: Distance kept from the position box, rad / m.

    The arrays are read-only: a controller reads them once, when it is built.
    """

    position_min: np.ndarray
    position_max: np.ndarray
    velocity_min: np.ndarray
    velocity_max: np.ndarray
    acceleration: np.ndarray
    margin: np.ndarray

    def __post_init__(self) -> None:
        _read_only(self)

    @classmethod
    def stack(cls, *blocks: RowLimits) -> RowLimits:
        return cls(*(np.concatenate([getattr(b, f) for b in blocks]) for f in cls.__dataclass_fields__))


@dataclass(frozen=True)
class JointRows:
    """Rows ``a_r = gain_r * q[q_index_r] + offset_r`` with ``A_r = gain_r * e[v_index_r]``.

    ``q_index_r = -1`` marks a row without a scalar position (continuous or
    multi-dof joint); its position box is unbounded. The arrays are read-only.
    """

    names: tuple[str, ...]
    v_index: np.ndarray
    q_index: np.ndarray
    gain: np.ndarray
    offset: np.ndarray
    limits: RowLimits

    def __post_init__(self) -> None:
        _read_only(self)


@dataclass(frozen=True)
class ControlPoint:
    """A resolved control point: its frame index and selected world axes."""

    name: str
    frame_id: int
    axes: tuple[int, ...]
    spec: ControlPointSpec

    @property
    def row_names(self) -> tuple[str, ...]:
        return tuple(f"{self.name}.{'xyz'[axis]}" for axis in self.axes)


def _read_only(rows) -> None:
    for value in rows.__dict__.values():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False


def dof_names(joint: str, nv: int) -> list[str]:
    """Names of a joint's velocity coordinates: the joint's name, or ``name[k]`` when ``nv > 1``."""
    return [joint] if nv == 1 else [f"{joint}[{k}]" for k in range(nv)]


def _keep(override: float | None, current: float) -> float:
    """The configured end, or the current (URDF) one where the config left it out."""
    return current if override is None else override


def _finite_or_inf(value: float, sign: float) -> float:
    return sign * np.inf if abs(value) >= _PIN_UNLIMITED else float(value)


class _JointRowBuilder:
    def __init__(self, spec: JointLimitsSpec) -> None:
        self.spec = spec
        self.names, self.v_index, self.q_index, self.gain, self.offset = [], [], [], [], []
        self.limits = {key: [] for key in RowLimits.__dataclass_fields__}

    def add(self, name, v, q, gain, offset, position, velocity, overrides, where: Located | None):
        (p_min, p_max), (v_min, v_max), acceleration = position, velocity, np.inf
        for override in overrides:
            if override.position is not None:
                if q < 0:
                    raise ConfigError(
                        f"joint {name!r} has no scalar position (continuous or multi-dof joint)",
                        expected="velocity and acceleration limits only",
                        **(override.where or where).kwargs(),
                    )
                p_min = _keep(override.position.min[0], p_min)
                p_max = _keep(override.position.max[0], p_max)
            if override.velocity is not None:
                v_min = _keep(override.velocity.min[0], v_min)
                v_max = _keep(override.velocity.max[0], v_max)
            if override.acceleration is not None:
                acceleration = override.acceleration
        if p_min > p_max:
            raise ConfigError(
                f"joint {name!r}: the position box [{p_min:g}, {p_max:g}] is empty once the URDF's other end is kept",
                expected="both ends, or an end on the right side of the URDF's",
                **(where.kwargs() if where else {}),
            )
        if v_min > 0 or v_max < 0:
            raise ConfigError(
                f"joint {name!r}: the URDF velocity box [{v_min}, {v_max}] excludes 0",
                expected="velocity limits with min <= 0 <= max",
            )
        margin = self.spec.margin
        if p_max - p_min < 2 * margin:
            raise ConfigError(
                f"joint {name!r}: a margin of {margin:g} empties the position box [{p_min:g}, {p_max:g}]",
                expected="a margin below half the box width",
                **(self.spec.where.kwargs() if self.spec.where else {"key_path": "joint_limits.margin"}),
            )
        if not np.isfinite([p_min, p_max, v_min, v_max, acceleration]).any():
            return
        self.names.append(name)
        self.v_index.append(v)
        self.q_index.append(q)
        self.gain.append(gain)
        self.offset.append(offset)
        for key, value in zip(self.limits, (p_min, p_max, v_min, v_max, acceleration, margin), strict=True):
            self.limits[key].append(value)

    def build(self) -> JointRows:
        return JointRows(
            tuple(self.names),
            np.array(self.v_index, dtype=int),
            np.array(self.q_index, dtype=int),
            np.array(self.gain, dtype=float),
            np.array(self.offset, dtype=float),
            RowLimits(**{key: np.array(values, dtype=float) for key, values in self.limits.items()}),
        )


def joint_rows(robot: Robot, spec: JointLimitsSpec) -> JointRows:
    """Joint rows of a robot: URDF limits, then ``all``, then per-joint overrides.

    Raises:
        JointNotFound: A joint of ``joint_limits.joints`` is not in the model.
        ConfigError: A position limit on a joint without a scalar position, or a
            margin that empties a box.
    """
    model = robot.model
    per_joint: dict[str, JointLimitSpec] = {}
    mimic_names = {m.name for m in robot.mimic_joints}
    for name, override in spec.joints:
        if name not in mimic_names:
            robot.joint_id(name, override.where.kwargs() if override.where else None)
        per_joint[name] = override
    builder = _JointRowBuilder(spec)
    for joint_id in range(1, model.njoints):
        joint, name = model.joints[joint_id], model.names[joint_id]
        if joint.nv == 0:
            continue  # mimic joint: handled below
        if joint.nv == 1:
            overrides = [spec.all, per_joint.get(name, JointLimitSpec())]
            scalar = joint.nq == 1
            position = (
                (
                    _finite_or_inf(model.lowerPositionLimit[joint.idx_q], -1),
                    _finite_or_inf(model.upperPositionLimit[joint.idx_q], 1),
                )
                if scalar
                else (-np.inf, np.inf)
            )
            limit = model.velocityLimit[joint.idx_v]
            speed = np.inf if limit <= 0 or limit >= _PIN_UNLIMITED else float(limit)
            builder.add(
                name,
                joint.idx_v,
                joint.idx_q if scalar else -1,
                1.0,
                0.0,
                position,
                (-speed, speed),
                overrides,
                spec.all.where,
            )
        else:
            overrides = [per_joint.get(name, JointLimitSpec())]
            for k, dof in enumerate(dof_names(name, joint.nv)):
                builder.add(dof, joint.idx_v + k, -1, 1.0, 0.0, (-np.inf, np.inf), (-np.inf, np.inf), overrides, None)
    for mimic in robot.mimic_joints:
        followed = model.joints[mimic.followed]
        builder.add(
            mimic.name,
            followed.idx_v,
            followed.idx_q,
            mimic.scaling,
            mimic.offset,
            mimic.position,
            (-mimic.velocity, mimic.velocity),
            [spec.all, per_joint.get(mimic.name, JointLimitSpec())],
            None,
        )
    return builder.build()


def control_points(robot: Robot, specs: tuple[ControlPointSpec, ...]) -> tuple[ControlPoint, ...]:
    """Resolve control points against the model, adding the frames they define.

    Raises:
        FrameNotFound: An unknown ``frame`` or ``parent``, with the closest names.
    """
    points = []
    for spec in specs:
        where = spec.where.kwargs() if spec.where else None
        if spec.frame is not None:
            frame_id = robot.frame_id(spec.frame, where)
        else:
            parent = robot.frame_id(spec.parent, where)
            frame_id = robot.add_frame(spec.name, parent, spec.xyz, spec.rpy, where)
        points.append(ControlPoint(spec.name, frame_id, tuple(AXES[c] for c in spec.components), spec))
    return tuple(points)


def point_limits(points: tuple[ControlPoint, ...]) -> RowLimits:
    """Limits of every point row, in m, m/s, m/s^2."""

    def column(get):
        return np.array([value for point in points for value in get(point.spec)], dtype=float)

    return RowLimits(
        position_min=column(lambda s: s.position.min),
        position_max=column(lambda s: s.position.max),
        velocity_min=column(lambda s: s.velocity.min),
        velocity_max=column(lambda s: s.velocity.max),
        acceleration=column(lambda s: s.acceleration or (np.inf,) * len(s.components)),
        margin=column(lambda s: (s.margin,) * len(s.components)),
    )
