"""Direct allocation (``direct``): the largest ``alpha`` with ``B u = alpha tau_uc`` inside the box, on the AMS.

``u`` is exact on the attainable set's facet that the ray of ``tau_uc`` leaves
through, and the weighted minimum-norm solution inside it.
"""

from __future__ import annotations

import math
from ctypes import c_int

import numpy as np

from .strategies import FACET_SLACK, Allocation, Strategy


class Direct(Strategy):
    """Direct allocation (Durham): the largest ``alpha`` in ``[0, 1]`` with ``alpha tau_uc`` in the AMS.

    * ``B† tau_uc`` inside the box: ``u = B† tau_uc`` (what ``scaled`` gives).
    * ``tau_uc`` inside the AMS but ``B† tau_uc`` not: the minimum-``W``-norm
      ``u`` in the box with ``B u = tau_uc`` (a small equality-constrained QP).
    * ``tau_uc`` outside: ``alpha`` from the AMS facets in closed form; on the
      binding facet every generator not in its plane sits at its limit and
      the two in it are solved for; a facet with more generators in its
      plane (coplanar thrusters) is solved as the QP on that face.
    """

    name = "direct"

    def __init__(self, authority):
        super().__init__(authority)
        import daqp

        self._solve = daqp.solve
        self._prepared: dict[int, tuple] = {}

    def _prepare(self, cfg) -> tuple:
        """Per configuration, cached: ``(cfg, B† rows with the box, AMS slab rows, z)``, plain Python.

        The rows are ``(a, b, c, lo, hi)``, so that the per-step path tests
        ``B† tau`` against the box and applies the alpha law of :mod:`.slabs`
        on the AMS in one loop each, with the same arithmetic as
        :meth:`.Slabs.scale`. ``z`` spans ``null(B)`` when it is
        one-dimensional (4 thrusters in use), else None: then every ``u`` with
        ``B u = tau`` is ``B† tau + t z``, and since ``B† tau`` is
        ``W``-orthogonal to ``null(B)`` (10), ``|u|_W^2 = |B† tau|_W^2 +
        t^2 |z|_W^2``; the minimum-``W``-norm ``u`` in the box is the ``t`` of
        the box's interval closest to 0, in closed form instead of a QP.
        """
        entry = self._prepared.get(id(cfg))
        if entry is not None and entry[0] is cfg:
            return entry
        idx = list(cfg.indices)
        z = None
        if len(idx) == 4:
            _, _, vt = np.linalg.svd(cfg.B[:, idx])
            full = np.zeros(len(cfg.healthy))
            full[idx] = vt[-1]
            z = tuple(full.tolist())
        box, ams = cfg.pinv_box, cfg.ams.slabs
        entry = (
            cfg,
            tuple((*r, lo, hi) for r, lo, hi in zip(box.A.tolist(), box.lo_values, box.hi_values)),
            tuple((*r, lo, hi) for r, lo, hi in zip(ams.A.tolist(), ams.lo_values, ams.hi_values)),
            z,
        )
        self._prepared[id(cfg)] = entry
        return entry

    def _null(self, cfg) -> tuple[float, ...] | None:
        return self._prepare(cfg)[3]

    def allocate(self, cfg, tau_uc):
        entry = self._prepared.get(id(cfg))
        if entry is None or entry[0] is not cfg:
            entry = self._prepare(cfg)
        X, Y, N = tau_uc
        f = []
        inside = True
        for a, b, c, lo, hi in entry[1]:
            v = a * X + b * Y + c * N
            if v > hi or v < lo:
                inside = False
            f.append(v)
        if inside:
            return Allocation(1.0, tau_uc, tau_uc, tuple(f))
        # The alpha law on the AMS's slabs (Slabs.scale, inlined).
        alpha, j, upper = 1.0, -1, False
        for k, (a, b, c, lo, hi) in enumerate(entry[2]):
            g = a * X + b * Y + c * N
            if g > hi:
                r = hi / g
            elif g < lo:
                r = lo / g
            else:
                continue
            if r < alpha:
                alpha, j, upper = r, k, g > 0.0
        target = (alpha * X, alpha * Y, alpha * N)
        if j < 0:
            u = self._interior(cfg, f, target)
        else:
            u = self._on_facet(cfg, j, upper, target)
        return Allocation(alpha, tau_uc, target, u, 0.0, True)

    def _interior(self, cfg, f, target) -> tuple[float, ...]:
        """``tau_uc`` in the AMS, ``f = B† tau_uc`` outside the box: the minimum-``W``-norm ``u`` in the box."""
        z = self._null(cfg)
        if z is None:
            return self._min_norm(cfg, target)
        L, U = cfg.pinv_box.lo_values, cfg.pinv_box.hi_values
        t_lo, t_hi = -math.inf, math.inf
        for v, zk, lo, hi in zip(f, z, L, U):
            if zk > 0.0:
                a, b = (lo - v) / zk, (hi - v) / zk
            elif zk < 0.0:
                a, b = (hi - v) / zk, (lo - v) / zk
            else:
                continue
            if a > t_lo:
                t_lo = a
            if b < t_hi:
                t_hi = b
        if t_lo > t_hi:
            # tau_uc on the AMS boundary, a hair outside by round-off: the QP's fallback decides.
            return self._min_norm(cfg, target)
        t = t_hi if t_hi < 0.0 else (t_lo if t_lo > 0.0 else 0.0)
        u = []
        for v, zk, lo, hi in zip(f, z, L, U):
            x = v + t * zk
            u.append(lo if x < lo else (hi if x > hi else x))
        return tuple(u)

    def allocate_batch(self, cfg, tau):
        """Vectorised :meth:`allocate`: rows grouped by case and by binding facet; the rare QP rows one by one."""
        f = tau @ cfg.B_pinv.T
        L, U = np.asarray(cfg.L), np.asarray(cfg.U)
        inside = np.all((f >= L) & (f <= U), axis=1)
        alpha, g, j = cfg.ams.slabs.scale_batch(tau)
        alpha = np.where(inside, 1.0, alpha)
        u = f.copy()
        slow: list[int] = []
        # Inside the AMS, B† tau outside the box: the closed form along null(B), or the QP.
        rows = np.flatnonzero(~inside & (j < 0))
        z = self._null(cfg)
        if len(rows) and z is not None:
            zv = np.array(z)
            fr = f[rows]
            with np.errstate(divide="ignore", invalid="ignore"):
                a = (L - fr) / zv
                b = (U - fr) / zv
            pos, neg = zv > 0.0, zv < 0.0
            t_lo = np.max(np.where(pos, a, np.where(neg, b, -np.inf)), axis=1)
            t_hi = np.min(np.where(pos, b, np.where(neg, a, np.inf)), axis=1)
            ok = t_lo <= t_hi
            t = np.minimum(np.maximum(0.0, t_lo), t_hi)
            u[rows] = np.clip(fr + t[:, None] * zv, L, U)
            slow += rows[~ok].tolist()
        else:
            slow += rows.tolist()
        # Outside the AMS: on the binding facet, fixed generators at their limits, the two free ones solved for.
        rows = np.flatnonzero(~inside & (j >= 0))
        if len(rows):
            target = tau[rows] * alpha[rows, None]
            upper = g[rows, j[rows]] > 0.0
            for facet_index in np.unique(j[rows]):
                facet = cfg.ams.facets[facet_index]
                for side in (True, False):
                    sel = np.flatnonzero((j[rows] == facet_index) & (upper == side))
                    if not len(sel):
                        continue
                    if facet.free_pinv is None:
                        slow += rows[sel].tolist()
                        continue
                    base = np.array(facet.upper_tau if side else facet.lower_tau)
                    uu = np.tile(np.array(facet.upper_u if side else facet.lower_u), (len(sel), 1))
                    free = list(facet.free)
                    v = (target[sel] - base) @ facet.free_pinv.T
                    slack = FACET_SLACK * (U[free] - L[free])
                    ok = np.all((v <= U[free] + slack) & (v >= L[free] - slack), axis=1)
                    uu[:, free] = np.clip(v, L[free], U[free])
                    u[rows[sel]] = uu
                    slow += rows[sel][~ok].tolist()
        for r in slow:
            u[r] = self.allocate(cfg, tuple(tau[r].tolist())).u
        return alpha, u

    def _on_facet(self, cfg, j: int, upper: bool, target) -> tuple[float, ...]:
        facet = cfg.ams.facets[j]
        if facet.free_pinv is None:
            return self._min_norm(cfg, target, facet=facet, upper=upper)
        u = list(facet.upper_u if upper else facet.lower_u)
        base = facet.upper_tau if upper else facet.lower_tau
        r0, r1, r2 = target[0] - base[0], target[1] - base[1], target[2] - base[2]
        L, U = cfg.pinv_box.lo_values, cfg.pinv_box.hi_values
        for k, (a, b, c) in zip(facet.free, facet.free_rows):
            v = a * r0 + b * r1 + c * r2
            lo, hi = L[k], U[k]
            slack = FACET_SLACK * (hi - lo)
            if v > hi:
                if v > hi + slack:
                    # The ray met the facet's plane outside the facet: only round-off can do this.
                    return self._min_norm(cfg, target, facet=facet, upper=upper)
                v = hi
            elif v < lo:
                if v < lo - slack:
                    return self._min_norm(cfg, target, facet=facet, upper=upper)
                v = lo
            u[k] = v
        return tuple(u)

    def _min_norm(self, cfg, target, facet=None, upper=True) -> tuple[float, ...]:
        """``argmin u^T W u`` with ``B u = target``, ``L <= u <= U``; on a facet, its fixed generators fixed."""
        idx = list(cfg.indices)
        L = np.array(cfg.L[idx])
        U = np.array(cfg.U[idx])
        if facet is not None:
            fixed = facet.upper if upper else facet.lower
            for pos, k in enumerate(idx):
                if not math.isnan(fixed[k]):
                    L[pos] = U[pos] = fixed[k]
        B = cfg.B[:, idx]
        t = np.asarray(target, dtype=float)
        # The problem is homogeneous: u*(t) = c v*(t / c) with the box divided by c.
        # A small demand is solved at full size, where the solver's absolute
        # tolerances are small beside the answer.
        c = 1.0
        if facet is None:
            c = min(1.0, max(abs(v) / a for v, a in zip(t, self.authority)))
        x = c * self._equality_qp(cfg, idx, B, L / c, U / c, t / c)
        x = _polish(B, cfg.W[np.ix_(idx, idx)], np.clip(x, L, U), L, U, t)
        u = np.zeros(len(cfg.healthy))
        u[idx] = x
        return tuple(u.tolist())

    def _equality_qp(self, cfg, idx, B, L, U, t) -> np.ndarray:
        H = 2.0 * cfg.W[np.ix_(idx, idx)]
        sense = np.concatenate([np.zeros(len(idx), dtype=c_int), np.full(3, 5, dtype=c_int)])
        x, _, flag, _ = self._solve(H, np.zeros(len(idx)), B, np.concatenate([U, t]), np.concatenate([L, t]), sense)
        if flag < 1:
            # alpha tau_uc sits on the AMS boundary, and round-off can put it a hair outside:
            # the least-squares point of the face is then the answer.
            x = self._closest(cfg, idx, B, L, U, t)
        return x

    def _closest(self, cfg, idx, B, L, U, t) -> np.ndarray:
        H = 2.0 * (B.T @ B + 1e-12 * cfg.W[np.ix_(idx, idx)])
        args = (H, -2.0 * B.T @ t, np.zeros((0, len(idx))), U, L, np.zeros(len(idx), dtype=c_int))
        x, _, flag, _ = self._solve(*args)
        if flag < 1:
            # Nearly parallel columns make this Hessian close to singular: DAQP's
            # proximal iterations still converge on it.
            x, _, flag, _ = self._solve(*args, eps_prox=1e-6)
        if flag < 1:
            # Only a numerically degenerate layout gets here (lines of action microradians
            # apart): the clipped pseudo-inverse is in the box, and polishing brings B u to t
            # as far as the free thrusters allow.
            x = np.clip(np.linalg.pinv(B) @ t, L, U)
        return x


def _polish(B, W, x, L, U, target, rounds: int = 3) -> np.ndarray:
    """Refine a QP solver's ``x`` so that ``B x = target`` holds to round-off, not to the solver's tolerance.

    The forces strictly inside their bounds take the minimum-``W``-norm
    correction of the residual; the ones at a bound stay there.
    """
    for _ in range(rounds):
        r = target - B @ x
        if np.abs(r).max() <= 1e-13 * (1.0 + np.abs(target).max()):
            break
        span = U - L
        free = np.flatnonzero((x > L + 1e-12 * span) & (x < U - 1e-12 * span))
        if len(free) == 0:
            break
        BF = B[:, free]
        WF_inv_BT = np.linalg.solve(W[np.ix_(free, free)], BF.T)
        x = x.copy()
        x[free] += WF_inv_BT @ np.linalg.pinv(BF @ WF_inv_BT) @ r
        x = np.clip(x, L, U)
    return x
