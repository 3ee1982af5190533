"""Joint rows: the box of every limited joint coordinate, and of every mimic joint.

Rows ``a_r = g_r q_{i(r)} + o_r`` with ``A_r = g_r e_{v(r)}`` (a :class:`JointForm`):
one per velocity coordinate of a limited joint (``g = 1, o = 0``), and one per
mimic joint on the joint it follows (``g`` = its multiplier, ``o`` = its offset).
Limits: the URDF's, then ``joint_limits.all``, then per-joint overrides.

Joint rows without any bound are left out. Continuous joints (``nq = 2``) get
a velocity box only; joints with ``nv > 1`` (floating base, spherical) get no
box unless ``joint_limits.joints`` names them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sns_pin.config.schema import Config, JointLimitSpec, JointLimitsSpec, Located
from sns_pin.constraints.block import ConstraintBlock, JointForm, RowInfo, RowLimits
from sns_pin.exceptions import ConfigError
from sns_pin.robot.model import Robot

#: Pinocchio writes this for "no limit".
_PIN_UNLIMITED = 1e300


@dataclass(frozen=True, eq=False)
class JointLimits(ConstraintBlock):
    """Position, velocity and acceleration limits of the joints (rad, rad/s, rad/s^2; m for prismatic joints)."""

    kind = "joint"
    title = "joint rows (rad, rad/s, rad/s^2; m for prismatic joints)"

    form: JointForm
    limits: RowLimits
    rows: RowInfo

    @classmethod
    def from_config(cls, robot: Robot, config: Config, points=()) -> JointLimits | None:
        """The joint rows of ``config.joint_limits`` on ``robot``.

        Raises:
            JointNotFound: A joint of ``joint_limits.joints`` is not in the model.
            ConfigError: A position limit on a joint without a scalar position, or a
                margin that empties a box.
        """
        return joint_rows(robot, config.joint_limits)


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
        (p_min, p_max), (v_min, v_max), (a_min, a_max) = position, velocity, (-np.inf, np.inf)
        set_position = set_velocity = where or self.spec.where  # where the last override of each was written
        for override in overrides:
            if override.position is not None:
                set_position = override.where or set_position
                if q < 0:
                    raise ConfigError(
                        f"joint {name!r} has no scalar position (continuous or multi-dof joint)",
                        expected="velocity and acceleration limits only",
                        **(override.where or where).kwargs(),
                    )
                p_min = _keep(override.position.min[0], p_min)
                p_max = _keep(override.position.max[0], p_max)
            if override.velocity is not None:
                set_velocity = override.where or set_velocity
                v_min = _keep(override.velocity.min[0], v_min)
                v_max = _keep(override.velocity.max[0], v_max)
            if override.acceleration is not None:  # an end left out keeps the one before (all:, or none)
                a_min = _keep(override.acceleration.min[0], a_min)
                a_max = _keep(override.acceleration.max[0], a_max)
        if p_min > p_max:
            raise ConfigError(
                f"joint {name!r}: the position box [{p_min:g}, {p_max:g}] is empty once the URDF's other end is kept",
                expected="both ends, or an end on the right side of the URDF's",
                **(set_position.kwargs() if set_position else {}),
            )
        if v_min > 0 or v_max < 0:
            raise ConfigError(
                f"joint {name!r}: the URDF velocity box [{v_min}, {v_max}] excludes 0",
                expected="velocity limits with min <= 0 <= max",
                **(set_velocity.kwargs() if set_velocity else {}),
            )
        margin = self.spec.margin
        if p_max - p_min < 2 * margin:
            raise ConfigError(
                f"joint {name!r}: a margin of {margin:g} empties the position box [{p_min:g}, {p_max:g}]",
                expected="a margin below half the box width",
                **(self.spec.where.kwargs() if self.spec.where else {"key_path": "joint_limits.margin"}),
            )
        if not np.isfinite([p_min, p_max, v_min, v_max, a_min, a_max]).any():
            return
        self.names.append(name)
        self.v_index.append(v)
        self.q_index.append(q)
        self.gain.append(gain)
        self.offset.append(offset)
        for key, value in zip(self.limits, (p_min, p_max, v_min, v_max, a_min, a_max, margin), strict=True):
            self.limits[key].append(value)

    def build(self) -> JointLimits | None:
        if not self.names:
            return None
        names, count = tuple(self.names), len(self.names)
        return JointLimits(
            JointForm(
                np.array(self.v_index, dtype=np.int64),
                np.array(self.q_index, dtype=np.int64),
                np.array(self.gain, dtype=float),
                np.array(self.offset, dtype=float),
            ),
            RowLimits(**{key: np.array(values, dtype=float) for key, values in self.limits.items()}),
            RowInfo(names, (JointLimits.kind,) * count, ("",) * count, ("",) * count, np.zeros((count, 3))),
        )


def joint_rows(robot: Robot, spec: JointLimitsSpec) -> JointLimits | None:
    """Joint rows of a robot (``None``: no joint is limited): URDF limits, then ``all``, then per-joint overrides.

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
