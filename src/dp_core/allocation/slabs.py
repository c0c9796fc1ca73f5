"""The alpha law of §3.3, written once, for any polytope given as slabs.

Both direction-preserving strategies scale ``tau_uc`` along its own ray into a
convex polytope that holds the origin:

* ``scaled`` (the paper): ``T = {tau : L <= B† tau <= U}``, eqs. (16)-(19);
* ``direct`` (Durham): the attainable set ``AMS = {B u : L <= u <= U}``, a
  zonotope, written through its facet normals as ``lo <= N tau <= hi``.

Both are sets of slabs ``lo <= A tau <= hi``, and the largest ``alpha`` in
``[0, 1]`` with ``alpha tau`` inside is, with ``f = A tau``,
``alpha = min(1, min_{f_i > hi_i} hi_i / f_i, min_{f_i < lo_i} lo_i / f_i)``:
the paper's algorithm with ``F B†`` replaced by ``A``. :class:`Slabs` holds
``A``, ``lo`` and ``hi`` and applies this one law to a single ``tau`` (pure
Python: the per-step call, where numpy's overhead would dominate) and to a
batch (numpy).
"""

from __future__ import annotations

import numpy as np


def scaling_factor(f_uc, L, U) -> float:
    """The alpha algorithm of §3.3 on the box (17)/(18), for ``f_uc = B† tau_uc``.

    Returns the largest ``alpha`` in ``[0, 1]`` with ``L <= alpha f_uc <= U``;
    ``L <= 0 <= U``.
    """
    return _alpha(f_uc, L, U)[0]


def _alpha(f, lo, hi) -> tuple[float, int]:
    """``alpha`` of the module docstring and the index of the binding slab (-1 when none binds)."""
    alpha = 1.0
    binding = -1
    for i, (fi, lo_i, hi_i) in enumerate(zip(f, lo, hi)):
        if fi > hi_i:
            r = hi_i / fi
        elif fi < lo_i:
            r = lo_i / fi
        else:
            continue
        if r < alpha:
            alpha = r
            binding = i
    return alpha, binding


class Slabs:
    """A polytope ``{tau : lo <= A tau <= hi}`` with ``lo <= 0 <= hi``, and the alpha law on it."""

    __slots__ = ("A", "lo", "hi", "_rows", "lo_values", "hi_values", "bounded_rows", "symmetric_rows")

    def __init__(self, A, lo, hi):
        A = np.array(A, dtype=float, copy=True).reshape(-1, 3)
        lo = np.array(lo, dtype=float, copy=True).reshape(-1)
        hi = np.array(hi, dtype=float, copy=True).reshape(-1)
        if not (len(lo) == len(hi) == len(A)):
            raise ValueError(f"A, lo and hi need one entry per slab, got {len(A)}, {len(lo)}, {len(hi)}")
        if np.any(lo > 0.0) or np.any(hi < 0.0):
            raise ValueError("the origin must lie in every slab (lo <= 0 <= hi)")
        for arr in (A, lo, hi):
            arr.setflags(write=False)
        self.A, self.lo, self.hi = A, lo, hi
        self._rows = tuple(tuple(r) for r in A.tolist())
        self.lo_values = tuple(lo.tolist())
        self.hi_values = tuple(hi.tolist())
        #: ``(a, b, c, lo, hi)`` per slab: the per-step loops read a slab's row and bounds at once.
        self.bounded_rows = tuple((*r, lo_i, hi_i) for r, lo_i, hi_i in zip(self._rows, self.lo_values, self.hi_values))
        #: ``(a, b, c, hi)`` per slab when every slab is symmetric (``lo = -hi``, the paper's limits), else None.
        self.symmetric_rows = (
            tuple((*r, hi_i) for r, hi_i in zip(self._rows, self.hi_values))
            if all(lo_i == -hi_i for lo_i, hi_i in zip(self.lo_values, self.hi_values))
            else None
        )

    def __len__(self) -> int:
        return len(self._rows)

    def project(self, tau) -> list[float]:
        """``A tau`` for one ``tau = (X, Y, N)``."""
        X, Y, N = tau
        return [a * X + b * Y + c * N for a, b, c in self._rows]

    def scale(self, tau) -> tuple[float, list[float], int]:
        """``(alpha, A tau, binding slab)`` for one ``tau``; binding is -1 when ``alpha = 1``."""
        X, Y, N = tau
        f = []
        alpha, binding = 1.0, -1
        for i, (a, b, c, lo, hi) in enumerate(self.bounded_rows):
            v = a * X + b * Y + c * N
            f.append(v)
            if v > hi:
                r = hi / v
            elif v < lo:
                r = lo / v
            else:
                continue
            if r < alpha:
                alpha, binding = r, i
        return alpha, f, binding

    def scale_batch(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`scale` for a ``(k, 3)`` array: ``alpha (k,)``, ``A tau (k, m)``, binding ``(k,)``."""
        f = tau @ self.A.T
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            ratio = np.where(f > self.hi, self.hi / f, np.where(f < self.lo, self.lo / f, np.inf))
        if ratio.shape[1] == 0:
            return np.ones(len(tau)), f, np.full(len(tau), -1)
        binding = np.argmin(ratio, axis=1)
        best = ratio[np.arange(len(tau)), binding]
        alpha = np.minimum(best, 1.0)
        binding = np.where(best < 1.0, binding, -1)
        return alpha, f, binding

    def contains(self, tau, tol: float = 1e-9) -> bool:
        f = np.asarray(self.A @ np.asarray(tau, dtype=float))
        scale = 1.0 + np.abs(self.hi - self.lo)
        return bool(np.all(f <= self.hi + tol * scale) and np.all(f >= self.lo - tol * scale))

    def gauge(self, tau) -> float:
        """The Minkowski gauge ``min {g >= 0 : tau in g T}``: ``1/alpha`` along the ray, 0 at the origin.

        Infinite when the ray leaves the set at once (a slab with ``hi = 0`` or ``lo = 0``).
        """
        f = self.A @ np.asarray(tau, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(f > 0.0, f / self.hi, 0.0)
            # |f| / |lo|, not f / lo: with lo = 0 (a one-way thruster) f / lo is -inf, not +inf.
            down = np.where(f < 0.0, np.abs(f) / np.abs(self.lo), 0.0)
        return float(np.max(np.concatenate([up, down, [0.0]])))
