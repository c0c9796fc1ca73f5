"""The attainable moment set ``AMS = {B u : L <= u <= U}`` (Durham's direct allocation).

For 3 DOF the AMS is a zonotope: the Minkowski sum of the segments
``[L_i, U_i] b_i`` of the columns ``b_i`` of ``B``. Every facet is spanned by
the generators orthogonal to its normal, and every facet normal is the cross
product of two non-parallel columns. So the facets follow, per health mask,
from the pairs of columns:

* the normal ``n = b_i x b_j / |b_i x b_j|`` (pairs of parallel columns give
  none; pairs that span the same plane give the same normal, kept once);
* the two parallel facets ``n . tau = hi`` and ``n . tau = lo`` with
  ``hi = sum_k max(n.b_k L_k, n.b_k U_k)`` and ``lo = sum_k min(...)``;
* on the ``hi`` facet every generator with ``n.b_k != 0`` sits at the limit
  that maximises ``n.b_k u_k``; the others (at least ``b_i`` and ``b_j``) are free.

The AMS is therefore the slab polytope ``lo <= N tau <= hi``, and the alpha law
of :mod:`.slabs` gives direct allocation's alpha in closed form.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from .slabs import Slabs

#: Relative tolerance under which ``n . b_k`` counts as zero (generator in the facet's plane)
#: and two columns count as parallel.
PLANAR_TOL = 1e-9
#: Under this ``|det M|``, relative to the product of the row norms of ``M`` (Hadamard's bound, the
#: determinant of orthogonal rows of those lengths), the planes of ``M`` do not meet in one point.
#: Relative, so that newtons, kilonewtons or a scaled matrix give the same vertices.
DEPENDENT_TOL = 1e-12


def _independent(M: np.ndarray) -> bool:
    bound = float(np.prod(np.linalg.norm(M, axis=1)))
    return bound > 0.0 and abs(np.linalg.det(M)) > DEPENDENT_TOL * bound


def _size(values: np.ndarray) -> float:
    """The scale of a set of offsets or points, for tolerances relative to it (1 for an all-zero one)."""
    size = float(np.abs(values).max(initial=0.0))
    return size if size > 0.0 else 1.0


@dataclass(frozen=True)
class Facet:
    """One pair of parallel facets of the AMS with normal ``n`` (a row of :attr:`Zonotope.slabs`).

    ``free`` are the generators in the facets' plane; ``upper`` is, per
    generator, the force it takes on the ``hi`` facet (``lower`` on the ``lo``
    facet); free generators have NaN there.
    """

    normal: np.ndarray
    free: tuple[int, ...]
    upper: np.ndarray
    lower: np.ndarray
    #: For exactly two free, non-parallel generators: the left inverse of their
    #: 3 x 2 block of ``B`` (2 x 3), which solves for them in closed form.
    free_pinv: np.ndarray | None
    #: Pure-Python copies for the per-step path: the fixed forces (0 for the
    #: free ones) and the force and moment ``B u`` they give, on each side.
    upper_u: tuple[float, ...] = ()
    lower_u: tuple[float, ...] = ()
    upper_tau: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lower_tau: tuple[float, float, float] = (0.0, 0.0, 0.0)
    free_rows: tuple[tuple[float, float, float], ...] = ()


class Zonotope:
    """The AMS of ``B`` (3 x n) over the box ``[L, U]``; zero columns (removed thrusters) are ignored."""

    def __init__(self, B, L, U):
        B = np.asarray(B, dtype=float)
        L = np.asarray(L, dtype=float)
        U = np.asarray(U, dtype=float)
        self.B, self.L, self.U = B, L, U
        n = B.shape[1]
        norms = np.linalg.norm(B, axis=0)
        active = [k for k in range(n) if norms[k] > 0.0 and U[k] > L[k]]
        self.active = tuple(active)
        normals: list[np.ndarray] = []
        for i, j in itertools.combinations(active, 2):
            c = np.cross(B[:, i], B[:, j])
            size = np.linalg.norm(c)
            if size <= PLANAR_TOL * norms[i] * norms[j]:
                continue  # parallel columns span no facet together
            c = c / size
            # The same plane, from another pair of its generators. Judged by the
            # angle between the normals (|c x m|), not by 1 - |c . m|, which cannot
            # tell apart the thin facets of two columns a microradian apart.
            if any(np.linalg.norm(np.cross(c, m)) <= PLANAR_TOL for m in normals):
                continue
            normals.append(c)
        facets = []
        lo = []
        hi = []
        for c in normals:
            proj = c @ B  # n . b_k per generator
            tol = PLANAR_TOL * norms
            free = tuple(k for k in active if abs(proj[k]) <= tol[k])
            upper = np.where(proj > 0.0, U, L).astype(float)
            lower = np.where(proj > 0.0, L, U).astype(float)
            for k in range(n):
                if k not in active:
                    upper[k] = lower[k] = 0.0
            for k in free:
                upper[k] = lower[k] = math.nan
            fixed = [k for k in active if k not in free]
            hi.append(float(sum(proj[k] * upper[k] for k in fixed)))
            lo.append(float(sum(proj[k] * lower[k] for k in fixed)))
            free_pinv = None
            if len(free) == 2:
                block = B[:, list(free)]
                free_pinv = np.linalg.pinv(block)
            for arr in (upper, lower, c):
                arr.setflags(write=False)
            up = np.where(np.isnan(upper), 0.0, upper)
            down = np.where(np.isnan(lower), 0.0, lower)
            facets.append(
                Facet(
                    c,
                    free,
                    upper,
                    lower,
                    free_pinv,
                    upper_u=tuple(up.tolist()),
                    lower_u=tuple(down.tolist()),
                    upper_tau=tuple((B @ up).tolist()),
                    lower_tau=tuple((B @ down).tolist()),
                    free_rows=tuple(tuple(r) for r in free_pinv.tolist()) if free_pinv is not None else (),
                )
            )
        self.facets = tuple(facets)
        self.slabs = Slabs(np.array(normals).reshape(-1, 3), lo, hi)

    # ------------------------------------------------------------ geometry

    def contains(self, tau, tol: float = 1e-9) -> bool:
        return self.slabs.contains(tau, tol)

    def volume(self) -> float:
        """``sum_{i<j<k} |det(b_i, b_j, b_k)| (U_i - L_i)(U_j - L_j)(U_k - L_k)``: a zonotope's volume."""
        B, w = self.B, self.U - self.L
        total = 0.0
        for i, j, k in itertools.combinations(self.active, 3):
            total += abs(np.linalg.det(B[:, [i, j, k]])) * w[i] * w[j] * w[k]
        return float(total)

    def corners(self) -> np.ndarray:
        """``B u`` for every corner ``u`` of the box: a superset of the AMS's vertices, ``(2^n_active, 3)``."""
        n = self.B.shape[1]
        rows = []
        for choice in itertools.product((0, 1), repeat=len(self.active)):
            u = np.zeros(n)
            for k, c in zip(self.active, choice):
                u[k] = self.U[k] if c else self.L[k]
            rows.append(self.B @ u)
        return np.array(rows)

    def support(self, d) -> float:
        """``max_{tau in AMS} d . tau``."""
        proj = np.asarray(d, dtype=float) @ self.B
        return float(np.sum(np.maximum(proj * self.L, proj * self.U)[list(self.active)]))

    def half_range(self) -> np.ndarray:
        """Per DOF, half the extent of the AMS along that axis (N, N, N m): each DOF's authority."""
        out = []
        for axis in np.eye(3):
            out.append(0.5 * (self.support(axis) + self.support(-axis)))
        return np.array(out)


