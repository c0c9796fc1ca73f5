"""Independent solvers for the allocation tests: an LP (HiGHS) and a QP (quadprog).

They know nothing of dp_core's facets, slabs or DAQP, so agreement with them
checks the closed forms rather than restating them.
"""

from __future__ import annotations

import highspy
import numpy as np
import quadprog


def lp_direct_alpha(B, L, U, tau) -> tuple[float, np.ndarray]:
    """``max alpha`` s.t. ``B u = alpha tau``, ``L <= u <= U``, ``0 <= alpha <= 1``; returns ``(alpha, u)``."""
    B = np.asarray(B, dtype=float)
    n = B.shape[1]
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("primal_feasibility_tolerance", 1e-10)
    h.setOptionValue("dual_feasibility_tolerance", 1e-10)
    lp = highspy.HighsLp()
    lp.num_col_ = n + 1
    lp.num_row_ = 3
    lp.col_cost_ = np.r_[np.zeros(n), -1.0]
    lp.col_lower_ = np.r_[np.asarray(L, dtype=float), 0.0]
    lp.col_upper_ = np.r_[np.asarray(U, dtype=float), 1.0]
    lp.row_lower_ = np.zeros(3)
    lp.row_upper_ = np.zeros(3)
    M = np.hstack([B, -np.asarray(tau, dtype=float).reshape(3, 1)])
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    starts, index, value = [0], [], []
    for j in range(n + 1):
        for i in range(3):
            if M[i, j] != 0.0:
                index.append(i)
                value.append(float(M[i, j]))
        starts.append(len(index))
    lp.a_matrix_.start_ = starts
    lp.a_matrix_.index_ = index
    lp.a_matrix_.value_ = value
    h.passModel(lp)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        raise RuntimeError(f"HiGHS: {h.modelStatusToString(h.getModelStatus())}")
    x = np.array(h.getSolution().col_value)
    return float(x[-1]), x[:-1]


def quadprog_box_lsq(B, L, U, tau, Q, epsilon, W) -> np.ndarray:
    """``argmin |B u - tau|_Q^2 + epsilon |u|_W^2`` s.t. ``L <= u <= U`` (quadprog's dual method)."""
    B = np.asarray(B, dtype=float)
    n = B.shape[1]
    Qm = np.diag(Q)
    G = 2.0 * (B.T @ Qm @ B + epsilon * np.asarray(W, dtype=float))
    a = 2.0 * B.T @ Qm @ np.asarray(tau, dtype=float)
    C = np.hstack([np.eye(n), -np.eye(n)])
    b = np.r_[np.asarray(L, dtype=float), -np.asarray(U, dtype=float)]
    return quadprog.solve_qp(G, a, C, b, 0)[0]


def quadprog_min_norm_exact(B, L, U, tau, W) -> np.ndarray:
    """``argmin u^T W u`` s.t. ``B u = tau`` exactly, ``L <= u <= U`` (quadprog, three equality rows first)."""
    B = np.asarray(B, dtype=float)
    n = B.shape[1]
    G = 2.0 * np.asarray(W, dtype=float)
    C = np.hstack([B.T, np.eye(n), -np.eye(n)])
    b = np.r_[np.asarray(tau, dtype=float), np.asarray(L, dtype=float), -np.asarray(U, dtype=float)]
    return quadprog.solve_qp(G, np.zeros(n), C, b, B.shape[0])[0]
