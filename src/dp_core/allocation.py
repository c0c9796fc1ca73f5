"""Weighted pseudo-inverse allocation (10), input scaling (16)-(19), fault reconfiguration (§3.5)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import _validate
from .errors import InputError, UnderactuatedError
from .thrusters import ThrusterConfig

#: Largest condition number of ``B`` (restricted to the healthy thrusters)
#: accepted as "fully actuated". The paper's X configuration has 5.0 nominal
#: and 7.1 with any one thruster out; 1e4 only refuses sets that are
#: numerically rank deficient, where B† would turn sensor noise into
#: thousands of newtons.
DEFAULT_MAX_CONDITION = 1.0e4


def weighted_pseudo_inverse(B, W=None) -> np.ndarray:
    """``B† = W^-1 B^T (B W^-1 B^T)^-1``, eq. (10).

    The minimiser of ``u^T W u`` subject to ``tau = B u`` (9). ``W`` must be
    symmetric positive definite; ``None`` means identity.
    """
    B = _validate.matrix("B", B, rows=3)
    n = B.shape[1]
    if W is None:
        W = np.eye(n)
    W = _validate.matrix("W", W, rows=n, cols=n)
    if not np.allclose(W, W.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(W).max())):
        raise InputError("W must be symmetric")
    try:
        np.linalg.cholesky(W)
    except np.linalg.LinAlgError:
        raise InputError("W must be positive definite") from None
    W_inv_BT = np.linalg.solve(W, B.T)
    return W_inv_BT @ np.linalg.inv(B @ W_inv_BT)


def scaling_factor(f_uc, L, U) -> float:
    """The alpha algorithm of §3.3 on the box (17)/(18).

    ``f_uc = B† tau_uc`` is the unconstrained thruster demand. Returns the
    largest ``alpha`` in ``(0, 1]`` with ``L <= alpha f_uc <= U``; ``L < 0 < U``.
    """
    alpha = 1.0
    for f, lo, hi in zip(f_uc, L, U):
        if f > hi:
            alpha = min(alpha, hi / f)
        elif f < lo:
            alpha = min(alpha, lo / f)
    return alpha


class Allocation(NamedTuple):
    """One allocation step: what was asked for beside what is achievable."""

    alpha: float
    tau_uc: tuple[float, float, float]
    tau_d: tuple[float, float, float]
    u: tuple[float, ...]

    @property
    def saturated(self) -> bool:
        return self.alpha < 1.0


@dataclass(frozen=True)
class AllocatorConfiguration:
    """``B`` and ``B†`` for one set of healthy thrusters (failed columns removed).

    ``B`` is 3 x n and ``B_pinv`` n x 3 in full thruster order; the failed
    thrusters' columns of ``B`` and rows of ``B_pinv`` are zero, so their
    commanded force is exactly 0 N.
    """

    healthy: tuple[bool, ...]
    B: np.ndarray
    B_pinv: np.ndarray
    rank: int
    condition_number: float


def reconfigure(config: ThrusterConfig, healthy, W=None, max_condition: float = DEFAULT_MAX_CONDITION):
    """Build ``B`` and ``B†`` without the failed thrusters (§3.5, Appendix A).

    Raises :class:`UnderactuatedError` when the healthy set has rank < 3 or a
    condition number above ``max_condition``.
    """
    n = len(config)
    healthy = tuple(bool(h) for h in healthy)
    if len(healthy) != n:
        raise InputError(f"healthy must have {n} entries (one per thruster), got {len(healthy)}")
    idx = [i for i, h in enumerate(healthy) if h]
    B_full = config.B
    B_h = B_full[:, idx]
    failed = [name for name, h in zip(config.names, healthy) if not h]
    rank = int(np.linalg.matrix_rank(B_h)) if idx else 0
    cond = float(np.linalg.cond(B_h)) if rank == 3 else math.inf
    if rank < 3 or cond > max_condition:
        raise UnderactuatedError(
            f"not fully actuated with {', '.join(failed) or 'no thruster'} failed: "
            f"rank(B) = {rank} of 3, condition number {cond:.4g} (bound {max_condition:.4g})",
            rank=rank,
            condition_number=cond,
        )
    W_h = None if W is None else np.asarray(W, dtype=float)[np.ix_(idx, idx)]
    B = np.zeros_like(B_full)
    B[:, idx] = B_h
    B_pinv = np.zeros((n, 3))
    B_pinv[idx, :] = weighted_pseudo_inverse(B_h, W_h)
    B.setflags(write=False)
    B_pinv.setflags(write=False)
    return AllocatorConfiguration(healthy, B, B_pinv, rank, cond)


class Allocator:
    """Pseudo-inverse allocation with input scaling and precomputed fault configurations.

    At construction the nominal configuration and every single-thruster failure
    are computed (§3.5: "the new actuator configuration and pseudo inverse
    matrices for the faulty case can be pre-computed"). Other subsets are
    computed and cached on first request. A swap is refused, with the state
    unchanged, when the new set is not fully actuated.
    """

    def __init__(self, config: ThrusterConfig, W=None, max_condition: float = DEFAULT_MAX_CONDITION):
        self.config = config
        self.W = None if W is None else _validate.matrix("W", W, len(config), len(config))
        self.max_condition = float(max_condition)
        self._L = tuple(config.L.tolist())
        self._U = tuple(config.U.tolist())
        n = len(config)
        nominal = (True,) * n
        self._cache: dict[tuple[bool, ...], AllocatorConfiguration | UnderactuatedError] = {}
        self._cache[nominal] = reconfigure(config, nominal, self.W, self.max_condition)
        for i in range(n):
            mask = tuple(j != i for j in range(n))
            try:
                self._cache[mask] = reconfigure(config, mask, self.W, self.max_condition)
            except UnderactuatedError as exc:
                self._cache[mask] = exc
        self._use(self._cache[nominal])

    @property
    def precomputed(self) -> dict[tuple[bool, ...], AllocatorConfiguration | UnderactuatedError]:
        """Every configuration known so far, keyed by healthy mask."""
        return dict(self._cache)

    def configuration_for(self, healthy) -> AllocatorConfiguration:
        """The configuration for ``healthy``, from the cache; raises UnderactuatedError."""
        healthy = tuple(bool(h) for h in healthy)
        entry = self._cache.get(healthy)
        if entry is None:
            try:
                entry = reconfigure(self.config, healthy, self.W, self.max_condition)
            except UnderactuatedError as exc:
                entry = exc
            self._cache[healthy] = entry
        if isinstance(entry, UnderactuatedError):
            raise UnderactuatedError(str(entry), rank=entry.rank, condition_number=entry.condition_number)
        return entry

    def set_healthy(self, healthy) -> AllocatorConfiguration:
        """Swap ``B`` and ``B†`` to the given healthy set, or raise and change nothing."""
        configuration = self.configuration_for(healthy)
        self._use(configuration)
        return configuration

    def _use(self, configuration: AllocatorConfiguration) -> None:
        self.active = configuration
        self._rows = tuple(tuple(row) for row in configuration.B_pinv.tolist())

    @property
    def healthy(self) -> tuple[bool, ...]:
        return self.active.healthy

    @property
    def B(self) -> np.ndarray:
        return self.active.B

    @property
    def B_pinv(self) -> np.ndarray:
        return self.active.B_pinv

    def allocate(self, tau_uc, anti_windup: bool = True) -> Allocation:
        """``u = B† alpha tau_uc`` with alpha of §3.3, eqs. (10), (16) and (19).

        With ``anti_windup`` false, alpha is forced to 1 (the paper's
        experiments 2 and 4) and ``u`` may leave the limits.
        """
        X, Y, N = _validate.finite3("tau_uc", tau_uc)
        f_uc = [b0 * X + b1 * Y + b2 * N for b0, b1, b2 in self._rows]
        alpha = 1.0
        if anti_windup:
            for f, lo, hi in zip(f_uc, self._L, self._U):
                if f > hi:
                    r = hi / f
                    if r < alpha:
                        alpha = r
                elif f < lo:
                    r = lo / f
                    if r < alpha:
                        alpha = r
        if alpha == 1.0:
            return Allocation(1.0, (X, Y, N), (X, Y, N), tuple(f_uc))
        return Allocation(alpha, (X, Y, N), (alpha * X, alpha * Y, alpha * N), tuple(alpha * f for f in f_uc))

    def allocate_batch(self, tau_uc, anti_windup: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`allocate` for a ``(k, 3)`` array: returns ``alpha (k,)`` and ``u (k, n)``."""
        tau = np.asarray(tau_uc, dtype=float)
        if tau.ndim != 2 or tau.shape[1] != 3:
            raise InputError(f"tau_uc must have shape (k, 3), got {tau.shape}")
        if not np.isfinite(tau).all():
            bad = np.flatnonzero(~np.isfinite(tau).all(axis=1))
            raise InputError(f"tau_uc must be finite; rows {bad[:10].tolist()} are not")
        f_uc = tau @ self.active.B_pinv.T
        if not anti_windup:
            return np.ones(len(tau)), f_uc
        L = np.asarray(self._L)
        U = np.asarray(self._U)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            ratio = np.where(f_uc > U, U / f_uc, np.where(f_uc < L, L / f_uc, 1.0))
        alpha = np.minimum(ratio.min(axis=1), 1.0)
        return alpha, f_uc * alpha[:, None]
