"""The RK4 integrators: eqs. (1) and (5) written out for speed, and any right-hand side.

:func:`rk4` is the paper's model (``model.kind: first_order``), in current and
wind, for a single run and for a batch; :func:`rk4_system` is the same classical
scheme over any right-hand side on a flat state tuple (the coupled DP model of
:mod:`dp_core.coupled`). The tests check one against the other.

:func:`rk4` is written over the six state components one by one with plain
arithmetic operators, so the same code runs

* on Python floats, the single run's per-step call (:meth:`.VehicleModel.integrate`,
  the reference simulation and the simulator node), where numpy's per-call
  overhead would dominate and loops over tuples would cost twice as much; and
* on numpy arrays of one shape, one entry per scenario, the batch simulation's
  call (:class:`dp_core.batch.BatchLoop`), with ``cos=np.cos, sin=np.sin``.

The stages are the classical ones (weights 1, 2, 2, 1), written out by hand.
``tau`` is held over the interval (zero-order hold); the current and the wind
load turn with the heading and are evaluated at every stage's heading.

The wind's surge and sway loads are linear in ``(cos psi, sin psi)``, as the
current's are: with ``gamma = beta_w - psi``,
``k_X cos gamma = k_X (cos beta_w cos psi + sin beta_w sin psi)`` and
``k_Y sin gamma = k_Y (sin beta_w cos psi - cos beta_w sin psi)``, so each
enters as a shift of the current that its DOF sees,
``d_u (u_c) + k_X cos gamma = d_u (cos psi p_u + sin psi q_u)`` with
``(p_u, q_u) = (V_n, V_e) + k_X (cos beta_w, sin beta_w) / d_u`` (and likewise in
sway with ``k_Y / d_v``). Without wind the shifts are not formed and the
arithmetic is the plain current's. The yaw load,
``k_N sin 2 gamma = E (cos^2 psi - sin^2 psi) + F cos psi sin psi`` with
``E = 2 k_N sin beta_w cos beta_w`` and ``F = -2 k_N (cos^2 beta_w - sin^2 beta_w)``,
is the one extra term, added only when some ``k_N`` is not 0.
"""

from __future__ import annotations

import math


def rk4(x, tau, h: float, substeps: int, mass, damping, current, wind=None, cos=math.cos, sin=math.sin) -> tuple:
    """``substeps`` classical RK4 steps of size ``h`` of eqs. (1), (5); returns ``(n, e, psi, u, v, r)``.

    ``x`` is ``(n, e, psi, u, v, r)`` and ``tau`` ``(X, Y, N)``, each entry a
    float or (all alike) a numpy array; ``mass`` and ``damping`` are the
    diagonals of ``M`` and ``D``; ``current`` is the NED current velocity
    ``(V_n, V_e)``; ``wind`` is :attr:`.WindLoad.terms`
    ``(k_X, k_Y, k_N, cos beta_w, sin beta_w)`` or None. Floats or arrays,
    like ``x``; arrays use ``cos=np.cos, sin=np.sin``. Unchecked: the callers
    validate. The inputs are not modified.
    """
    m_u, m_v, m_r = mass
    d_u, d_v, d_r = damping
    X, Y, N = tau
    # (p, q): the NED current each DOF sees, surge (p_u, q_u) and sway (p_v, q_v); see the module docstring.
    p_u, q_u = current
    p_v, q_v = p_u, q_u
    yaw = False
    E = F = 0.0
    if wind is not None:
        k_x, k_y, k_n, cb, sb = wind
        p_u, q_u = p_u + k_x * cb / d_u, q_u + k_x * sb / d_u
        p_v, q_v = p_v + k_y * cb / d_v, q_v + k_y * sb / d_v
        nonzero = k_n != 0.0
        yaw = nonzero if isinstance(nonzero, bool) else bool(nonzero.any())
        if yaw:
            E = 2.0 * k_n * sb * cb
            F = -2.0 * k_n * (cb * cb - sb * sb)
    h2 = 0.5 * h
    h6 = h / 6.0
    n, e, psi, u, v, r = x
    for _ in range(substeps):
        # k1 at (psi, u, v, r)
        c = cos(psi)
        s = sin(psi)
        a1 = c * u - s * v
        b1 = s * u + c * v
        p1 = r
        u1 = (X - d_u * (u - (c * p_u + s * q_u))) / m_u
        v1 = (Y - d_v * (v - (c * q_v - s * p_v))) / m_v
        r1 = (N - d_r * r) / m_r if not yaw else (N + E * (c * c - s * s) + F * (c * s) - d_r * r) / m_r
        # k2 at x + h/2 k1
        uu = u + h2 * u1
        vv = v + h2 * v1
        rr = r + h2 * r1
        c = cos(psi + h2 * p1)
        s = sin(psi + h2 * p1)
        a2 = c * uu - s * vv
        b2 = s * uu + c * vv
        p2 = rr
        u2 = (X - d_u * (uu - (c * p_u + s * q_u))) / m_u
        v2 = (Y - d_v * (vv - (c * q_v - s * p_v))) / m_v
        r2 = (N - d_r * rr) / m_r if not yaw else (N + E * (c * c - s * s) + F * (c * s) - d_r * rr) / m_r
        # k3 at x + h/2 k2
        uu = u + h2 * u2
        vv = v + h2 * v2
        rr = r + h2 * r2
        c = cos(psi + h2 * p2)
        s = sin(psi + h2 * p2)
        a3 = c * uu - s * vv
        b3 = s * uu + c * vv
        p3 = rr
        u3 = (X - d_u * (uu - (c * p_u + s * q_u))) / m_u
        v3 = (Y - d_v * (vv - (c * q_v - s * p_v))) / m_v
        r3 = (N - d_r * rr) / m_r if not yaw else (N + E * (c * c - s * s) + F * (c * s) - d_r * rr) / m_r
        # k4 at x + h k3
        uu = u + h * u3
        vv = v + h * v3
        rr = r + h * r3
        c = cos(psi + h * p3)
        s = sin(psi + h * p3)
        a4 = c * uu - s * vv
        b4 = s * uu + c * vv
        p4 = rr
        u4 = (X - d_u * (uu - (c * p_u + s * q_u))) / m_u
        v4 = (Y - d_v * (vv - (c * q_v - s * p_v))) / m_v
        r4 = (N - d_r * rr) / m_r if not yaw else (N + E * (c * c - s * s) + F * (c * s) - d_r * rr) / m_r
        # Not +=: on arrays that would write into the caller's state.
        n = n + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        e = e + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        psi = psi + h6 * (p1 + 2.0 * p2 + 2.0 * p3 + p4)
        u = u + h6 * (u1 + 2.0 * u2 + 2.0 * u3 + u4)
        v = v + h6 * (v1 + 2.0 * v2 + 2.0 * v3 + v4)
        r = r + h6 * (r1 + 2.0 * r2 + 2.0 * r3 + r4)
    return (n, e, psi, u, v, r)


def rk4_system(f, x: tuple, h: float, substeps: int) -> tuple:
    """``substeps`` classical RK4 steps of size ``h`` of ``x_dot = f(x)`` on a flat tuple of floats.

    The weights 1, 2, 2, 1 of :func:`rk4`; ``f`` returns a tuple as long as ``x``.
    """
    h2 = 0.5 * h
    h6 = h / 6.0
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(tuple(a + h2 * b for a, b in zip(x, k1)))
        k3 = f(tuple(a + h2 * b for a, b in zip(x, k2)))
        k4 = f(tuple(a + h * b for a, b in zip(x, k3)))
        x = tuple(a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4))
    return x
