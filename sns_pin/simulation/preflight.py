"""What ``simulate`` needs, checked before its first step (``sns-pin check`` runs the same).

:func:`preflight` raises a :class:`~sns_pin.ConfigError` for what would stop
or break a run (a start configuration of the wrong length, a continuous
joint's cos/sin pair or a free-flyer's quaternion that is not of unit norm,
a mesh that cannot be found) and returns :class:`Finding` warnings for what
runs but is likely a mistake: a row that starts outside its box (the
recovery policy then moves it back), limits wider or faster than the URDF's,
limits and starts that look like degrees, bounds that look like millimetres,
a long sampling time, a start at a singularity of the task.
"""

from __future__ import annotations

import math
import re
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from sns_pin.config.schema import SimulationSpec
from sns_pin.controller import Controller
from sns_pin.exceptions import ConfigError, SNSPinError
from sns_pin.robot.model import off_unit, unit_parts

#: A sampling time above this (s) is far slower than a control loop.
LONG_PERIOD = 0.1
#: A revolute joint's limit or start beyond this (rad) looks like degrees.
DEGREES = 2 * math.pi + 1e-6
#: A Cartesian bound beyond this (m) from the world origin looks like millimetres.
FAR = 20.0


class Finding(NamedTuple):
    """A warning: where (``file:line: key`` or a row name) and what."""

    where: str
    message: str

    def __str__(self) -> str:
        return f"{self.where}: {self.message}"


def initial_velocity(controller: Controller, spec: SimulationSpec) -> np.ndarray:
    """``dq0`` of the scenario (acceleration level), or rest, checked against the model.

    Raises:
        ConfigError: ``dq0`` has the wrong length.
    """
    nv = controller.model.nv
    if spec.dq0 is None:
        return np.zeros(nv)
    if len(spec.dq0) != nv:
        config = controller.config
        raise ConfigError(
            f"got {len(spec.dq0)} values for a model with nv = {nv}",
            expected=f"a list of {nv} joint velocities (rad/s or m/s), one per entry of dq",
            file=config.file,
            key_path="simulation.dq0",
        )
    return np.array(spec.dq0, dtype=float)


def initial_configuration(controller: Controller, spec: SimulationSpec) -> np.ndarray:
    """``q0`` of the scenario, or the robot's reference posture, checked against the model.

    Raises:
        ConfigError: ``q0`` has the wrong length, or a continuous joint's
            (cos, sin) pair or a free-flyer's or spherical joint's quaternion
            is not of unit norm (the joint and the fix are named).
    """
    model = controller.model
    if spec.q0 is None:
        return controller.robot.q_reference.copy()
    where = spec.where.kwargs() if spec.where else {}
    if len(spec.q0) != model.nq:
        raise ConfigError(
            f"got {len(spec.q0)} values for a model with nq = {model.nq} (nv = {model.nv}){_layout(model)}",
            expected=f"a list of {model.nq} numbers (rad or m)",
            **where,
        )
    q = np.array(spec.q0, dtype=float)
    part = off_unit(q, unit_parts(model))  # q0's values are finite: the reader refuses NaN and infinities
    if part is not None:
        norm, values = part.norm(q), q[part.start : part.start + part.size].tolist()
        if part.size == 2:
            raise ConfigError(
                f"joint {part.joint!r} is continuous: q0[{part.start}:{part.start + 2}] = {values} is its"
                f" (cos, sin) pair, of norm {norm:.6g}",
                expected=f"cos and sin of its angle (for 0.5 rad: {math.cos(0.5):.6f}, {math.sin(0.5):.6f})",
                **where,
            )
        raise ConfigError(
            f"joint {part.joint!r}: its quaternion (x, y, z, w) = {values} has norm {norm:.6g}",
            expected="a unit quaternion, x y z w (identity: 0, 0, 0, 1)",
            **where,
        )
    return q


def _layout(model: pin.Model) -> str:
    """The joints whose configuration is not one number, for a q0 of the wrong length."""
    wide = [f"{model.names[j]} ({model.joints[j].nq})" for j in range(1, model.njoints) if model.joints[j].nq != 1]
    return f"; joints with nq != 1: {', '.join(wide)}" if wide else ""


