"""Loading a robot into a Pinocchio model that the controller owns.

A robot comes from a URDF file (with package folders for ``package://``
meshes) or from example-robot-data by name. Mimic joints are kept as mimic
joints (``nq = nv = 0``); their own URDF limits become constraint rows on the
joint they follow. Locked joints are removed with ``pin.buildReducedModel``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from sns_pin.config.schema import RobotSpec
from sns_pin.exceptions import ConfigError, FrameNotFound, JointNotFound, SNSPinError, close_matches


@dataclass(frozen=True)
class MimicJoint:
    """A joint that follows another: ``q = scaling * q_followed + offset``.

    Attributes:
        name: Name of the mimic joint.
        followed: Index (in ``model.joints``) of the joint it follows.
        scaling: Multiplier (dimensionless).
        offset: Offset in rad (or m).
        position: URDF position limits ``(lower, upper)`` of the mimic joint, rad (or m).
        velocity: URDF velocity limit of the mimic joint, rad/s (or m/s); inf if none.
    """

    name: str
    followed: int
    scaling: float
    offset: float
    position: tuple[float, float]
    velocity: float


@dataclass(frozen=True)
class Robot:
    """A Pinocchio model owned by the controller, with what it was loaded from.

    Attributes:
        model: The model (never a model the user passed in: that one is copied).
        q_reference: Reference configuration, shape (nq,): example-robot-data's
            own posture (its SRDF's ``ref_posture``, else ``default``), else the
            neutral configuration projected inside the joint limits.
        q_reference_source: Where ``q_reference`` came from, for messages.
        mimic_joints: The mimic joints of the model.
        urdf: The URDF file, or ``None`` for a model given directly.
        package_dirs: Folders for ``package://`` meshes.
        name: A short name for messages and tables.
        floating_base: Whether a free-flyer root joint was added to the URDF.
        locked_joint_ids: Joints of the URDF model removed by ``locked_joints``.
        q_lock: Configuration of the URDF model they are locked at.
        visual_model: Visual geometry given with a user's model, if any.
    """

    model: pin.Model
    q_reference: np.ndarray
    mimic_joints: tuple[MimicJoint, ...] = ()
    q_reference_source: str = "given with the model"
    urdf: Path | None = None
    package_dirs: tuple[Path, ...] = ()
    name: str = "robot"
    floating_base: bool = False
    locked_joint_ids: tuple[int, ...] = ()
    q_lock: np.ndarray | None = None
    visual_model: pin.GeometryModel | None = None
    #: The visual model loaded from the URDF, once (not passed on by ``replace``: a copy loads its own).
    _loaded: list = field(default_factory=list, init=False, repr=False, compare=False)

    @classmethod
    def from_model(
        cls, model: pin.Model, q_reference: np.ndarray | None = None, visual_model: pin.GeometryModel | None = None
    ) -> Robot:
        """Wrap a copy of a user's model (and visual geometry); the user's objects are never modified."""
        own = pin.Model(model)
        q = pin.neutral(own) if q_reference is None else np.array(q_reference, dtype=float)
        visual = None if visual_model is None else visual_model.copy()
        source = "the neutral configuration (from_model)" if q_reference is None else "given to from_model"
        return cls(own, q, _mimic_joints(own, None), source, name=own.name or "robot", visual_model=visual)

    def load_visual_model(self) -> pin.GeometryModel:
        """The visual geometry of the model (meshes from the URDF; loaded on the first call, then kept).

        Raises:
            SNSPinError: The robot has neither a URDF nor a visual model.
        """
        if self.visual_model is not None:
            return self.visual_model
        if self._loaded:  # sns-pin simulate checks the meshes before the run, then draws them
            return self._loaded[0]
        if self.urdf is None:
            raise SNSPinError(f"robot {self.name!r} has no URDF and no visual model to show")
        full = _build_model(self.urdf, self.floating_base)
        dirs = [str(p) for p in self.package_dirs]
        visual = pin.buildGeomFromUrdf(full, str(self.urdf), pin.GeometryType.VISUAL, package_dirs=dirs)
        if self.locked_joint_ids:
            _, visual = pin.buildReducedModel(full, visual, list(self.locked_joint_ids), self.q_lock)
        self._loaded.append(visual)
        return visual

    @property
    def joint_names(self) -> list[str]:
        """Names of the model's joints, universe excluded."""
        return list(self.model.names)[1:]

    @property
    def frame_names(self) -> list[str]:
        return [frame.name for frame in self.model.frames]

    def frame_id(self, name: str, where: dict | None = None) -> int:
        """Index of an existing frame; :class:`FrameNotFound` lists the closest names.

        A name that several frames share (a URDF joint and its child link often do) is one point when they
        hang on the same joint at the same placement: the first is taken. Else :class:`ConfigError` lists them.
        """
        if not self.model.existFrame(name):
            raise FrameNotFound(name, self.frame_names, **(where or {}))
        same = [i for i, frame in enumerate(self.model.frames) if frame.name == name]
        frames = [self.model.frames[i] for i in same]
        if any(f.parentJoint != frames[0].parentJoint or not f.placement.isApprox(frames[0].placement) for f in frames):
            listed = ", ".join(
                f"{f.type.name} on joint {self.model.names[f.parentJoint]!r} at {np.round(f.placement.translation, 4)}"
                for f in frames
            )
            raise ConfigError(
                f"{len(frames)} frames are named {name!r} and they are not one point ({listed})",
                expected="a frame name that is unique in the model, or 'parent' and 'offset' to place the point",
                **(where or {}),
            )
        return same[0]

    def joint_id(self, name: str, where: dict | None = None) -> int:
        """Index of a joint; :class:`JointNotFound` lists the closest names."""
        if not self.model.existJointName(name) or self.model.getJointId(name) == 0:  # 0: the universe
            raise JointNotFound(name, self.joint_names, **(where or {}))
        return self.model.getJointId(name)

    def add_frame(self, name: str, parent: int, xyz, rpy, where: dict | None = None) -> int:
        """Add an operational frame at ``parent * (xyz [m], rpy [rad])``; returns its index."""
        if self.model.existFrame(name):
            raise ConfigError(
                f"a frame named {name!r} already exists in the model",
                expected="a new name for a control point with 'parent' and 'offset'",
                **(where or {}),
            )
        parent_frame = self.model.frames[parent]
        offset = pin.SE3(pin.rpy.rpyToMatrix(np.array(rpy, dtype=float)), np.array(xyz, dtype=float))
        frame = pin.Frame(
            name, parent_frame.parentJoint, parent, parent_frame.placement * offset, pin.FrameType.OP_FRAME
        )
        return self.model.addFrame(frame, False)


#: A part of q of unit norm may be off by this much (rounding).
UNIT = 1e-6


class UnitPart(NamedTuple):
    """A part of ``q`` that must have unit norm: a continuous joint's (cos, sin), a quaternion (x, y, z, w)."""

    joint: str
    start: int  #: its first index in q
    size: int  #: 2 (cos, sin) or 4 (quaternion)

    def norm(self, q: np.ndarray) -> float:
        return float(np.linalg.norm(q[self.start : self.start + self.size]))


#: Joints whose configuration ends in a unit quaternion (x, y, z, w); the others with nq > nv end in a
#: (cos, sin) pair: a continuous joint, a planar one (x, y, cos, sin).
QUATERNION_JOINTS = ("JointModelFreeFlyer", "JointModelSpherical")


def unit_parts(model: pin.Model) -> tuple[UnitPart, ...]:
    """The parts of ``q`` of unit norm, joint by joint: the last four of a free flyer and a spherical joint, the
    last two of a continuous or planar joint."""
    parts = []
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        if joint.nq != joint.nv:
            size = 4 if joint.shortname() in QUATERNION_JOINTS else 2
            parts.append(UnitPart(model.names[joint_id], joint.idx_q + joint.nq - size, size))
    return tuple(parts)


def off_unit(q: np.ndarray, parts: tuple[UnitPart, ...]) -> UnitPart | None:
    """The first of ``parts`` whose norm in ``q`` is off 1 by more than ``UNIT``, or None (a NaN part is not:
    the check of finite values names it)."""
    return next((part for part in parts if abs(part.norm(q) - 1.0) > UNIT), None)


def load_robot(spec: RobotSpec) -> Robot:
    """Load the robot a :class:`RobotSpec` names.

    Raises:
        ConfigError: Unknown example-robot-data name, an unreadable URDF, an
            unknown locked joint (the closest names are listed).
    """
    where = spec.where.kwargs() if spec.where else {}
    if spec.example_robot_data is not None:
        urdf, package_dirs, floating, srdf, posture = _example_robot_data_files(spec.example_robot_data, where)
        name = spec.example_robot_data
    else:
        urdf, package_dirs, floating, srdf, posture = spec.urdf, spec.package_dirs, spec.floating_base, None, None
        name = spec.urdf.stem
    try:
        model = _build_model(urdf, floating)
    except (RuntimeError, ValueError) as error:
        raise ConfigError(
            f"Pinocchio cannot read the URDF {urdf}: {error}",
            expected="a valid URDF",
            **{**where, "key_path": "robot.urdf"},
        ) from None
    q_reference, source = _reference_posture(model, srdf, posture, name)
    robot = Robot(model, q_reference, _mimic_joints(model, urdf), source, urdf, tuple(package_dirs), name, floating)
    return _lock_joints(robot, spec) if spec.locked_joints else robot


#: Fraction of a joint's position range kept between a projected neutral posture and the limit.
_INSIDE = 0.05


def _scalar_limits(model: pin.Model):
    """``(joint name, q index, lower, upper, revolute)`` of every 1-dof joint with a finite position box."""
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        if joint.nq != 1:
            continue
        i = joint.idx_q
        low, high = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
        if abs(low) < 1e300 and abs(high) < 1e300 and low < high:
            yield model.names[joint_id], i, low, high, joint.shortname().startswith("JointModelR")


def _reference_posture(model: pin.Model, srdf: Path | None, posture: str | None, name: str) -> tuple[np.ndarray, str]:
    """The robot's own posture from its SRDF (``posture``, else ``default``), or the neutral one inside the limits.

    A revolute joint's angle outside its limits is turned by whole turns (2 pi rad) into them where
    that is possible (SRDF postures are often written in another range); the neutral posture is
    moved inside the limits by 5% of each joint's range where it lies outside or on them.
    """
    q, source = None, None
    if srdf is not None and srdf.is_file():
        pin.loadReferenceConfigurations(model, str(srdf), False)
        for wanted in dict.fromkeys(p for p in (posture, "default") if p):
            if wanted in model.referenceConfigurations:
                q = model.referenceConfigurations[wanted].copy()
                source = f"example-robot-data's posture {wanted!r} ({srdf.name})"
                break
    project = q is None
    if project:
        q, source = pin.neutral(model), f"neutral configuration of {name}"
    turned, moved, outside = [], [], []
    for joint, i, low, high, revolute in _scalar_limits(model):
        if revolute and not low <= q[i] <= high:
            wrapped = q[i] + 2 * np.pi * np.ceil((low - q[i]) / (2 * np.pi))
            if low <= wrapped <= high:
                q[i] = wrapped
                turned.append(joint)
        if project:
            room = _INSIDE * (high - low)
            inside = min(max(q[i], low + room), high - room)
            if inside != q[i]:
                q[i] = inside
                moved.append(joint)
        elif not low <= q[i] <= high:
            outside.append(joint)
    notes = [
        f"{what}: {', '.join(joints)}"
        for what, joints in (
            ("turned by whole turns into the limits", turned),
            ("moved inside the limits", moved),
            ("outside the limits", outside),
        )
        if joints
    ]
    return q, source + "".join(f"; {note}" for note in notes)


def _build_model(urdf: Path, floating: bool) -> pin.Model:
    """The URDF's model, mimic joints kept, with a free-flyer root if ``floating``."""
    if floating:
        return pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer(), True)
    return pin.buildModelFromUrdf(str(urdf), True)


