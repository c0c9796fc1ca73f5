"""The ``strategies`` section of ``make bench``: the four allocation methods and an LP on the same τ.

For the paper's vehicle, nominal and with ``stern_port`` failed, over the
same ``n`` seeded random τ (10 000; 2 000 with ``--quick``):

- per call of ``Allocator.allocate`` (validation included, as the node calls
  it): ``alloc_direct_us``, ``alloc_clipped_us``, ``alloc_qp_us``,
  ``alloc_scaled_us``; the failure's keys end in ``_stern_port``;
- ``alloc_lp_us``: the same problem as direct allocation, as an LP through
  HiGHS (highspy): ``max α`` s.t. ``B u = α τ``, ``L <= u <= U``,
  ``0 <= α <= 1``; the model is built once and only the α column's three
  coefficients change per τ (warm-started dual simplex, presolve off);
- ``alloc_direct_lp_alpha_max_abs_diff``: ``max |α_direct − α_LP|`` over
  every τ; ``alloc_direct_box_violation_max_n`` and
  ``alloc_direct_residual_max``: ``max`` of ``u`` outside ``[L, U]`` and of
  ``|B u − α τ|``;
- ``alloc_direct_batch_per_s``: ``Allocator.allocate_batch`` with direct;
- ``alloc_direct_us_by_case``: per-call µs (fastest of 5 interleaved
  passes) and count of direct's three cases (``B† τ`` in the box; τ in the AMS but ``B† τ`` outside the box;
  τ outside the AMS), to show which dominates.

The τ are ``s · a ⊙ z`` with ``z ~ N(0, I₃)`` and ``a`` the nominal
authority (:attr:`Allocator.authority`, half the AMS's extent per DOF), and
``s`` set to ``1 / median`` of the AMS gauge of ``a ⊙ z``: exactly half of
them lie outside the nominal AMS. The measured fractions (outside the AMS,
outside the scaled set) are recorded per mask.

Per health mask, for the paper's vehicle and the six-thruster one
(``config/vehicle_six.yaml``, keys with ``six_``): ``ams_volume_ratio_*``,
the volume of the scaled set ``{τ : L <= B† τ <= U}`` over the AMS's, and
``ams_worst_gain_*``, the largest ratio over directions of what direct
allocation reaches to what scaled reaches (``max`` over the AMS's vertices
of the scaled set's gauge). Where the scaled set has the origin on its
boundary (one-way thrusters), the gain is infinite: stored as ``null``,
with ``ams_worst_gain_six_note`` saying why.
"""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SEED = 20240611
#: The failure the section times besides the nominal set.
FAILURE = "stern_port"
#: Below this volume ratio the scaled set counts as degenerate (flat): round-off of a zero volume.
FLAT = 1e-12


class AlphaLP:
    """Direct allocation's α as an LP (HiGHS): ``max α`` s.t. ``B u − α τ = 0``, ``L <= u <= U``, ``0 <= α <= 1``."""

    def __init__(self, cfg):
        import highspy

        idx = list(cfg.indices)
        B = np.asarray(cfg.B)[:, idx]
        n = len(idx)
        self.n = n
        self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.h.setOptionValue("presolve", "off")
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = n + 1, 3
        lp.col_cost_ = np.r_[np.zeros(n), -1.0]
        lp.col_lower_ = np.r_[np.asarray(cfg.L)[idx], 0.0]
        lp.col_upper_ = np.r_[np.asarray(cfg.U)[idx], 1.0]
        lp.row_lower_ = lp.row_upper_ = np.zeros(3)
        dense = np.c_[B, np.ones(3)]  # the alpha column's entries are replaced per tau
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = np.arange(0, 3 * (n + 1) + 1, 3)
        lp.a_matrix_.index_ = np.tile(np.arange(3), n + 1)
        lp.a_matrix_.value_ = dense.T.ravel()
        self.h.passModel(lp)
        self.optimal = highspy.HighsModelStatus.kOptimal
        self.not_optimal = 0

    def alpha(self, tau) -> float:
        h, n = self.h, self.n
        h.changeCoeff(0, n, -tau[0])
        h.changeCoeff(1, n, -tau[1])
        h.changeCoeff(2, n, -tau[2])
        h.run()
        if h.getModelStatus() != self.optimal:
            self.not_optimal += 1
            return math.nan
        return -h.getInfo().objective_function_value


