r"""The QP a user would otherwise solve, with daqp, quadprog and proxsuite called directly and through qpsolvers.

.. math::

    \min_{\dot q} \; |J \dot q - \dot x|^2 + \epsilon |\dot q|^2
    \quad \text{s.t.} \quad b_{min} \le A \dot q \le b_{max}

``daqp[bounds]`` is daqp given the joint rows of ``A`` (rows that are exactly
``e_j``) as its simple bounds on ``dq`` and only the other rows as ``A``, the
form daqp's documentation gives for bounds on the variables.

Each solver has a ``prepare`` (from the inputs SNS gets, ``(J, xdot, A,
b_min, b_max)``, to the matrices the solver wants: ``H = J^T J + eps I``,
``f = -J^T xdot`` and its own form of the constraints) and a ``call`` (the
solver alone). ``call(*prepare(problem))`` is the QP path a user takes each
control step; ``call`` alone is the solver's share of it.

Benchmark-only: these packages come with the ``bench`` extra.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import daqp
import numpy as np
import proxsuite
import qpsolvers
import quadprog

EPSILON = 1e-6  # regularisation of the QP
BIG = 1e20  # stands for an infinite bound where a solver wants finite numbers
EPS_ABS = 1e-9  # proxsuite's absolute accuracy, direct and through qpsolvers


class QPSolver(NamedTuple):
    prepare: Callable
    call: Callable  # returns dq, or None when the solver reports a failure


def cost(J, xdot):
    """``H = J^T J + eps I`` and ``f = -J^T xdot``."""
    H = J.T @ J
    H.flat[:: H.shape[0] + 1] += EPSILON
    return H, -(J.T @ xdot)


def _cost(problem):
    return cost(problem.J, problem.xdot)


def finite(bound, sign: float):
    return np.where(np.isfinite(bound), bound, sign * BIG)


def _writable(array):
    return array if array.flags.writeable else array.copy()


def _daqp_prepare(problem):
    H, f = _cost(problem)
    # daqp takes infinite bounds, but wants writable buffers.
    return H, f, _writable(problem.A), _writable(problem.b_max), _writable(problem.b_min)


def _daqp_bounds_prepare(problem):
    """Its time includes finding the joint rows, which a user who knows them would not pay."""
    H, f = _cost(problem)
    A, n = problem.A, problem.A.shape[1]
    joint = (np.count_nonzero(A, axis=1) == 1) & (A.sum(axis=1) == 1.0)
    joints = A[joint].argmax(axis=1)
    upper, lower = np.full(n, np.inf), np.full(n, -np.inf)  # daqp's simple bounds are on dq[0], ..., dq[n - 1]
    if np.bincount(joints, minlength=n).max(initial=0) > 1:  # a joint with two rows: the narrower box
        np.minimum.at(upper, joints, problem.b_max[joint])
        np.maximum.at(lower, joints, problem.b_min[joint])
    else:
        upper[joints], lower[joints] = problem.b_max[joint], problem.b_min[joint]
    general = ~joint
    return (
        H,
        f,
        np.ascontiguousarray(A[general]),
        np.concatenate([upper, problem.b_max[general]]),
        np.concatenate([lower, problem.b_min[general]]),
    )


def _daqp_call(H, f, A, upper, lower):
    x, _, exitflag, _ = daqp.solve(H, f, A, upper, lower)
    return x if exitflag >= 1 else None


def _quadprog_prepare(problem):
    H, f = _cost(problem)
    C = np.vstack([problem.A, -problem.A]).T
    b = np.concatenate([finite(problem.b_min, -1.0), -finite(problem.b_max, 1.0)])
    return H, -f, C, b


def _quadprog_call(H, a, C, b):
    try:
        return quadprog.solve_qp(H, a, C, b, 0)[0]
    except ValueError:
        return None


def _proxsuite_prepare(problem):
    H, f = _cost(problem)
    return H, f, problem.A, finite(problem.b_min, -1.0), finite(problem.b_max, 1.0)


def _proxsuite_call(H, f, A, lower, upper):
    result = proxsuite.proxqp.dense.solve(H, f, None, None, A, lower, upper, eps_abs=EPS_ABS)
    return result.x if result.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED else None


def _qpsolvers_prepare(problem):
    H, f = _cost(problem)
    G = np.vstack([problem.A, -problem.A])
    h = np.concatenate([finite(problem.b_max, 1.0), -finite(problem.b_min, -1.0)])
    return H, f, G, h


def _qpsolvers_call(solver: str):
    options = {"eps_abs": EPS_ABS} if solver == "proxqp" else {}

    def call(H, f, G, h):
        return qpsolvers.solve_qp(H, f, G, h, solver=solver, **options)

    return call


DIRECT = {
    "daqp": QPSolver(_daqp_prepare, _daqp_call),
    "daqp[bounds]": QPSolver(_daqp_bounds_prepare, _daqp_call),
    "quadprog": QPSolver(_quadprog_prepare, _quadprog_call),
    "proxsuite": QPSolver(_proxsuite_prepare, _proxsuite_call),
}
VIA_QPSOLVERS = {
    f"qpsolvers[{name}]": QPSolver(_qpsolvers_prepare, _qpsolvers_call(name)) for name in ("daqp", "quadprog", "proxqp")
}