def polytope_vertices(A, lo, hi, tol: float = 1e-9) -> np.ndarray:
    """Vertices of the bounded 3-D polytope ``{x : lo <= A x <= hi}`` (every triple of planes, kept if feasible)."""
    A = np.asarray(A, dtype=float)
    normals = np.concatenate([A, -A])
    offsets = np.concatenate([np.asarray(hi, dtype=float), -np.asarray(lo, dtype=float)])
    # Relative to the offsets (not 1 + them): scaling A or the offsets scales the answer, nothing else.
    slack = tol * _size(offsets)
    points = []
    for i, j, k in itertools.combinations(range(len(normals)), 3):
        M = normals[[i, j, k]]
        if not _independent(M):
            continue
        x = np.linalg.solve(M, offsets[[i, j, k]])
        if np.all(normals @ x <= offsets + slack):
            points.append(x)
    if not points:
        return np.zeros((0, 3))
    found = np.array(points)
    near = tol * _size(found)
    unique = [found[0]]
    for p in found[1:]:
        if min(np.linalg.norm(p - q) for q in unique) > near:
            unique.append(p)
    return np.array(unique)


def polytope_volume(A, lo, hi, tol: float = 1e-9) -> float:
    """Volume of the bounded polytope ``{x : lo <= A x <= hi}``: pyramids from an interior point over each face."""
    A = np.asarray(A, dtype=float)
    normals = np.concatenate([A, -A])
    offsets = np.concatenate([np.asarray(hi, dtype=float), -np.asarray(lo, dtype=float)])
    V = polytope_vertices(A, lo, hi, tol)
    if len(V) < 4:
        return 0.0
    centre = V.mean(axis=0)
    scale = _size(offsets)
    total = 0.0
    seen: list[np.ndarray] = []
    for a, b in zip(normals, offsets):
        norm = np.linalg.norm(a)
        if norm == 0.0:
            continue
        unit = a / norm
        if any(float(unit @ s) > 1.0 - 1e-12 for s in seen):
            continue  # the same face through another row
        on = V[np.abs(V @ a - b) <= tol * scale]
        if len(on) < 3:
            continue
        seen.append(unit)
        area = _polygon_area_3d(on, unit)
        height = (b - a @ centre) / norm
        total += area * height / 3.0
    return float(total)