def _example_robot_data_files(name: str, where: dict):
    from example_robot_data.robots_loader import ROBOTS
    from example_robot_data.utils import getModelPath

    where = {**where, "key_path": "robot.example_robot_data"}
    if name not in ROBOTS:
        close = close_matches(name, ROBOTS)
        raise ConfigError(
            f"example-robot-data has no robot {name!r}",
            expected=f"one of its robots; closest: {', '.join(close) if close else ', '.join(sorted(ROBOTS)[:10])}",
            **where,
        )
    loader = ROBOTS[name]
    if not loader.urdf_filename:
        raise ConfigError(f"example-robot-data robot {name!r} has no URDF", expected="a URDF robot", **where)
    relative = Path(loader.path) / loader.urdf_subpath / loader.urdf_filename
    model_path = Path(loader.model_path or getModelPath(str(relative)))
    srdf = model_path / loader.path / loader.srdf_subpath / loader.srdf_filename if loader.srdf_filename else None
    posture = getattr(loader, "ref_posture", None)
    return model_path / relative, (model_path.parent.parent,), bool(loader.free_flyer), srdf, posture


def _mimic_joints(model: pin.Model, urdf: Path | None) -> tuple[MimicJoint, ...]:
    """The mimic joints of ``model``, with their own limits read from the URDF."""
    if not len(model.mimicking_joints):
        return ()
    limits = {}
    if urdf is not None:
        import yourdfpy

        parsed = yourdfpy.URDF.load(
            str(urdf), load_meshes=False, build_scene_graph=False, build_collision_scene_graph=False
        )
        for joint in parsed.robot.joints:
            if joint.limit is not None:
                lower = joint.limit.lower if joint.limit.lower is not None else -np.inf
                upper = joint.limit.upper if joint.limit.upper is not None else np.inf
                velocity = joint.limit.velocity if joint.limit.velocity else np.inf
                limits[joint.name] = ((float(lower), float(upper)), float(velocity))
    mimics = []
    for mimicking, followed in zip(model.mimicking_joints, model.mimicked_joints, strict=True):
        joint = model.joints[mimicking].extract()
        name = model.names[mimicking]
        position, velocity = limits.get(name, ((-np.inf, np.inf), np.inf))
        mimics.append(MimicJoint(name, int(followed), float(joint.scaling), float(joint.offset), position, velocity))
    return tuple(mimics)


def _lock_joints(robot: Robot, spec: RobotSpec) -> Robot:
    model = robot.model
    q_lock = robot.q_reference.copy()
    ids = []
    for name, value, located in spec.locked_joints:
        joint_id = robot.joint_id(name, located.kwargs())
        joint = model.joints[joint_id]
        if value is not None:
            if joint.nq != 1:
                raise ConfigError(
                    f"joint {name!r} has nq = {joint.nq}; a lock value needs a 1-dof joint",
                    expected="null (lock at the reference posture)",
                    **located.kwargs(),
                )
            q_lock[joint.idx_q] = value
        ids.append(joint_id)
    ids += [m for m, followed in zip(model.mimicking_joints, model.mimicked_joints, strict=True) if followed in ids]
    ids = sorted(set(ids))
    reduced = pin.buildReducedModel(model, ids, q_lock)
    keep = [
        i
        for i in range(model.nq)
        if not any(model.joints[j].idx_q <= i < model.joints[j].idx_q + model.joints[j].nq for j in ids)
    ]
    return replace(
        robot,
        model=reduced,
        q_reference=q_lock[keep],
        mimic_joints=_mimic_joints(reduced, robot.urdf),
        locked_joint_ids=tuple(ids),
        q_lock=q_lock,
    )