def preflight(controller: Controller, spec: SimulationSpec | None = None, *, meshes: bool = False) -> list[Finding]:
    """Check a scenario before its first step; the warnings, or a ConfigError.

    Args:
        controller: The configured controller.
        spec: The scenario; default: the config's ``simulation:``.
        meshes: Also load the visual meshes (the animation and the viewer need them).
    """
    from sns_pin.simulation.path import TaskPath

    spec = controller.config.simulation if spec is None else spec
    q0 = initial_configuration(controller, spec)
    dq0 = initial_velocity(controller, spec) if controller.level == "acceleration" else None
    problem = controller.problem(q0, dq0)
    linear = [i for i, c in enumerate("xyz") if c in controller.task_components]
    TaskPath.from_spec(spec, problem.task_position[linear])
    if meshes:
        _meshes(controller)
    findings = []
    findings += _start_outside(controller, problem)
    findings += _implausible(controller, q0 if spec.q0 is not None else None)
    J = problem.J
    sigma = np.linalg.svd(J, compute_uv=False)
    if sigma.size and sigma[-1] <= 1e-6 * max(sigma[0], 1e-300):
        findings.append(
            Finding(
                f"task at the start ({'simulation.q0' if spec.q0 else 'reference posture'})",
                f"the task Jacobian has rank {int(np.sum(sigma > 1e-6 * sigma[0]))} < {J.shape[0]}: the start is"
                " a singularity of the task (it cannot move along every component)",
            )
        )
    return findings


def _meshes(controller: Controller) -> None:
    robot = controller.robot
    try:
        robot.load_visual_model()
    except SNSPinError:
        return  # a model without URDF: nothing to load here
    except (RuntimeError, ValueError, OSError) as error:
        text = str(error)
        match = re.search(r"(package://\S+|\S+\.(?:stl|dae|obj|STL|DAE|OBJ))", text)
        mesh = match.group(1).strip("'\",") if match else text.splitlines()[0]
        spec = controller.config.robot
        package = re.match(r"package://([^/]+)/", mesh)
        folders = (
            f"a folder that holds the folder {package.group(1)!r} (package://{package.group(1)}/... is read as"
            f" <folder>/{package.group(1)}/...)"
            if package
            else "the folders that hold the URDF's package:// folders"
        )
        raise ConfigError(
            f"the mesh {mesh} cannot be found for the animation and the viewer",
            expected=f"robot.package_dirs: {folders} (or sns-pin simulate --no-animation)",
            **{**(spec.where.kwargs() if spec.where else {}), "key_path": "robot.package_dirs"},
        ) from None


def _joint_speeds(controller: Controller) -> tuple[np.ndarray, np.ndarray]:
    """Each joint velocity's box from its joint rows (nv each, rad/s or m/s; infinite where none)."""
    lowest, highest = np.full(controller.model.nv, -np.inf), np.full(controller.model.nv, np.inf)
    for block, block_rows in controller.block_rows():
        if block.kind != "joint":
            continue
        for i, r in enumerate(block_rows):
            if block.form.gain[i] == 1.0:  # a joint's own row (a mimic row bounds the joint it follows, scaled)
                v = int(block.form.v_index[i])
                lowest[v] = max(lowest[v], controller.limits.velocity_min[r])
                highest[v] = min(highest[v], controller.limits.velocity_max[r])
    return lowest, highest


def _start_outside(controller: Controller, problem) -> list[Finding]:
    limits, rows = controller.limits, controller.rows
    a = problem.row_position
    findings = []
    lowest, highest = _joint_speeds(controller)
    for r, name in enumerate(rows.names):
        low = limits.position_min[r] + limits.margin[r]
        high = limits.position_max[r] - limits.margin[r]
        unit, speed_unit = _units(controller, r)
        for beyond, bound, side, back in ((low - a[r], low, "below", "up"), (a[r] - high, high, "above", "down")):
            if beyond > 0:
                speed = limits.velocity_max[r] if back == "up" else -limits.velocity_min[r]
                findings.append(
                    Finding(
                        f"row {name}",
                        f"starts {beyond:.4g} {unit} {side} its bound {bound:.4g} (margin included): the recovery"
                        f" policy moves it back at up to {speed:.4g} {speed_unit} and never further out",
                    )
                )
                if problem.row_velocity is not None:
                    continue  # the acceleration level brakes and turns back at its acceleration box
                # beyond the limit itself the velocity level asks for the speed back to it in one period, at most
                # the row's own limit; the joints' velocity limits may not give that much to this row at all, and
                # then the recovery is paced (sns_pin.solver.recovery)
                outside = (limits.position_min[r] - a[r]) if back == "up" else (a[r] - limits.position_max[r])
                asked = min(outside / controller.sampling_time, speed)
                row = problem.A[r] if back == "up" else -problem.A[r]
                with np.errstate(invalid="ignore"):
                    most = float(np.sum(np.where(row == 0.0, 0.0, np.maximum(row * lowest, row * highest))))
                if asked > 0.0 and most < asked:
                    findings.append(
                        Finding(
                            f"row {name}",
                            f"must move back at {asked:.4g} {speed_unit} at first, and the joints' velocity limits"
                            f" give it at most {most:.4g}: it moves back slower, at the pace the other limits allow"
                            " (the log's recovery), and they all hold",
                        )
                    )
        if problem.row_velocity is not None:  # the acceleration level: dq0 beyond a velocity box brakes first
            v = problem.row_velocity[r]
            excess = max(v - limits.velocity_max[r], limits.velocity_min[r] - v)
            if excess > 0:
                findings.append(
                    Finding(
                        f"row {name}",
                        f"starts at {v:.4g} {speed_unit} (simulation.dq0), {excess:.4g} beyond its velocity box:"
                        " it brakes at full first, and bounds that need more braking than the joints can give"
                        " make steps infeasible",
                    )
                )
    return findings


