r"""The QP a user would otherwise solve, with daqp, quadprog and proxsuite called directly and through qpsolvers.

.. math::

    \min_{\dot q} \; |J \dot q - \dot x|^2 + \epsilon |\dot q|^2
    \quad \text{s.t.} \quad b_{min} \le A \dot q \le b_{max}

Benchmark-only: these packages come with the ``bench`` extra.
"""

from __future__ import annotations

import numpy as np

EPSILON = 1e-6  # regularisation of the QP
BIG = 1e20  # stands for an infinite bound where a solver wants finite numbers


def qp_matrices(problem):
    J, xdot = problem.J, problem.xdot
    H = J.T @ J + EPSILON * np.eye(J.shape[1])
    f = -J.T @ xdot
    lower = np.where(np.isfinite(problem.b_min), problem.b_min, -BIG)
    upper = np.where(np.isfinite(problem.b_max), problem.b_max, BIG)
    return H, f, np.array(problem.A), lower, upper  # a writable copy: daqp wants one


def daqp_direct(H, f, A, lower, upper):
    import daqp

    x, _, exitflag, _ = daqp.solve(H, f, A, upper, lower)
    return x if exitflag >= 1 else None


def quadprog_direct(H, f, A, lower, upper):
    import quadprog

    C = np.vstack([A, -A]).T
    b = np.concatenate([lower, -upper])
    try:
        return quadprog.solve_qp(H, -f, C, b, 0)[0]
    except ValueError:
        return None


def proxsuite_direct(H, f, A, lower, upper):
    import proxsuite

    result = proxsuite.proxqp.dense.solve(H, f, None, None, A, lower, upper, eps_abs=1e-9)
    return result.x


def qpsolvers_with(solver: str):
    def solve(H, f, A, lower, upper):
        import qpsolvers

        G = np.vstack([A, -A])
        h = np.concatenate([upper, -lower])
        return qpsolvers.solve_qp(H, f, G, h, solver=solver)

    solve.__name__ = f"qpsolvers_{solver}"
    return solve


DIRECT = {"daqp": daqp_direct, "quadprog": quadprog_direct, "proxsuite": proxsuite_direct}
VIA_QPSOLVERS = {f"qpsolvers[{name}]": qpsolvers_with(name) for name in ("daqp", "quadprog", "proxqp")}