def random_taus(allocator, n: int, seed: int = SEED) -> tuple[np.ndarray, float]:
    """``(τ (n, 3), s)``: authority-shaped Gaussian τ scaled so that half lie outside the nominal AMS."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3)) * allocator.authority
    gauge = allocator.cache.nominal.ams.slabs.gauge
    s = 1.0 / float(np.median([gauge(t) for t in x]))
    return x * s, s


def _median(xs):
    return statistics.median(xs) if xs else None


def _cases(cfg, taus) -> np.ndarray:
    """Direct's case per τ: 0 ``B† τ`` in the box, 1 τ in the AMS but ``B† τ`` not, 2 τ outside the AMS."""
    f = taus @ np.asarray(cfg.B_pinv).T
    inside = np.all((f >= cfg.L) & (f <= cfg.U), axis=1)
    alpha, _, _ = cfg.ams.slabs.scale_batch(taus)
    return np.where(inside, 0, np.where(alpha < 1.0, 2, 1))


def time_methods(vehicle, healthy, taus, chunk: int, passes: int, with_lp: bool = True) -> dict:
    """Per-call µs of every method and the LP, interleaved by chunk (as ``bench_alloc``); checks of direct."""
    from dp_core.errors import ConfigError

    allocators = {}
    for m in ("direct", "clipped", "qp", "scaled"):
        try:
            allocators[m] = vehicle.allocator(method=m)
        except ConfigError:  # scaled refuses one-way thrusters
            continue
        allocators[m].set_healthy(healthy)
    methods = {m: a.allocate for m, a in allocators.items()}
    direct = allocators["direct"]
    cfg = direct.active
    tau_list = [tuple(t) for t in taus.tolist()]
    lp = AlphaLP(cfg) if with_lp else None
    lp_alpha = np.full(len(taus), math.nan)
    per: dict[str, list[float]] = {m: [] for m in [*methods, *(["lp"] if lp else [])]}
    n = len(tau_list)
    for p in range(passes):
        for lo in range(0, n, chunk):
            hi = min(n, lo + chunk)
            for m, fn in methods.items():
                t0 = time.perf_counter()
                for tau in tau_list[lo:hi]:
                    fn(tau)
                per[m].append((time.perf_counter() - t0) * 1e6 / (hi - lo))
            if lp is not None and p == 0:  # the LP is slow: one pass, which also gives its alpha
                t0 = time.perf_counter()
                for i in range(lo, hi):
                    lp_alpha[i] = lp.alpha(tau_list[i])
                per["lp"].append((time.perf_counter() - t0) * 1e6 / (hi - lo))
    out = {f"{m}_us": _median(v) for m, v in per.items()}
    if lp is not None:
        direct_first = per["direct"][: len(per["lp"])]
        out["direct_lp_ratio"] = _median([q / d for q, d in zip(per["lp"], direct_first)])
        out["lp_not_optimal"] = lp.not_optimal
    results = [direct.allocate(t) for t in tau_list]
    alpha = np.array([r.alpha for r in results])
    u = np.array([r.u for r in results])
    if lp is not None:
        out["direct_lp_alpha_max_abs_diff"] = float(np.nanmax(np.abs(alpha - lp_alpha)))
    out["direct_box_violation_max_n"] = float(np.max(np.maximum(u - cfg.U, cfg.L - u).clip(min=0.0)))
    out["direct_residual_max"] = float(np.abs(u @ np.asarray(cfg.B).T - alpha[:, None] * taus).max())
    failed = [i for i, h in enumerate(healthy) if not h]
    out["direct_failed_max_abs_n"] = float(np.abs(u[:, failed]).max()) if failed else 0.0
    # Where the time goes: each of direct's cases timed apart, interleaved, the fastest of 5 passes
    # (a single pass is at the mercy of the other work on the machine).
    case = _cases(cfg, taus)
    labels = ("pinv_in_box", "in_ams_pinv_outside", "outside_ams")
    groups = {label: [tau_list[i] for i in np.flatnonzero(case == k)] for k, label in enumerate(labels)}
    best = {label: math.inf for label in labels}
    for _ in range(5):
        for label, rows in groups.items():
            if rows:
                t0 = time.perf_counter()
                for tau in rows:
                    direct.allocate(tau)
                best[label] = min(best[label], (time.perf_counter() - t0) * 1e6 / len(rows))
    out["direct_us_by_case"] = {
        label: {"count": len(groups[label]), "us_min_of_5": best[label] if groups[label] else None} for label in labels
    }
    out["outside_ams_frac"] = float(np.mean(case == 2))
    out["outside_scaled_set_frac"] = float(np.mean(case != 0))
    # The batch form: rate, and agreement with the per-call form.
    direct.allocate_batch(taus)
    rates = []
    for _ in range(5 if n <= 2000 else 11):
        t0 = time.perf_counter()
        direct.allocate_batch(taus)
        rates.append(n / (time.perf_counter() - t0))
    out["direct_batch_per_s"] = _median(rates)
    ab, ub = direct.allocate_batch(taus)
    out["direct_batch_vs_scalar_max_abs_n"] = float(np.abs(ub - u).max())
    out["direct_batch_vs_scalar_alpha_max_abs"] = float(np.abs(ab - alpha).max())
    return out


