"""Figures of a recorded run, modelled on the paper's Figs. 7-14 (matplotlib, Agg backend).

One set per bag, each a PNG of fixed size (:data:`FIGSIZE` at :data:`DPI`,
i.e. :data:`PIXELS`):

- ``positions.png``: n, e, psi demanded and actual (Figs. 7, 9, 11, 13, top);
- ``velocities.png``: u, v, r demanded (nu_ref = P e_p) and actual (middle);
- ``forces.png``: X, Y, N, the unconstrained tau_uc against tau_d (bottom);
- ``thrusters.png``: every thruster's commanded and applied force with the
  +-limit lines (Figs. 8, 10, 12, 14);
- ``alpha.png``: the scaling factor alpha with the fault and set-point events.

Angles are drawn in degrees (psi unwrapped), everything else in SI units.
Every figure is drawn from a :class:`dp_core.rundata.RunData` (``load_run``);
a figure whose topics are missing from the bag is skipped, not faked.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dp_core.metrics import tracking_error  # noqa: E402
from dp_core.rundata import RunData  # noqa: E402

FIGSIZE = (10.0, 7.5)  # inches
DPI = 100
PIXELS = (int(FIGSIZE[0] * DPI), int(FIGSIZE[1] * DPI))  # (width, height) of every PNG

#: figure name -> the topics it is drawn from (all of them needed).
FIGURES = {
    "positions": ("/dp/sim/odom", "/dp/controller/status"),
    "velocities": ("/dp/sim/odom", "/dp/controller/status"),
    "forces": ("/dp/allocation",),
    "thrusters": ("/dp/allocation",),
    "alpha": ("/dp/allocation",),
}

DEG = 180.0 / math.pi
#: Above this multiple of the limit, a commanded force is drawn off-scale (noted in the panel).
OFF_SCALE = 4.0
EVENT_STYLE = {
    "setpoint": dict(color="tab:green", linestyle="--"),
    "fault": dict(color="tab:red", linestyle="-"),
    "restore": dict(color="tab:purple", linestyle="-"),
    "accommodate": dict(color="tab:orange", linestyle=":"),
}


def new_figure(nrows: int, ncols: int = 1):
    fig, axes = plt.subplots(nrows, ncols, figsize=FIGSIZE, dpi=DPI, sharex=True, squeeze=False)
    return fig, axes.ravel()


def save_figure(fig, path: Path, title: str) -> Path:
    fig.suptitle(title)
    # A fixed canvas: no bbox_inches="tight", which would change the pixel size.
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=DPI, format="png")
    plt.close(fig)
    return path


def _step_times(run: RunData) -> np.ndarray:
    return run.t[: run.steps]


def psi_unwrapped(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """Actual heading unwrapped (N+1,) and demanded heading on the same branch (N,), in degrees."""
    psi = np.unwrap(run.eta[:, 2])
    ref = psi[: run.steps] + tracking_error(run.eta_ref, run.eta[: run.steps])[:, 2]
    return psi * DEG, ref * DEG


def finish_axes(ax, ylabel: str, legend_loc: str = "best", legend_size: str = "small") -> None:
    """The y label, grid and legend every panel has."""
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc=legend_loc, fontsize=legend_size)


def plot_positions(run: RunData, path: Path, title: str) -> Path:
    fig, axes = new_figure(3)
    psi, psi_ref = psi_unwrapped(run)
    ts = _step_times(run)
    rows = [
        ("n [m]", run.eta[:, 0], run.eta_ref[:, 0]),
        ("e [m]", run.eta[:, 1], run.eta_ref[:, 1]),
        ("ψ [deg]", psi, psi_ref),
    ]
    for ax, (label, actual, demanded) in zip(axes, rows):
        ax.step(ts, demanded, where="post", color="tab:gray", linestyle="--", label="demanded η_ref")
        ax.plot(run.t, actual, color="tab:blue", label="actual η")
        finish_axes(ax, label)
    axes[-1].set_xlabel("time t [s]")
    return save_figure(fig, path, title)


def plot_velocities(run: RunData, path: Path, title: str) -> Path:
    fig, axes = new_figure(3)
    ts = _step_times(run)
    scale = (1.0, 1.0, DEG)
    for i, (ax, label) in enumerate(zip(axes, ("u [m/s]", "v [m/s]", "r [deg/s]"))):
        ax.plot(ts, run.nu_ref[:, i] * scale[i], color="tab:gray", linestyle="--", label="demanded ν_ref = P e_p")
        ax.plot(run.t, run.nu[:, i] * scale[i], color="tab:blue", label="actual ν")
        finish_axes(ax, label)
    axes[-1].set_xlabel("time t [s]")
    return save_figure(fig, path, title)


def plot_forces(run: RunData, path: Path, title: str, B: np.ndarray | None = None) -> Path:
    """tau_uc and tau_d; with the configuration matrix B also the actual B u_applied."""
    fig, axes = new_figure(3)
    ts = _step_times(run)
    actual = None
    if B is not None and np.isfinite(run.u_applied).all():
        actual = run.u_applied @ np.asarray(B).T
    for i, (ax, label) in enumerate(zip(axes, ("X [N]", "Y [N]", "N [N m]"))):
        ax.plot(ts, run.tau_uc[:, i], color="tab:gray", linestyle="--", label="unconstrained τ_uc")
        ax.plot(ts, run.tau_d[:, i], color="tab:red", label="demanded τ_d = α τ_uc")
        if actual is not None:
            ax.plot(ts, actual[:, i], color="tab:blue", linestyle=":", linewidth=1.5, label="actual τ = B u_applied")
        finish_axes(ax, label)
    axes[-1].set_xlabel("time t [s]")
    return save_figure(fig, path, title)


def plot_thrusters(run: RunData, path: Path, title: str) -> Path:
    n = len(run.names)
    ncols = 2 if n > 1 else 1
    fig, axes = new_figure(math.ceil(n / ncols), ncols)
    ts = _step_times(run)
    for i, ax in enumerate(axes):
        if i >= n:
            ax.set_visible(False)
            continue
        lo, hi = float(run.L[i]), float(run.U[i])
        ax.plot(ts, run.u_cmd[:, i], color="tab:blue", label="commanded u")
        if np.isfinite(run.u_applied[:, i]).any():
            ax.plot(ts, run.u_applied[:, i], color="tab:orange", linestyle="--", label="applied (clipped, failed = 0)")
        if math.isfinite(lo) and math.isfinite(hi):
            ax.axhline(hi, color="tab:red", linestyle=":", label=f"limits {lo:g} / +{hi:g} N")
            ax.axhline(lo, color="tab:red", linestyle=":")
            peak = float(np.nanmax(np.abs(run.u_cmd[:, i]), initial=0.0))
            bound = OFF_SCALE * max(abs(lo), abs(hi))
            if peak > bound:
                ax.set_ylim(-bound, bound)
                ax.text(
                    0.01,
                    0.03,
                    f"off-scale: max |u| = {peak:,.0f} N",
                    transform=ax.transAxes,
                    fontsize="small",
                    color="tab:red",
                )
        ax.set_title(run.names[i], fontsize="medium")
        finish_axes(ax, "force [N]", legend_loc="upper right", legend_size="x-small")
    for ax in axes[-ncols:]:
        ax.set_xlabel("time t [s]")
    return save_figure(fig, path, title)


def plot_alpha(run: RunData, path: Path, title: str, events=()) -> Path:
    fig, axes = new_figure(1)
    ax = axes[0]
    ax.step(_step_times(run), run.alpha, where="post", color="tab:blue", label="α (τ_d = α τ_uc)")
    seen = set()
    for event in events:
        style = EVENT_STYLE.get(event.kind, dict(color="black", linestyle="-."))
        label = f"{event.text} (t = {event.t:g} s)"
        if label in seen:
            continue
        seen.add(label)
        ax.axvline(event.t, linewidth=1.5, label=label, **style)
    ax.set_ylim(-0.05, 1.1)
    ax.set_xlabel("time t [s]")
    finish_axes(ax, "scaling factor α [-]", legend_loc="lower right")
    return save_figure(fig, path, title)


def plot_run(
    run: RunData, out_dir: Path, events=(), missing=(), scenario: str | None = None, B: np.ndarray | None = None
) -> tuple[dict[str, Path], dict[str, list[str]]]:
    """Write every figure whose topics are present; ``({name: path}, {skipped name: [missing topics]})``.

    ``B``: the thruster configuration matrix, for the actual generalised force in ``forces.png``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = scenario or run.scenario
    titles = {
        "positions": f"{name}: positions, demanded and actual",
        "velocities": f"{name}: velocities, demanded ν_ref and actual",
        "forces": f"{name}: generalised forces, τ_uc, τ_d" + (" and actual B u" if B is not None else ""),
        "thrusters": f"{name}: thruster forces and limits",
        "alpha": f"{name}: scaling factor α and events",
    }
    drawers = {
        "positions": plot_positions,
        "velocities": plot_velocities,
        "forces": lambda r, p, t: plot_forces(r, p, t, B),
        "thrusters": plot_thrusters,
        "alpha": lambda r, p, t: plot_alpha(r, p, t, events),
    }
    written: dict[str, Path] = {}
    skipped: dict[str, list[str]] = {}
    for fig_name, topics in FIGURES.items():
        lacking = [t for t in topics if t in missing]
        if lacking or run.steps == 0:
            skipped[fig_name] = lacking or ["(no control steps recorded)"]
            continue
        written[fig_name] = drawers[fig_name](run, out_dir / f"{fig_name}.png", titles[fig_name])
    return written, skipped