def _units(controller: Controller, r: int) -> tuple[str, str]:
    """Row ``r``'s position and velocity units: m for a Cartesian row and a prismatic joint, rad for a revolute
    one, ``rad or m`` for other joint rows."""
    model, name = controller.model, controller.rows.names[r]
    if controller.rows.cartesian[r]:
        return "m", "m/s"
    kind = model.joints[model.getJointId(name)].shortname() if model.existJointName(name) else ""
    if kind.startswith("JointModelP"):
        return "m", "m/s"
    if kind.startswith("JointModelR"):
        return "rad", "rad/s"
    return "rad or m", "rad/s or m/s"


def _implausible(controller: Controller, q0: np.ndarray | None) -> list[Finding]:
    """Numbers that run but look like a mistake; ``q0``: the scenario's start, when it gives one (rad or m)."""
    config, model, limits, rows = controller.config, controller.model, controller.limits, controller.rows
    findings = []
    file = str(config.file) if config.file else "config"
    if config.sampling_time > LONG_PERIOD:
        steps = 1 + round(config.simulation.hold / config.sampling_time)
        findings.append(
            Finding(
                f"{file}: sampling_time",
                f"{config.sampling_time:g} s is a long control period (a hold of {config.simulation.hold:g} s is"
                f" {steps} step{'' if steps == 1 else 's'}): is it in s?",
            )
        )
    mimics = {mimic.name for mimic in controller.robot.mimic_joints}  # their URDF limits left the model
    for joints, block_rows in controller.block_rows():
        if joints.kind != "joint":
            continue
        form = joints.form
        for i, (name, r) in enumerate(zip(joints.rows.names, block_rows, strict=True)):
            if name in mimics or form.gain[i] != 1.0 or form.offset[i] != 0.0:
                continue
            unit, speed_unit = _units(controller, r)
            fastest, urdf_speed = (
                max(-limits.velocity_min[r], limits.velocity_max[r]),
                model.velocityLimit[form.v_index[i]],
            )
            if 0.0 < urdf_speed < fastest - 1e-9:
                findings.append(
                    Finding(
                        f"joint {name}",
                        f"velocity limits [{limits.velocity_min[r]:.4g}, {limits.velocity_max[r]:.4g}] {speed_unit}"
                        f" are faster than the URDF's {urdf_speed:.4g}",
                    )
                )
            qi = int(form.q_index[i])
            if qi < 0:
                continue  # no scalar position: a continuous joint, a multi-dof joint's dof
            low, high = limits.position_min[r], limits.position_max[r]
            urdf_low, urdf_high = model.lowerPositionLimit[qi], model.upperPositionLimit[qi]
            if low < urdf_low - 1e-9 or high > urdf_high + 1e-9:
                findings.append(
                    Finding(
                        f"joint {name}",
                        f"position limits [{low:.4g}, {high:.4g}] are wider than the URDF's"
                        f" [{urdf_low:.4g}, {urdf_high:.4g}]",
                    )
                )
            if unit == "rad" and math.isfinite(max(abs(low), abs(high))) and max(abs(low), abs(high)) > DEGREES:
                findings.append(
                    Finding(f"joint {name}", f"limits [{low:.4g}, {high:.4g}] look like degrees: they are in rad")
                )
            start = q0[qi] if q0 is not None else 0.0
            if unit == "rad" and abs(start) > DEGREES:
                findings.append(
                    Finding(f"{file}: simulation.q0", f"{name} starts at {start:g}: degrees? (q0 is in rad)")
                )
    for r in np.flatnonzero(rows.cartesian):
        values = [v for v in (limits.position_min[r], limits.position_max[r]) if math.isfinite(v)]
        if values and max(abs(v) for v in values) > FAR:
            findings.append(
                Finding(
                    f"row {rows.names[r]}",
                    f"bounds [{', '.join(f'{v:g}' for v in values)}] m are more than {FAR:g} m from the world origin:"
                    " millimetres? (they are in m)",
                )
            )
    return findings