def _polygon_area_3d(points: np.ndarray, normal: np.ndarray) -> float:
    """Area of the convex polygon through ``points`` (unordered), lying in a plane with unit ``normal``."""
    c = points.mean(axis=0)
    e1 = points[0] - c
    if np.linalg.norm(e1) == 0.0:
        e1 = points[1] - c
    e1 = e1 / np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    xy = np.stack([(points - c) @ e1, (points - c) @ e2], axis=1)
    return polygon_area(xy)


def polygon_area(xy: np.ndarray) -> float:
    """Area of the convex polygon with vertices ``xy`` (any order)."""
    xy = _ordered(xy)
    x, y = xy[:, 0], xy[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _ordered(xy: np.ndarray) -> np.ndarray:
    c = xy.mean(axis=0)
    angle = np.arctan2(xy[:, 1] - c[1], xy[:, 0] - c[0])
    return xy[np.argsort(angle)]


def slice_polygon(A, lo, hi, axis: int, value: float = 0.0, tol: float = 1e-9) -> np.ndarray:
    """The polygon ``{x : lo <= A x <= hi, x[axis] = value}`` in the two remaining coordinates, ordered.

    For the capability and comparison figures: ``axis = 2`` gives the slice at
    ``N = value`` in (X, Y), ``axis = 0`` the slice at ``X = value`` in (Y, N).
    """
    A = np.asarray(A, dtype=float)
    keep = [i for i in range(3) if i != axis]
    A2 = A[:, keep]
    shift = A[:, axis] * value
    normals = np.concatenate([A2, -A2])
    offsets = np.concatenate([np.asarray(hi) - shift, -(np.asarray(lo) - shift)])
    slack = tol * _size(offsets)
    points = []
    for i, j in itertools.combinations(range(len(normals)), 2):
        M = normals[[i, j]]
        if not _independent(M):
            continue
        x = np.linalg.solve(M, offsets[[i, j]])
        if np.all(normals @ x <= offsets + slack):
            points.append(x)
    if len(points) < 3:
        return np.zeros((0, 2))
    return _ordered(np.array(points))


# ---------------------------------------------------------------- the scaled set against the AMS


def slice_area_ratio(cfg, axis: int, value: float) -> float:
    """Area of the scaled set's slice over the AMS's, at ``tau[axis] = value``; NaN where the AMS's slice is empty.

    ``cfg`` is an :class:`~dp_core.allocation.configuration.AllocatorConfiguration`:
    its ``ams`` (the attainable set of direct allocation) and ``pinv_box``
    (the set ``{tau : L <= B† tau <= U}`` that the α scaling keeps to).
    """
    ams = slice_polygon(cfg.ams.slabs.A, cfg.ams.slabs.lo, cfg.ams.slabs.hi, axis=axis, value=value)
    box = slice_polygon(cfg.pinv_box.A, cfg.pinv_box.lo, cfg.pinv_box.hi, axis=axis, value=value)
    if len(ams) < 3:
        return math.nan
    return (polygon_area(box) if len(box) >= 3 else 0.0) / polygon_area(ams)


def worst_corner(cfg) -> np.ndarray:
    """A vertex of the AMS where the scaled set's gauge is largest: the direction where direct gains most."""
    corners = cfg.ams.corners()
    return corners[int(np.argmax([cfg.pinv_box.gauge(c) for c in corners]))]


def set_ratios(cfg) -> tuple[float, float]:
    """``(vol(scaled set) / vol(AMS), worst-direction gain of direct over scaled)`` of one configuration."""
    box = cfg.pinv_box
    ratio = polytope_volume(box.A, box.lo, box.hi) / cfg.ams.volume()
    gain = max(box.gauge(c) for c in cfg.ams.corners())
    return float(ratio), float(gain)