def png_size(path: Path) -> tuple[int, int]:
    """``(width, height)`` from a PNG's IHDR; raises ValueError if it is not a PNG."""
    head = Path(path).read_bytes()[:24]
    if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError(f"{path} is not a PNG file")
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


# ---------------------------------------------------------------- allocation methods

#: Colour of each allocation method in the comparison figures.
METHOD_COLORS = {"scaled": "tab:blue", "clipped": "tab:orange", "qp": "tab:green", "direct": "tab:red"}


def plot_allocation_sets(configs: dict, path: Path, slices=((2, 0.0), (0, 0.0))) -> Path:
    """The AMS against the scaled set ``{L <= B† tau <= U}`` as planar slices, one row per configuration.

    ``configs``: label -> :class:`dp_core.allocation.AllocatorConfiguration`;
    ``slices``: ``(axis, value)`` pairs, one column each: axis 2 cuts at
    ``N = value`` (drawn in X, Y), axis 0 at ``X = value`` (in Y, N), axis 1
    at ``Y = value`` (in X, N).
    """
    from dp_core.allocation import slice_polygon

    fig, axes = plt.subplots(len(configs), len(slices), figsize=FIGSIZE, dpi=DPI, squeeze=False)
    labels = ("X [N]", "Y [N]", "N [N m]")
    for row, (label, cfg) in zip(axes, configs.items()):
        for ax, (axis, value) in zip(row, slices):
            keep = [i for i in range(3) if i != axis]
            for slabs, name, color, hatch in (
                (cfg.ams.slabs, "attainable set (direct)", "tab:red", None),
                (cfg.pinv_box, "scaled set {L ≤ B†τ ≤ U}", "tab:blue", "//"),
            ):
                poly = slice_polygon(slabs.A, slabs.lo, slabs.hi, axis=axis, value=value)
                if not len(poly):
                    continue
                closed = np.vstack([poly, poly[:1]])
                ax.fill(closed[:, 0], closed[:, 1], color=color, alpha=0.15, hatch=hatch)
                ax.plot(closed[:, 0], closed[:, 1], color=color, label=name, linestyle="-" if hatch is None else "--")
            sym = (("X", "N"), ("Y", "N"), ("N", "N m"))
            ax.set_title(f"{label}: slice at {sym[axis][0]} = {value:.3g} {sym[axis][1]}", fontsize="medium")
            ax.set_xlabel(labels[keep[0]])
            finish_axes(ax, labels[keep[1]], legend_size="x-small")
    return save_figure(fig, path, "Attainable set (AMS) against the scaled set, planar slices")


def plot_method_alpha(runs: dict, path: Path, title: str) -> Path:
    """One plot for every method of a case: alpha (or the scale s of tau_d along tau_uc) and the direction error."""
    fig, (top, bottom) = new_figure(2)
    for method, run in runs.items():
        color = METHOD_COLORS.get(method)
        ts = _step_times(run)
        top.step(ts, run.alpha, where="post", color=color, label=method)
        err = run.direction_error if run.direction_error is not None else np.zeros(run.steps)
        bottom.step(ts, np.degrees(err), where="post", color=color, label=method)
    # Zoom on where anything happens: up to 10 s after the last step a method was saturated or turned tau_d.
    last = 0.0
    for run in runs.values():
        err = run.direction_error if run.direction_error is not None else np.zeros(run.steps)
        busy = np.flatnonzero((run.alpha < 1.0) | (err > 0.0))
        if len(busy):
            last = max(last, float(_step_times(run)[busy[-1]]))
    end = max(float(run.t[-1]) for run in runs.values())
    if 0.0 < last < end - 10.0:
        top.set_xlim(0.0, last + 10.0)
    top.set_ylim(-0.05, 1.1)
    finish_axes(top, "α or scale s [-]", legend_loc="lower right")
    finish_axes(bottom, "direction error [deg]", legend_loc="upper right")
    bottom.set_xlabel("time t [s]")
    return save_figure(fig, path, title)