def set_ratios(allocator, healthy) -> tuple[float, float | None]:
    """``(vol(scaled set) / vol(AMS), worst-direction gain of direct over scaled or None if infinite)``."""
    from dp_core.allocation import polytope_volume

    cfg = allocator.configuration_for(healthy=healthy)
    box = cfg.pinv_box
    ratio = polytope_volume(box.A, box.lo, box.hi) / cfg.ams.volume()
    gain = max(box.gauge(c) for c in cfg.ams.corners())
    return (0.0 if ratio < FLAT else float(ratio)), (float(gain) if math.isfinite(gain) else None)


def geometry(res: dict, vehicle, prefix: str) -> list[str]:
    """``ams_volume_ratio_{prefix}{mask}`` and ``ams_worst_gain_{prefix}{mask}`` for nominal and every single failure."""
    from dp_core.errors import UnderactuatedError

    names = vehicle.thrusters.names
    allocator = vehicle.allocator(method="direct")
    infinite = []
    for i in [None, *range(len(names))]:
        label = "nominal" if i is None else names[i]
        healthy = tuple(k != i for k in range(len(names)))
        try:
            ratio, gain = set_ratios(allocator, healthy)
        except UnderactuatedError:
            res[f"ams_volume_ratio_{prefix}{label}"] = res[f"ams_worst_gain_{prefix}{label}"] = None
            continue
        res[f"ams_volume_ratio_{prefix}{label}"] = ratio
        res[f"ams_worst_gain_{prefix}{label}"] = gain
        if gain is None:
            infinite.append(label)
    return infinite


def bench_strategies(res: dict, quick: bool) -> None:
    from dp_core.config import load_vehicle

    n = 2000 if quick else 10000
    chunk = 1000
    passes = 2 if quick else 3
    vehicle = load_vehicle()
    nominal = vehicle.allocator(method="direct")
    taus, s = random_taus(nominal, n)
    res["alloc_strategies_n_tau"] = n
    res["alloc_strategies_tau"] = (
        f"tau = s * a * z, z ~ N(0, I3), a = nominal authority {np.round(nominal.authority, 3).tolist()} "
        f"(N, N, N m), s = {s:.4f} = 1 / median AMS gauge: half outside the nominal AMS"
    )
    names = vehicle.thrusters.names
    masks = {"": tuple(True for _ in names), f"_{FAILURE}": tuple(name != FAILURE for name in names)}
    for suffix, healthy in masks.items():
        out = time_methods(vehicle, healthy, taus, chunk, passes)
        for key, value in out.items():
            res[f"alloc_{key}{suffix}"] = value
    # The six-thruster vehicle (no scaled: it refuses one-way jets): direct and the LP, nominal.
    six = load_vehicle(ROOT / "config" / "vehicle_six.yaml")
    six_alloc = six.allocator(method="direct")
    six_taus, _ = random_taus(six_alloc, n)
    out = time_methods(six, tuple(True for _ in six.thrusters.names), six_taus, chunk, 1)
    for key in (
        "direct_us",
        "clipped_us",
        "qp_us",
        "lp_us",
        "direct_lp_ratio",
        "direct_lp_alpha_max_abs_diff",
        "direct_box_violation_max_n",
        "direct_residual_max",
        "direct_us_by_case",
        "outside_ams_frac",
        "direct_batch_per_s",
    ):
        res[f"alloc_six_{key}"] = out.get(key)
    geometry(res, vehicle, "")
    infinite = geometry(res, six, "six_")
    res["ams_worst_gain_six_note"] = (
        "null = infinite: with one-way jets (L = 0) the scaled set {tau : L <= B† tau <= U} has the origin on its "
        "boundary, so along some directions scaled gives alpha = 0 where direct gives a finite force; with both "
        "antiparallel jets in use it is flat (volume ratio 0), since B† tau gives them forces of opposite signs. "
        f"Infinite for: {', '.join(infinite) or 'none'}"
    )
