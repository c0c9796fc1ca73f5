"""Independent solvers for the tests: an LP (HiGHS), a QP (quadprog), and a textbook RK4 of the vehicle.

They know nothing of dp_core's facets, slabs, DAQP or hand-written RK4
stages, so agreement with them checks the closed forms and the integrator
rather than restating them. The vehicle's right-hand side here is eqs. (1)
and (5) with matrices, ``M nu_dot = tau + tau_wind - D (nu - R^T(psi) v_c)``,
and the wind load Fossen's formula in the relative angle ``gamma``, evaluated
as written (not in dp_core's regrouped form).
"""

from __future__ import annotations

import math

import highspy
import numpy as np
import quadprog

#: Density of air (kg/m^3) of the wind load.
RHO_AIR = 1.225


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


def rk4(f, x, h: float, steps: int) -> np.ndarray:
    """``steps`` classical RK4 steps of size ``h`` of ``x' = f(x)`` on a numpy vector."""
    x = np.array(x, dtype=float)
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def wind_tau(psi: float, speed: float, direction: float, c_x, c_y, c_n, area_frontal, area_lateral, length):
    """Fossen's wind load at zero speed: ``-q [c_x A_F cos g, c_y A_L sin g, c_n A_L L sin 2g]``, g = beta_w - psi."""
    q = 0.5 * RHO_AIR * speed**2
    g = direction - psi
    return -q * np.array(
        [
            c_x * area_frontal * math.cos(g),
            c_y * area_lateral * math.sin(g),
            c_n * area_lateral * length * math.sin(2.0 * g),
        ]
    )


def vehicle_rk4(mass, damping, x, tau, dt: float, substeps: int, current_ned, wind=None) -> np.ndarray:
    """The state ``(n, e, psi, u, v, r)`` after ``dt`` with ``tau`` held, by :func:`rk4` on eqs. (1), (5).

    ``current_ned`` is ``(V_n, V_e)`` (m/s); ``wind`` is None or a dict of
    :func:`wind_tau`'s keyword arguments but ``psi``.
    """
    M = np.diag(np.asarray(mass, dtype=float))
    D = np.diag(np.asarray(damping, dtype=float))
    v_c = np.array([current_ned[0], current_ned[1], 0.0])
    tau = np.asarray(tau, dtype=float)

    def f(state):
        psi = state[2]
        c, s = math.cos(psi), math.sin(psi)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        nu = state[3:]
        load = tau if wind is None else tau + wind_tau(psi, **wind)
        nu_dot = np.linalg.solve(M, load - D @ (nu - R.T @ v_c))
        return np.concatenate([R @ nu, nu_dot])

    return rk4(f, x, dt / substeps, substeps)
