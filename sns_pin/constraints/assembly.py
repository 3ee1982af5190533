r"""One control step's ``J``, ``A``, row positions and velocity boxes, in one compiled pass.

Pinocchio gives the ``LOCAL_WORLD_ALIGNED`` Jacobians of the frames involved,
stacked as ``jacobians`` (6 rows per frame: linear x, y, z, then angular), and
the world positions of the control-point frames, stacked as ``translations``
(3 per frame, m). :class:`Layout` says where each row of ``J`` and ``A`` comes
from; :func:`assemble` copies them out and applies equations (5)-(7)
(:func:`~sns_pin.constraints.bounds.bounds_into`), which in numpy would take a
dozen small calls per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from sns_pin.constraints.bounds import bounds_into
from sns_pin.constraints.rows import ControlPoint, JointRows, RowLimits


@dataclass(frozen=True)
class Layout:
    """Where the rows of one step's matrices come from; constant for a controller.

    Attributes:
        jacobian_frames: Frames whose Jacobians are stacked, task frame first.
        position_frames: Frames whose world positions are stacked.
        arrays: The arguments of :func:`assemble` after ``(jacobians,
            translations, q)``: ``task_source`` (row of the stacked Jacobians
            for each task component), the joint rows' ``v_index``,
            ``q_index`` (-1: no scalar position), ``gain`` and ``offset``,
            ``point_source`` and ``translation_source`` (row of the stacked
            Jacobians and entry of the stacked positions for each point row),
            and the (6, c) ``limits`` in :class:`RowLimits` field order.
    """

    jacobian_frames: tuple[int, ...]
    position_frames: tuple[int, ...]
    arrays: tuple[np.ndarray, ...]

    @classmethod
    def build(
        cls,
        task_frame: int,
        task_rows: np.ndarray,
        joints: JointRows,
        points: tuple[ControlPoint, ...],
        limits: RowLimits,
    ) -> Layout:
        """The layout of a controller: task rows (indices 0-5 of a spatial velocity), joint rows, points."""
        frames = list(dict.fromkeys(p.frame_id for p in points))
        point_source = [6 * (1 + frames.index(p.frame_id)) + axis for p in points for axis in p.axes]
        translation_source = [3 * frames.index(p.frame_id) + axis for p in points for axis in p.axes]
        integers = (task_rows, joints.v_index, joints.q_index)
        arrays = (
            *(np.array(a, dtype=np.int64) for a in integers),
            np.array(joints.gain, dtype=float),
            np.array(joints.offset, dtype=float),
            np.array(point_source, dtype=np.int64),
            np.array(translation_source, dtype=np.int64),
            np.array([getattr(limits, f) for f in RowLimits.__dataclass_fields__], dtype=float),
        )
        for array in arrays:
            array.flags.writeable = False
        return cls((task_frame, *frames), tuple(frames), arrays)


_f1 = nb.types.Array(nb.float64, 1, "C", readonly=True)
_f2 = nb.types.Array(nb.float64, 2, "C", readonly=True)
_i1 = nb.types.Array(nb.int64, 1, "C", readonly=True)
_o1 = nb.types.Array(nb.float64, 1, "C")
_o2 = nb.types.Array(nb.float64, 2, "C")
_SIGNATURE = nb.types.Tuple((_o2, _o2, _o1, _o1, _o1))(
    _f2, _f1, _f1, _i1, _i1, _i1, _f1, _f1, _i1, _i1, _f2, nb.float64
)


# Compiled at import, never inside a control step.
@nb.njit([_SIGNATURE], cache=True, nogil=True, error_model="numpy")
def assemble(
    jacobians,
    translations,
    q,
    task_source,
    v_index,
    q_index,
    gain,
    offset,
    point_source,
    translation_source,
    limits,
    T,
):
    """``(J, A, row_position, b_min, b_max)`` of one step, as new arrays.

    Args:
        jacobians: Stacked frame Jacobians, shape (6 F, nv), m/s or rad/s per joint unit.
        translations: Stacked frame world positions, shape (3 P,), m.
        q: Configuration, shape (nq,).
        task_source, v_index, q_index, gain, offset, point_source,
            translation_source, limits: :attr:`Layout.arrays`.
        T: Control period, s.

    Returns:
        ``J`` (m, nv); ``A`` (c, nv) with the joint rows ``gain e_v`` first;
        the rows' positions (c,) (joint rad or m, point m; 0 for a joint
        without scalar position); the velocity boxes ``b_min``, ``b_max`` (c,).
    """
    nv = jacobians.shape[1]
    joints = v_index.size
    c = joints + point_source.size
    J = np.empty((task_source.size, nv))
    A = np.zeros((c, nv))
    position = np.empty(c)
    for i in range(task_source.size):
        for j in range(nv):
            J[i, j] = jacobians[task_source[i], j]
    for r in range(joints):
        A[r, v_index[r]] = gain[r]
        position[r] = gain[r] * q[q_index[r]] + offset[r] if q_index[r] >= 0 else 0.0
    for p in range(point_source.size):
        for j in range(nv):
            A[joints + p, j] = jacobians[point_source[p], j]
        position[joints + p] = translations[translation_source[p]]
    b_min, b_max = np.empty(c), np.empty(c)
    bounds_into(position, limits[0], limits[1], limits[2], limits[3], limits[4], limits[5], T, b_min, b_max)
    return J, A, position, b_min, b_max
