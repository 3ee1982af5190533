"""The YAML configuration of a controller, parsed into immutable specs.

Units: lengths in m, angles in rad, time in s; joint quantities in the joint's
own unit (rad for revolute, m for prismatic joints). See README.md for the
full format. Only the structure and values are checked here; names of frames
and joints are checked against the robot model when the controller is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from sns_pin.config.reader import Node, load_yaml

LINEAR = ("x", "y", "z")
ANGULAR = ("wx", "wy", "wz")
#: Largest offset of a control point from its parent frame, m (beyond it, a typo or a unit error).
MAX_OFFSET = 100.0
TOP_LEVEL = (
    "robot",
    "sampling_time",
    "control_level",
    "null_space_damping",
    "singularity_damping",
    "warm_start",
    "task",
    "tasks",
    "joint_limits",
    "control_points",
    "simulation",
)
#: What the controller commands: joint velocities (the paper's SNS) or joint accelerations.
CONTROL_LEVELS = ("velocity", "acceleration")
#: The task gain ``K_p`` when none is given: 1/s at the velocity level, 1/s^2 (the same 50 rad/s) at the other.
DEFAULT_GAIN = {"velocity": 50.0, "acceleration": 2500.0}
#: How long ``sns-pin simulate`` holds the end point when ``hold`` is not given, s.
DEFAULT_HOLD = 1.0
#: ``K_N`` (1/s) when none is given: the self-motion of the acceleration level decays in about 0.5 s.
DEFAULT_NULL_SPACE_DAMPING = 2.0


@dataclass(frozen=True)
class Located:
    """Where a name was written, to locate errors found against the model."""

    file: Path | None
    key_path: str
    line: int | None

    @classmethod
    def of(cls, node: Node) -> Located:
        return cls(node.file, node.key_path, node.line)

    def kwargs(self) -> dict:
        return {"file": self.file, "key_path": self.key_path, "line": self.line}


@dataclass(frozen=True)
class Box:
    """Per-component interval ``[min, max]``; ``-inf``/``+inf`` where unbounded."""

    min: tuple[float, ...]
    max: tuple[float, ...]

    @classmethod
    def unbounded(cls, size: int) -> Box:
        return cls((-math.inf,) * size, (math.inf,) * size)


@dataclass(frozen=True)
class RobotSpec:
    """Which robot to load.

    Attributes:
        urdf: URDF file, or ``None`` when ``example_robot_data`` names the robot.
        example_robot_data: Name of an example-robot-data robot (``panda``, ``ur5``...).
        package_dirs: Folders searched for ``package://`` meshes.
        floating_base: Add a free-flyer root joint (URDF robots only).
        locked_joints: Joints removed from the model, with the value (rad or m)
            they are locked at, ``None`` for the reference posture.
    """

    urdf: Path | None
    example_robot_data: str | None
    package_dirs: tuple[Path, ...] = ()
    floating_base: bool = False
    locked_joints: tuple[tuple[str, float | None, Located], ...] = ()
    where: Located | None = field(default=None, compare=False)


@dataclass(frozen=True)
class PathPoint:
    """A point of the task path, in m: world coordinates, or an offset from the task position at ``q0``."""

    value: tuple[float, ...]
    relative: bool = False


@dataclass(frozen=True)
class PathSpec:
    """A frame task's path: a polyline through ``waypoints`` (m) in ``durations`` (s), with ``orientations``.

    Attributes:
        waypoints: Path points of the task's linear components; none = hold the position at ``q0``.
        durations: One duration (split by segment length) or one per segment, s.
        orientations: The task frame's orientation at each waypoint, a unit quaternion ``(x, y, z, w)``
            (world frame), or ``None`` for its orientation at ``q0``; empty = hold the orientation at ``q0``.
        blend: Ramps from and to rest at the path's ends, s (:class:`SimulationSpec`); 0: none.
        hold: Time the final point is held, s.
    """

    waypoints: tuple[PathPoint, ...] = ()
    durations: tuple[float, ...] = ()
    orientations: tuple[tuple[float, float, float, float] | None, ...] = ()
    blend: float = 0.0
    hold: float = 0.0


@dataclass(frozen=True)
class TaskSpec:
    """One task level: a frame task (a frame's components ``x y z wx wy wz``, world axes) or a posture task
    (joints towards a configuration).

    Attributes:
        frame: The task frame; ``None`` for a posture task.
        components: A frame task's components; a posture task's joints (empty: every joint).
        gain: ``K_p`` per component for ``sns-pin simulate`` (1/s, or 1/s^2 at the acceleration level); ``None``:
            the default (level 1: ``simulation: gain``).
        damping: ``K_d`` per component, 1/s (acceleration level); ``None``: critical, ``2 sqrt(K_p)``.
        posture: A posture task's target configuration (nq,), rad or m; ``None``: the reference posture.
        path: A frame task's path below level 1 (level 1's is ``simulation: path``); ``None``: held at ``q0``.
    """

    frame: str | None
    components: tuple[str, ...]
    gain: tuple[float, ...] | None = None
    damping: tuple[float, ...] | None = None
    posture: tuple[float, ...] | None = None
    path: PathSpec | None = None
    where: Located | None = field(default=None, compare=False)

    @property
    def is_posture(self) -> bool:
        return self.frame is None


@dataclass(frozen=True)
class JointLimitSpec:
    """Limits of one joint (or of all), each ``None`` where the URDF's apply.

    Attributes:
        position: ``[min, max]`` in rad (or m); an end that is ``None`` keeps the URDF's.
        velocity: ``[min, max]`` in rad/s (or m/s); contains 0; ``None`` ends keep the URDF's.
        acceleration: ``[min, max]`` in rad/s^2 (or m/s^2), ``min < 0 < max``; ``None`` = none. The braking
            terms at the velocity level, the hard bounds of the joint's acceleration at the acceleration level.
    """

    position: Box | None = None
    velocity: Box | None = None
    acceleration: Box | None = None
    where: Located | None = field(default=None, compare=False)


@dataclass(frozen=True)
class JointLimitsSpec:
    """``joint_limits``: defaults for every 1-dof joint, per-joint overrides, a margin (rad or m)."""

    all: JointLimitSpec = JointLimitSpec()
    joints: tuple[tuple[str, JointLimitSpec], ...] = ()
    margin: float = 0.0
    where: Located | None = field(default=None, compare=False)


@dataclass(frozen=True)
class HalfSpaceSpec:
    """A half-space ``min <= n . p <= max`` of a control point's world position ``p`` (m).

    Attributes:
        name: Name of the row (rows read ``point.name``): ``plane0``, ``plane1``... unless given.
        normal: Unit normal ``n`` in the world frame (normalised by the reader).
        min, max: Bounds of ``n . p`` in m; ``-inf`` / ``+inf`` where not given.
        velocity: Velocity box of ``n . dp/dt`` in m/s (one component); contains 0.
        acceleration: Acceleration box of ``n . d²p/dt²`` in m/s^2 (one component), or ``None``.
        margin: Distance in m kept from the bounds.
    """

    name: str
    normal: tuple[float, float, float]
    min: float
    max: float
    velocity: Box
    acceleration: Box | None = None
    margin: float = 0.0
    where: Located | None = field(default=None, compare=False)


@dataclass(frozen=True)
class ControlPointSpec:
    """A point on the robot body whose world position is boxed.

    Attributes:
        name: Name of the control point (rows read ``name.y``).
        frame: Existing frame of the model, or ``None`` when ``parent`` is given.
        parent: Parent frame of a new frame placed at ``xyz`` (m), ``rpy`` (rad).
        components: Selected world axes among ``x y z`` (d_i = 0 to 3; 0 when only half-spaces are given).
        position: Position box in m, world frame.
        velocity: Velocity box in m/s, world frame; contains 0.
        acceleration: Acceleration box per component in m/s^2, world frame, ``min < 0 < max``; or ``None``.
        margin: Distance in m kept from the position box (linearisation margin).
        half_spaces: Planes the point is kept on one side of.
    """

    name: str
    frame: str | None
    parent: str | None
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    components: tuple[str, ...]
    position: Box
    velocity: Box
    acceleration: Box | None = None
    margin: float = 0.0
    half_spaces: tuple[HalfSpaceSpec, ...] = ()
    where: Located | None = field(default=None, compare=False)


@dataclass(frozen=True)
class SimulationSpec:
    """The closed-loop scenario of ``simulation:``.

    The path is a polyline through ``waypoints`` (the task's linear
    components, m) run at constant speed on each segment in ``durations``
    (s), then held for ``hold`` s. Angular task components follow
    ``orientations`` (one per waypoint, slerp on each segment, world frame),
    else hold the orientation at ``q0``.

    Attributes:
        q0: Initial configuration (nq,), rad or m; ``None`` = the robot's reference posture.
        gain: ``K_p`` per task component (diagonal), 1/s at the velocity level, 1/s^2 at the acceleration
            level; one value = the same for all.
        damping: ``K_d`` per task component, 1/s (acceleration level only); ``None`` = critical damping,
            ``2 sqrt(K_p)``.
        dq0: Initial joint velocity (nv,), rad/s or m/s (acceleration level only); ``None`` = at rest.
        waypoints: Path points; none = hold the task position at ``q0``.
        durations: Duration of each path segment, s.
        hold: Time the final point is held, s.
        orientations: The task frame's orientation at each waypoint, a unit
            quaternion ``(x, y, z, w)`` (world frame), or ``None`` for its
            orientation at ``q0``; empty = hold the orientation at ``q0``.
        blend: s: the path starts from rest and ends at rest, its progress
            accelerating to the segments' speeds and braking from them at a
            constant rate over ``blend`` s at each end (a trapezoidal time
            law over the whole path, ``blend`` s longer); 0 = it starts and
            stops at full speed.
    """

    q0: tuple[float, ...] | None = None
    gain: tuple[float, ...] = (DEFAULT_GAIN["velocity"],)
    damping: tuple[float, ...] | None = None
    dq0: tuple[float, ...] | None = None
    waypoints: tuple[PathPoint, ...] = ()
    durations: tuple[float, ...] = ()
    hold: float = DEFAULT_HOLD
    orientations: tuple[tuple[float, float, float, float] | None, ...] = ()
    blend: float = 0.0
    where: Located | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Config:
    """A whole controller configuration.

    Attributes:
        file: The YAML file it came from, or ``None``.
        robot: Which robot.
        sampling_time: Control period ``T`` in s.
        control_level: ``velocity`` (the controller commands ``dq``) or ``acceleration`` (``ddq``; every
            bounded row then needs an acceleration box).
        null_space_damping: ``K_N`` in 1/s (acceleration level; 0 at the velocity level): ``ddq`` is the one
            nearest ``-K_N dq`` in the null space of the task, so that self-motion does not build up.
        singularity_damping: ``SNSOptions.damping`` of the controller (0: none): near an algorithmic
            singularity the task's direction gives way to a bounded damping instead of joints reversing at
            full speed.
        warm_start: Whether each step starts from the previous step's saturation set (one task level):
            ``solve(..., start=previous)``, kept where it still serves.
        tasks: The task levels, highest priority first (``task:`` is a one-level ``tasks:``).
        joint_limits: Joint limits (default: the URDF's).
        control_points: The Cartesian control points.
        simulation: The closed-loop scenario (default: hold the start for 1 s).
    """

    file: Path | None
    robot: RobotSpec
    sampling_time: float
    tasks: tuple[TaskSpec, ...]
    joint_limits: JointLimitsSpec
    control_points: tuple[ControlPointSpec, ...]
    simulation: SimulationSpec = SimulationSpec()
    control_level: str = "velocity"
    null_space_damping: float = 0.0
    singularity_damping: float = 0.0
    warm_start: bool = False

    @property
    def task(self) -> TaskSpec:
        """The first (highest-priority) task level."""
        return self.tasks[0]


def load_config(path: str | Path) -> Config:
    """Read and validate a configuration file.

    Raises:
        ConfigError: With file, key path, line and what was expected.
    """
    return parse_config(load_yaml(path))


def parse_config(root: Node) -> Config:
    """Validate the root node of a configuration document."""
    keys = root.mapping(TOP_LEVEL, required=("robot", "sampling_time"))
    control_points = (
        tuple(_control_point(node) for node in keys["control_points"].sequence("control points"))
        if "control_points" in keys
        else ()
    )
    names = [cp.name for cp in control_points]
    for index, name in enumerate(names):
        if name in names[:index]:
            node = keys["control_points"].sequence("control points")[index]
            raise node.error(f"duplicate control point name {name!r}", expected="unique names")
    if ("task" in keys) == ("tasks" in keys):
        raise root.error(
            "exactly one of 'task' and 'tasks' is needed",
            expected="'task: {frame, components}', or 'tasks:' a list of them, highest priority first",
        )
    level = keys["control_level"].string(choices=CONTROL_LEVELS) if "control_level" in keys else "velocity"
    period = keys["sampling_time"].number(positive=True, unit="s")
    if "task" in keys:
        tasks_node, tasks = keys["task"], (_task(keys["task"], level, first=True, period=period),)
    else:
        tasks_node = keys["tasks"]
        items = tasks_node.sequence("task levels")
        tasks = tuple(_task(item, level, first=index == 0, period=period) for index, item in enumerate(items))
        if not tasks:
            raise tasks_node.error("got no task level", expected="at least one task level")
    task = tasks[0]
    null_space_damping = DEFAULT_NULL_SPACE_DAMPING if level == "acceleration" else 0.0
    if "null_space_damping" in keys:
        if level != "acceleration":
            raise keys["null_space_damping"].error(
                "'null_space_damping' applies at the acceleration level", expected="'control_level: acceleration'"
            )
        null_space_damping = keys["null_space_damping"].number(nonnegative=True, unit="1/s")
    singularity_damping = 0.0
    if "singularity_damping" in keys:
        singularity_damping = keys["singularity_damping"].number(nonnegative=True)
        if not singularity_damping < 1.0:
            raise keys["singularity_damping"].error(
                f"got {singularity_damping}", expected="a number in [0, 1), a share of J's largest singular value"
            )
    warm_start = keys["warm_start"].boolean() if "warm_start" in keys else False
    if warm_start and len(tasks) > 1:
        raise keys["warm_start"].error(
            "'warm_start' applies to one task level", expected="'warm_start: false' with 'tasks:' of several levels"
        )
    if warm_start and singularity_damping > 0.0:
        raise keys["warm_start"].error(
            "'warm_start' is never tried with 'singularity_damping' (a warm answer is not damped)",
            expected="one of the two",
        )
    simulation = (
        _simulation(keys["simulation"], task, level, period)
        if "simulation" in keys
        else SimulationSpec(gain=(DEFAULT_GAIN[level],))
    )
    for key in ("gain", "damping"):  # level 1's feedback: its own, or simulation's (the one-level form)
        if getattr(task, key) is None:
            continue
        if "simulation" in keys and isinstance(keys["simulation"].value, dict) and key in keys["simulation"].value:
            raise tasks_node.error(
                f"level 1's {key!r} is given twice", expected=f"'{key}' in the first task or in 'simulation', not both"
            )
        simulation = replace(simulation, **{key: getattr(task, key)})
    return Config(
        file=root.file,
        robot=_robot(keys["robot"]),
        sampling_time=period,
        tasks=tasks,
        joint_limits=_joint_limits(keys["joint_limits"]) if "joint_limits" in keys else JointLimitsSpec(),
        control_points=control_points,
        simulation=simulation,
        control_level=level,
        null_space_damping=null_space_damping,
        singularity_damping=singularity_damping,
        warm_start=warm_start,
    )


def _robot(node: Node) -> RobotSpec:
    keys = node.mapping(("urdf", "example_robot_data", "package_dirs", "floating_base", "locked_joints"))
    if ("urdf" in keys) == ("example_robot_data" in keys):
        raise node.error("exactly one robot source is needed", expected="either 'urdf' or 'example_robot_data'")
    if "example_robot_data" in keys and ("package_dirs" in keys or "floating_base" in keys):
        extra = next(k for k in ("package_dirs", "floating_base") if k in keys)
        raise keys[extra].error(f"{extra!r} applies to 'urdf' robots only", expected="no such key here")
    locked = ()
    if "locked_joints" in keys:
        locked_node = keys["locked_joints"]
        if isinstance(locked_node.value, list):
            locked = tuple((item.string(), None, Located.of(item)) for item in locked_node.sequence("joint names"))
        else:
            entries = locked_node.named_mapping("a list of joint names, or a mapping of joint names to values")
            locked = tuple(
                (name, None if item.value is None else item.number(unit="rad or m"), Located.of(item))
                for name, item in entries.items()
            )
    return RobotSpec(
        urdf=keys["urdf"].path_value(what="URDF file") if "urdf" in keys else None,
        example_robot_data=keys["example_robot_data"].string() if "example_robot_data" in keys else None,
        package_dirs=tuple(item.path_value(what="folder") for item in keys["package_dirs"].sequence("folders"))
        if "package_dirs" in keys
        else (),
        floating_base=keys["floating_base"].boolean() if "floating_base" in keys else False,
        locked_joints=locked,
        where=Located.of(node),
    )


def _components(node: Node, allowed: tuple[str, ...]) -> tuple[str, ...]:
    items = node.sequence(f"components among {' '.join(allowed)}")
    components = tuple(item.string(choices=allowed) for item in items)
    if not components or len(set(components)) != len(components):
        raise node.error(
            f"got {list(components)}", expected=f"a non-empty list of distinct components among {' '.join(allowed)}"
        )
    return components


def _task(node: Node, level: str, *, first: bool, period: float) -> TaskSpec:
    """A frame task ``{frame, components, gain, damping, path}`` or a posture task ``{posture: {...}}``."""
    if isinstance(node.value, dict) and "posture" in node.value:
        if first:
            raise node.error("the first task level is a posture task", expected="a frame task at level 1")
        return _posture_task(node, level)
    keys = node.mapping(("frame", "components", "gain", "damping", "path"), required=("frame", "components"))
    components = _components(keys["components"], LINEAR + ANGULAR)
    if "path" in keys and first:
        raise keys["path"].error("level 1's path is 'simulation: path'", expected="no 'path' in the first level")
    path = PathSpec(*_path(keys["path"], components, period)) if "path" in keys else None  # _path has waypoints
    return TaskSpec(
        frame=keys["frame"].string(),
        components=components,
        **_gains(keys, len(components), level),
        path=path,
        where=Located.of(keys["frame"]),
    )


def _posture_task(node: Node, level: str) -> TaskSpec:
    """``{posture: {q: [...] | reference, joints: [...], gain, damping}}``: the joints towards ``q``."""
    outer = node.mapping(("posture",), required=("posture",))
    keys = outer["posture"].mapping(("q", "joints", "gain", "damping"))
    posture = None
    if "q" in keys and keys["q"].value != "reference":
        posture = tuple(item.number(unit="rad or m") for item in keys["q"].sequence("numbers, or 'reference'"))
    joints = ()
    if "joints" in keys:
        joints = tuple(item.string() for item in keys["joints"].sequence("joint names"))
        if not joints or len(set(joints)) != len(joints):
            raise keys["joints"].error(f"got {list(joints)}", expected="a non-empty list of distinct joint names")
    return TaskSpec(
        frame=None,
        components=joints,
        **_gains(keys, len(joints) or None, level),
        posture=posture,
        where=Located.of(keys.get("q", outer["posture"])),
    )


def _gains(keys: dict, size: int | None, level: str) -> dict:
    """``gain`` (``K_p``) and ``damping`` (``K_d``, acceleration level) of a task, one value or one per
    component (``size``; ``None``: a posture over every joint, one value)."""
    unit = "1/s^2" if level == "acceleration" else "1/s"
    gains = {"gain": None, "damping": None}
    if "damping" in keys and level != "acceleration":
        raise keys["damping"].error(
            "'damping' applies at the acceleration level", expected="'control_level: acceleration'"
        )
    for key, key_unit in (("gain", unit), ("damping", "1/s")):
        if key in keys:
            node = keys[key]
            gains[key] = (
                node.numbers(size, unit=key_unit, what="one per task component")
                if size
                else (node.number(unit=key_unit),)
            )
            if any(g <= 0 for g in gains[key]):
                raise node.error(f"got {list(gains[key])}", expected=f"positive gains in {key_unit}")
    return gains


def _box(node: Node, size: int, unit: str, what: str, *, symmetric_number: bool = False, keep: bool = False) -> Box:
    """A ``{min, max}`` mapping (either may be omitted); a positive number means ``[-v, v]``.

    An omitted end is unbounded, or ``None`` with ``keep`` (the URDF's value applies).
    """
    if symmetric_number and not isinstance(node.value, dict):
        if isinstance(node.value, list):
            values = node.numbers(size, unit=unit, what=what)
            if any(v <= 0 for v in values):
                raise node.error(f"got {list(values)}", expected=f"positive numbers in {unit} (a symmetric box)")
        else:
            values = (node.number(positive=True, unit=unit),) * size
        return Box(tuple(-v for v in values), values)
    keys = node.mapping(("min", "max"))
    low = keys["min"].numbers(size, unit=unit, what=what) if "min" in keys else (None if keep else -math.inf,) * size
    high = keys["max"].numbers(size, unit=unit, what=what) if "max" in keys else (None if keep else math.inf,) * size
    for low_i, high_i in zip(low, high, strict=True):
        if low_i is not None and high_i is not None and low_i > high_i:
            raise node.error(f"min > max ({low_i:g} > {high_i:g})", expected="min <= max")
    return Box(low, high)


def _velocity_box(node: Node, size: int, unit: str, what: str, keep: bool = False) -> Box:
    box = _box(node, size, unit, what, symmetric_number=True, keep=keep)
    if any((low or 0) > 0 or (high or 0) < 0 for low, high in zip(box.min, box.max, strict=True)):
        raise node.error(
            f"the box [{', '.join(map(str, box.min))}] .. [{', '.join(map(str, box.max))}] excludes 0",
            expected="min <= 0 <= max, so that stopping is always allowed",
        )
    return box


def _acceleration_box(node: Node, size: int, unit: str, what: str, keep: bool = False) -> Box:
    """An acceleration box: a positive number ``a`` (``[-a, a]``), a list of them, or ``{min, max}`` around 0.

    An end left out of ``{min, max}`` is unbounded, or ``None`` with ``keep`` (a joint's override: the end
    of ``all:`` applies)."""
    box = _box(node, size, unit, what, symmetric_number=True, keep=keep)
    ends = zip(box.min, box.max, strict=True)
    if any(not ((low is None or low < 0.0) and (high is None or high > 0.0)) for low, high in ends):
        raise node.error(
            f"the box [{', '.join(map(str, box.min))}] .. [{', '.join(map(str, box.max))}] does not hold 0 inside",
            expected=f"min < 0 < max in {unit}, so that the row can brake either way",
        )
    return box


def _joint_limit(node: Node) -> JointLimitSpec:
    keys = node.mapping(("position", "velocity", "acceleration"))
    return JointLimitSpec(
        position=_box(keys["position"], 1, "rad or m", "one joint", keep=True) if "position" in keys else None,
        velocity=_velocity_box(keys["velocity"], 1, "rad/s or m/s", "one joint", keep=True)
        if "velocity" in keys
        else None,
        acceleration=_acceleration_box(keys["acceleration"], 1, "rad/s^2 or m/s^2", "one joint", keep=True)
        if "acceleration" in keys
        else None,
        where=Located.of(node),
    )


def _joint_limits(node: Node) -> JointLimitsSpec:
    keys = node.mapping(("all", "joints", "margin"))
    joints = ()
    if "joints" in keys:
        joint_nodes = keys["joints"].named_mapping("a mapping of joint names to limits")
        joints = tuple((name, _joint_limit(item)) for name, item in joint_nodes.items())
    return JointLimitsSpec(
        all=_joint_limit(keys["all"]) if "all" in keys else JointLimitSpec(),
        joints=joints,
        margin=keys["margin"].number(nonnegative=True, unit="rad or m") if "margin" in keys else 0.0,
        where=Located.of(keys.get("margin", node)),
    )


def _control_point(node: Node) -> ControlPointSpec:
    keys = node.mapping(
        (
            "name",
            "frame",
            "parent",
            "offset",
            "components",
            "position",
            "velocity",
            "acceleration",
            "margin",
            "half_spaces",
        ),
    )
    if "components" not in keys and "half_spaces" not in keys:
        raise node.error(
            "a control point needs 'components' or 'half_spaces'",
            expected="'components: [x, y, z]' (world-axis boxes) and/or 'half_spaces: [{normal, min}]'",
        )
    if "components" not in keys and "position" in keys:
        raise keys["position"].error("'position' boxes the components", expected="'components' beside 'position'")
    if ("frame" in keys) == ("parent" in keys):
        raise node.error(
            "a control point needs exactly one of 'frame' and 'parent'",
            expected="'frame: NAME' for an existing frame, or 'parent: NAME' with 'offset'",
        )
    if "offset" in keys and "parent" not in keys:
        raise keys["offset"].error("'offset' needs 'parent'", expected="'parent: NAME' beside 'offset'")
    named = keys["name"] if "name" in keys else keys.get("frame")
    if named is not None and "." in named.string():
        raise named.error(
            f"the point's name {named.string()!r} holds a '.': its rows are named NAME.x, NAME.y, ...",
            expected="a name without '.'" + ("" if "name" in keys else " ('name:' beside the frame)"),
        )
    xyz, rpy = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    if "offset" in keys:
        offset = keys["offset"].mapping(("xyz", "rpy"))
        if "xyz" in offset:
            xyz = _exact_list(offset["xyz"], 3, "m")
            if max(abs(v) for v in xyz) > MAX_OFFSET:
                raise offset["xyz"].error(
                    f"got {list(xyz)}", expected=f"an offset within {MAX_OFFSET:g} m of the parent"
                )
        if "rpy" in offset:
            rpy = _exact_list(offset["rpy"], 3, "rad")
    frame_node = keys.get("frame") or keys["parent"]
    components = _components(keys["components"], LINEAR) if "components" in keys else ()
    size = len(components) or 1  # without components, velocity and acceleration are one value
    what = f"one per component {' '.join(components)}" if components else "one value, for the half-spaces"
    position = _box(keys["position"], size, "m", what) if "position" in keys else Box.unbounded(len(components))
    margin = keys["margin"].number(nonnegative=True, unit="m") if "margin" in keys else 0.0
    for low, high in zip(position.min, position.max, strict=True):
        if high - low < 2 * margin:
            raise keys["margin"].error(
                f"a margin of {margin:g} m empties the position box [{low:g}, {high:g}]",
                expected="a margin below half the box width",
            )
    acceleration = _acceleration_box(keys["acceleration"], size, "m/s^2", what) if "acceleration" in keys else None
    velocity = _velocity_box(keys["velocity"], size, "m/s", what) if "velocity" in keys else Box.unbounded(size)
    planes = keys["half_spaces"].sequence("half-spaces") if "half_spaces" in keys else []
    half_spaces = tuple(_half_space(plane, index, velocity, acceleration, margin) for index, plane in enumerate(planes))
    names = [plane.name for plane in half_spaces]
    for index, name in enumerate(names):
        if name in names[:index] or name in components:
            raise planes[index].error(f"duplicate row name {name!r}", expected="names unique among the point's rows")
    return ControlPointSpec(
        name=keys["name"].string() if "name" in keys else frame_node.string(),
        frame=keys["frame"].string() if "frame" in keys else None,
        parent=keys["parent"].string() if "parent" in keys else None,
        xyz=xyz,
        rpy=rpy,
        components=components,
        position=position,
        velocity=velocity if components else Box.unbounded(0),
        acceleration=acceleration if components else None,
        margin=margin,
        half_spaces=half_spaces,
        where=Located.of(frame_node),
    )


def _uniform(values: tuple[float, ...], key: str, plane: Node) -> float:
    """The point's value of ``key`` when it is the same on every component, for a half-space without its own."""
    if len(set(values)) > 1:
        raise plane.error(
            f"the point's {key} differs between its components ({list(values)})",
            expected=f"'{key}' in the half-space itself",
        )
    return values[0]


def _half_space(node: Node, index: int, velocity: Box, acceleration, margin: float) -> HalfSpaceSpec:
    """One entry of ``half_spaces``; velocity, acceleration and margin default to the point's."""
    keys = node.mapping(("name", "normal", "min", "max", "velocity", "acceleration", "margin"), required=("normal",))
    normal = _exact_list(keys["normal"], 3, "(direction, world frame)")
    length = math.sqrt(sum(n * n for n in normal))
    if not length > 1e-9 or not math.isfinite(length):
        raise keys["normal"].error(f"got {list(normal)}", expected="a non-zero finite normal vector (world frame)")
    if "min" not in keys and "max" not in keys:
        raise node.error("a half-space needs a bound", expected="'min' and/or 'max' of n . p, in m")
    low = keys["min"].number(unit="m") if "min" in keys else -math.inf
    high = keys["max"].number(unit="m") if "max" in keys else math.inf
    if low > high:
        raise node.error(f"min > max ({low:g} > {high:g})", expected="min <= max")
    own_margin = keys["margin"].number(nonnegative=True, unit="m") if "margin" in keys else margin
    if high - low < 2 * own_margin:
        raise keys.get("margin", node).error(
            f"a margin of {own_margin:g} m empties the half-space slab [{low:g}, {high:g}]",
            expected="a margin below half the slab width",
        )
    if "velocity" in keys:
        own_velocity = _velocity_box(keys["velocity"], 1, "m/s", "one value")
    else:
        low_v = _uniform(velocity.min, "velocity", node)
        high_v = _uniform(velocity.max, "velocity", node)
        own_velocity = Box((low_v,), (high_v,))
    if "acceleration" in keys:
        own_acceleration = _acceleration_box(keys["acceleration"], 1, "m/s^2", "one value")
    elif acceleration is None:
        own_acceleration = None
    else:
        low_a = _uniform(acceleration.min, "acceleration", node)
        own_acceleration = Box((low_a,), (_uniform(acceleration.max, "acceleration", node),))
    return HalfSpaceSpec(
        name=keys["name"].string() if "name" in keys else f"plane{index}",
        normal=tuple(n / length for n in normal),
        min=low,
        max=high,
        velocity=own_velocity,
        acceleration=own_acceleration,
        margin=own_margin,
        where=Located.of(node),
    )


def _exact_list(node: Node, length: int, unit: str) -> tuple[float, ...]:
    if not isinstance(node.value, list) or len(node.value) != length:
        got = f"a list of {len(node.value)}" if isinstance(node.value, list) else repr(node.value)
        raise node.error(f"got {got}", expected=f"a list of {length} numbers in {unit}")
    return node.numbers(length, unit=unit)


def _path_point(node: Node, size: int) -> PathPoint:
    if isinstance(node.value, dict):
        keys = node.mapping(("relative",), required=("relative",))
        return PathPoint(_exact_list(keys["relative"], size, "m"), relative=True)
    return PathPoint(_exact_list(node, size, "m"))


def _simulation(node: Node, task: TaskSpec, level: str, period: float) -> SimulationSpec:
    keys = node.mapping(("q0", "dq0", "gain", "damping", "path", "hold"))
    for key in ("dq0", "damping"):
        if key in keys and level != "acceleration":
            raise keys[key].error(
                f"{key!r} applies at the acceleration level", expected="'control_level: acceleration'"
            )
    waypoints, durations, orientations, blend = (
        _path(keys["path"], task.components, period) if "path" in keys else ((), (), (), 0.0)
    )
    gains = _gains(keys, len(task.components), level)
    return SimulationSpec(
        q0=tuple(item.number(unit="rad or m") for item in keys["q0"].sequence("numbers")) if "q0" in keys else None,
        gain=gains["gain"] or (DEFAULT_GAIN[level],),
        damping=gains["damping"],
        dq0=tuple(item.number(unit="rad/s or m/s") for item in keys["dq0"].sequence("numbers"))
        if "dq0" in keys
        else None,
        waypoints=waypoints,
        durations=durations,
        hold=keys["hold"].number(nonnegative=True, unit="s") if "hold" in keys else DEFAULT_HOLD,
        orientations=orientations,
        blend=blend,
        where=Located.of(keys.get("q0", node)),
    )


def _path(node: Node, components: tuple[str, ...], period: float) -> tuple[tuple, tuple, tuple, float]:
    """``(waypoints, durations, orientations, blend)`` of a ``path:`` for a task of these components, run at the
    control period ``period`` (s)."""
    size = sum(c in LINEAR for c in components)
    path = node.mapping(("start", "end", "waypoints", "duration", "durations", "orientations", "blend"))
    if ("waypoints" in path) == ("start" in path or "end" in path):
        raise node.error("a path is either 'start' and 'end' or 'waypoints'", expected="one of the two")
    if "waypoints" in path:
        points = path["waypoints"].sequence("points")
        if len(points) < 2:
            raise path["waypoints"].error(f"got {len(points)} point(s)", expected="at least 2 waypoints")
    else:
        for key in ("start", "end"):
            if key not in path:
                raise node.error(f"missing key {key!r}", expected="both 'start' and 'end'")
        points = [path["start"], path["end"]]
    waypoints = tuple(_path_point(point, size) for point in points)
    if ("duration" in path) == ("durations" in path):
        raise node.error(
            "the path needs exactly one of 'duration' and 'durations'",
            expected="'duration' (s, split by length) or 'durations' (s, per segment)",
        )
    if "duration" in path:
        durations = (path["duration"].number(positive=True, unit="s"),)
    else:
        durations = _exact_list(path["durations"], len(waypoints) - 1, "s")
        if any(d <= 0 for d in durations):
            raise path["durations"].error(f"got {list(durations)}", expected="positive durations in s")
    orientations = _orientations(path["orientations"], len(waypoints), components) if "orientations" in path else ()
    blend = path["blend"].number(nonnegative=True, unit="s") if "blend" in path else 0.0
    if not (blend == 0.0 or period <= blend <= sum(durations)):
        raise path["blend"].error(
            f"got {blend} s for a path of {sum(durations)} s at T = {period} s",
            expected="0, or from the control period to the path's duration, s",
        )
    return waypoints, durations, orientations, blend


def _orientations(node: Node, count: int, components: tuple[str, ...]) -> tuple:
    """One orientation per waypoint: ``start``, ``{rpy: [r, p, y]}`` (rad) or ``{quaternion: [x, y, z, w]}``."""
    if not any(c in ANGULAR for c in components):
        raise node.error(
            "orientations need an angular task", expected="task components among wx wy wz (or no 'orientations')"
        )
    items = node.sequence("orientations, one per waypoint")
    if len(items) != count:
        raise node.error(f"got {len(items)} orientations for {count} waypoints", expected=f"{count}, one per waypoint")
    orientations = []
    for item in items:
        if item.value == "start":
            orientations.append(None)
            continue
        if not isinstance(item.value, dict):
            raise item.error(
                f"got {item.value!r}", expected="'start', {rpy: [roll, pitch, yaw]} (rad) or {quaternion: [x, y, z, w]}"
            )
        keys = item.mapping(("rpy", "quaternion"))
        if len(keys) != 1:
            raise item.error("one form per orientation", expected="either 'rpy' or 'quaternion'")
        if "rpy" in keys:
            orientations.append(_quaternion_of_rpy(*_exact_list(keys["rpy"], 3, "rad")))
        else:
            x, y, z, w = _exact_list(keys["quaternion"], 4, "(x, y, z, w)")
            norm = math.sqrt(x * x + y * y + z * z + w * w)
            if not norm > 1e-9:
                raise keys["quaternion"].error("a zero quaternion", expected="a non-zero quaternion x y z w")
            orientations.append((x / norm, y / norm, z / norm, w / norm))
    return tuple(orientations)


def _quaternion_of_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (fixed world axes, as URDF's rpy)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )
