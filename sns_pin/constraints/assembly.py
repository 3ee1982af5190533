r"""One control step's ``J``, ``A``, row values and boxes (velocity or acceleration), from Pinocchio's frames.

A :class:`Plan` (constant for a controller) says where every row comes from:
task rows are rows (0-5: linear x y z, angular x y z) of a task frame's
``LOCAL_WORLD_ALIGNED`` Jacobian; constraint rows are the blocks' rows in
block order, each a :class:`~sns_pin.constraints.block.JointForm` or
:class:`~sns_pin.constraints.block.FrameForm` row. :meth:`Plan.assemble`
evaluates them and the bounds of equations (5)-(7) in one C call
(``sns_pin/constraints/_assembly.c``); where that extension was not built,
the blocks' numpy :meth:`~sns_pin.constraints.block.ConstraintBlock.evaluate`
and :func:`~sns_pin.constraints.bounds.velocity_bounds` (or
:func:`~sns_pin.constraints.bounds.acceleration_bounds`) give the same bits,
but for the null-space damping's shift (:func:`null_shift`: numpy's
pseudo-inverse against C's Gram-Schmidt, the same to rounding).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sns_pin.constraints.block import ConstraintBlock, FrameForm, JointForm, Kinematics, combination
from sns_pin.constraints.bounds import acceleration_bounds, velocity_bounds

try:
    from sns_pin.constraints import _assembly
except ImportError:  # built without a C compiler: numpy assembles
    _assembly = None

#: Whether :meth:`Plan.assemble` runs in C (``False``: the extension was not built at install).
C_ASSEMBLY = _assembly is not None


@dataclass(frozen=True, eq=False)
class Plan:
    """Where the rows of one step's matrices come from; constant for a controller.

    Attributes:
        jacobian_frames: Frames whose Jacobians a step needs: the task frames,
            then :attr:`position_frames`.
        position_frames: Frames whose world positions the constraint rows read.
        task_slot, task_row: For each task row (all levels, stacked), its
            frame (index in ``jacobian_frames``) and its row (0-5) of the Jacobian.
        frame_slot: For each constraint row, its frame (index in
            ``position_frames``), or -1 for a joint row.
        v_index, q_index, gain, offset: The joint rows' forms (zeros elsewhere).
        direction: The frame rows' world directions (zeros elsewhere), (c, 3).
        support: For each of :attr:`jacobian_frames`, which columns of Pinocchio's
            joint Jacobians move it (those of the joints from the root to its parent
            joint), (frames, nv_ext) bool; ``nv_ext`` is ``model.nvExtended``, which
            counts a mimic joint's column too.
        column_velocity: For each column of the joint Jacobians, the velocity
            coordinate that drives it, (nv_ext,) int64: a mimic joint's column
            (which Pinocchio scales already) is driven by the joint it follows;
            ``None`` where ``nv_ext = nv`` (the identity).
        blocks: The blocks, in row order.
    """

    jacobian_frames: tuple[int, ...]
    position_frames: tuple[int, ...]
    task_slot: np.ndarray
    task_row: np.ndarray
    frame_slot: np.ndarray
    v_index: np.ndarray
    q_index: np.ndarray
    gain: np.ndarray
    offset: np.ndarray
    direction: np.ndarray
    support: np.ndarray
    column_velocity: np.ndarray | None
    blocks: tuple[ConstraintBlock, ...]

    @classmethod
    def build(cls, task_rows: list[tuple[int, int]], blocks: tuple[ConstraintBlock, ...], model) -> Plan:
        """The plan of task rows ``(frame id, Jacobian row)`` and constraint blocks on ``model`` (a ``pin.Model``)."""
        task_frames = list(dict.fromkeys(frame for frame, _ in task_rows))
        position_frames = list(
            dict.fromkeys(int(f) for b in blocks if isinstance(b.form, FrameForm) for f in b.form.frame_id)
        )
        jacobian_frames = task_frames + position_frames
        columns = {name: [] for name in ("frame_slot", "v_index", "q_index", "gain", "offset", "direction")}
        for block in blocks:
            form, count = block.form, len(block)
            joint = isinstance(form, JointForm)
            if not joint and not isinstance(form, FrameForm):
                raise TypeError(f"{type(block).__name__}.form: a JointForm or a FrameForm, got {form!r}")
            columns["frame_slot"] += [-1] * count if joint else [position_frames.index(int(f)) for f in form.frame_id]
            for name in ("v_index", "q_index", "gain", "offset"):
                columns[name] += list(getattr(form, name)) if joint else [0] * count
            columns["direction"] += [(0.0, 0.0, 0.0)] * count if joint else [tuple(n) for n in form.direction]
        integers = {name: np.array(columns[name], dtype=np.int64) for name in ("frame_slot", "v_index", "q_index")}
        plan = cls(
            jacobian_frames=tuple(jacobian_frames),
            position_frames=tuple(position_frames),
            task_slot=np.array([jacobian_frames.index(frame) for frame, _ in task_rows], dtype=np.int64),
            task_row=np.array([row for _, row in task_rows], dtype=np.int64),
            **integers,
            gain=np.array(columns["gain"], dtype=float),
            offset=np.array(columns["offset"], dtype=float),
            direction=np.array(columns["direction"], dtype=float).reshape(-1, 3),
            support=np.array([_support(model, f) for f in jacobian_frames], dtype=bool).reshape(-1, model.nvExtended),
            column_velocity=_column_velocity(model),
            blocks=tuple(blocks),
        )
        for value in plan.__dict__.values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        return plan

    @property
    def task_frames(self) -> tuple[int, ...]:
        """The first of :attr:`jacobian_frames`: the task frames, whose positions the acceleration level reads."""
        return self.jacobian_frames[: len(self.jacobian_frames) - len(self.position_frames)]

    def _motion(self, dq: np.ndarray, dJ: np.ndarray, task_translations: list) -> tuple:
        """The C assembly's acceleration arguments: ``dq``, the extended velocity, ``dJ``, the supports, the task
        frames' positions."""
        extended = dq if self.column_velocity is None else dq[self.column_velocity]
        return dq, extended, dJ, self.support, task_translations

    def assemble(
        self,
        jacobians: list,
        translations: list,
        q: np.ndarray,
        T: float,
        limits: np.ndarray,
        motion: tuple[np.ndarray, np.ndarray, list] | None = None,
        damping: tuple[float, float] | None = None,
    ):
        """One step's matrices and boxes, as new arrays; ``None`` when ``q`` (or ``dq``) is not finite.

        Args:
            jacobians: ``LOCAL_WORLD_ALIGNED`` Jacobian (6, nv) of each of :attr:`jacobian_frames`.
            translations: World position (3,) of each of :attr:`position_frames`, m.
            q: Configuration (nq,), float64.
            T: Control period, s.
            limits: The rows' limits, (7, c) (:meth:`RowLimits.as_array`).
            motion: At the acceleration level, ``(dq, dJ, task_translations)``: the joint velocity (nv,);
                Pinocchio's ``data.dJ`` after ``computeJointJacobiansTimeVariation``, the time variation
                (6, nv_ext) of the joints' world Jacobian (at the world origin); the world position (3,) of each of
                :attr:`task_frames`, m. Each frame's drift, its classical acceleration at zero joint
                acceleration, is :func:`frame_drift`: ``getFrameJacobianTimeVariation(..., LOCAL_WORLD_ALIGNED)
                @ dq`` to rounding, without a call per frame.
            damping: At the acceleration level, ``(K_N, tol)``: the boxes returned are those of ``A y`` for
                ``ddq = y + shift``, with ``shift`` the null-space damping :func:`null_shift` gives for
                ``preferred = -K_N dq``, returned last.

        Returns:
            Velocity level: ``(J, A, values, b_min, b_max)``: ``J`` (m, nv); ``A`` (c, nv); the rows' values
            ``a`` (c,) (rad or m; 0 for a joint row without scalar position); the velocity boxes (c,) of
            equations (5)-(7). Acceleration level: ``(J, A, values, row_velocity, row_drift, task_drift, b_min,
            b_max)``, with the rows' velocities ``A dq`` (summed in column order), their drifts ``J̇_r dq`` (0
            for joint rows), the task rows' drifts (m,), and ``b_min``, ``b_max`` the boxes of ``A ddq``: the
            rows' acceleration boxes (:func:`acceleration_bounds`) minus their drifts. With ``damping``, the
            boxes of ``A y`` and then ``shift`` (nv,).
        """
        if _assembly is not None:
            return _assembly.assemble(
                jacobians,
                translations,
                q,
                T,
                self.task_slot,
                self.task_row,
                self.frame_slot,
                self.v_index,
                self.q_index,
                self.gain,
                self.offset,
                self.direction,
                limits,
                *(self._motion(*motion) if motion else ()),
                *(damping or ()),
            )
        return self.assemble_numpy(jacobians, translations, q, T, limits, motion, damping)

    def assemble_numpy(
        self,
        jacobians: list,
        translations: list,
        q: np.ndarray,
        T: float,
        limits: np.ndarray,
        motion: tuple[np.ndarray, np.ndarray, list] | None = None,
        damping: tuple[float, float] | None = None,
    ):
        """:meth:`assemble` in numpy, through the blocks' own :meth:`~ConstraintBlock.evaluate`."""
        if not np.isfinite(q).all() or (motion is not None and not np.isfinite(motion[0]).all()):
            return None
        nv = np.size(jacobians[0]) // 6
        by_frame = {f: np.reshape(J, (6, nv)) for f, J in zip(self.jacobian_frames, jacobians, strict=True)}
        kinematics = Kinematics(q, by_frame, dict(zip(self.position_frames, translations, strict=True)))
        J = np.array([by_frame[self.jacobian_frames[s]][r] for s, r in zip(self.task_slot, self.task_row, strict=True)])
        parts = [block.evaluate(kinematics, nv) for block in self.blocks]
        A = np.concatenate([p[0] for p in parts]) if parts else np.zeros((0, nv))
        values = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0)
        J = J.reshape(-1, nv)
        if motion is None:
            return J, A, values, *velocity_bounds(values, *limits[:4], T, *limits[4:])
        dq, extended, dJ, _, task_translations = self._motion(*motion)
        dJ = np.reshape(dJ, (6, len(extended)), order="F")
        places = [*task_translations, *translations]
        drifts = [
            frame_drift(dJ, support, by_frame[frame], p, dq, extended)
            for frame, support, p in zip(self.jacobian_frames, self.support, places, strict=True)
        ]
        first_position = len(self.jacobian_frames) - len(self.position_frames)
        row_velocity, row_drift = np.zeros(len(values)), np.zeros(len(values))
        for r, (slot, n) in enumerate(zip(self.frame_slot, self.direction, strict=True)):
            for j in range(nv):  # in column order, as _assembly.c sums (A @ dq may not)
                row_velocity[r] += A[r, j] * dq[j]
            if slot >= 0:
                row_drift[r] = combination(n, drifts[first_position + slot][:3])
        task_drift = np.array([drifts[s][r] for s, r in zip(self.task_slot, self.task_row, strict=True)], dtype=float)
        u_min, u_max = acceleration_bounds(values, row_velocity, *limits[:6], T)
        b_min, b_max = u_min - row_drift, u_max - row_drift
        if damping is None:
            return J, A, values, row_velocity, row_drift, task_drift, b_min, b_max
        shift, b_min, b_max = null_shift(J, A, b_min, b_max, -damping[0] * dq, damping[1])
        return J, A, values, row_velocity, row_drift, task_drift, b_min, b_max, shift


def frame_drift(
    dJ: np.ndarray, support: np.ndarray, J: np.ndarray, p: np.ndarray, dq: np.ndarray, extended: np.ndarray
) -> np.ndarray:
    r"""A frame's drift ``J̇_f dq`` (6,): its classical acceleration at zero joint acceleration, linear (m/s^2)
    then angular (rad/s^2), ``LOCAL_WORLD_ALIGNED``.

    With ``α = Σ_{j ∈ S} dJ_j e_j`` the world spatial acceleration (at the world origin) of the frame's joint
    at ``ddq = 0`` (``dJ``: Pinocchio's ``data.dJ``, (6, nv_ext); ``S``: ``support``, the columns of the frame's
    joints; ``e``: ``extended``, each column's joint velocity, :attr:`Plan.column_velocity`),
    ``ω = J_ω dq`` and ``ṗ = J_v dq`` the frame's angular and linear velocity (``J``: its
    ``LOCAL_WORLD_ALIGNED`` Jacobian (6, nv)) and ``p`` its world position (m): the point's velocity is
    ``v_O + ω × p``, so its acceleration is ``α_v + α_ω × p + ω × ṗ``, and the angular one ``α_ω``. The same
    operations in the same order as ``_assembly.c``'s ``drift_into``.
    """
    alpha = np.zeros(6)
    for j in range(len(extended)):  # in column order
        if support[j]:
            alpha = alpha + dJ[:, j] * extended[j]
    velocity = np.zeros(6)
    for j in range(len(dq)):
        velocity = velocity + J[:, j] * dq[j]
    return np.concatenate([alpha[:3] + _cross(alpha[3:], p) + _cross(velocity[3:], velocity[:3]), alpha[3:]])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b``, component by component (as C computes it; ``np.cross`` may round otherwise)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _support(model, frame: int) -> list[bool]:
    """Which columns of ``model``'s joint Jacobians (a ``pin.Model``: ``nvExtended`` of them) move ``frame``:
    those of its parent joint's supporting joints (root to it), a mimic joint's own column included."""
    moving = [False] * model.nvExtended
    for joint in model.supports[model.frames[frame].parentJoint]:
        start, count = model.idx_vExtendeds[joint], model.nvExtendeds[joint]
        moving[start : start + count] = [True] * count
    return moving


def _column_velocity(model) -> np.ndarray | None:
    """For each column of ``model``'s joint Jacobians (``nvExtended``), the velocity coordinate that drives it:
    a joint's own, or for a mimic joint the one of the joint it follows (``idx_v`` gives it; Pinocchio's column
    carries the scaling); ``None`` without mimic joints."""
    if model.nvExtended == model.nv:
        return None
    columns = np.zeros(model.nvExtended, dtype=np.int64)
    for joint in range(1, model.njoints):
        start, count = model.idx_vExtendeds[joint], model.nvExtendeds[joint]
        columns[start : start + count] = np.arange(model.idx_vs[joint], model.idx_vs[joint] + count)
    return columns


def null_shift(J, A, b_min, b_max, preferred, tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(shift, lower, upper)``: ``shift = P preferred`` with ``P`` the projector onto ``null(J)`` (``J``'s rows
    within ``tol`` of the span of the others, relative to the longest, add nothing), and ``b - A shift``: the
    boxes of ``A y`` for ``ddq = y + shift`` (the null-space damping of the acceleration level). In C where built."""
    if _assembly is not None:
        return _assembly.null_shift(J, A, b_min, b_max, preferred, tol)
    shift = preferred - np.linalg.pinv(J, rcond=tol) @ (J @ preferred)
    moved = A @ shift
    return shift, b_min - moved, b_max - moved
