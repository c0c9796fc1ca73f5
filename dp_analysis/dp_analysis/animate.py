"""``dp-replay BAG --animate FILE.gif``: a top-down animation of a run, from the bag alone.

A map view (east to the right, north up) of the vessel's outline at its pose,
one arrow per thruster scaled by its applied force (full length at its limit,
the limits drawn as a thin bar along the thruster's axis; green, orange at a
limit or while alpha < 1, red when failed), the set-point, the trail, alpha
and the time, the current, and fault events as captions. ``.gif`` is written
with Pillow; ``.mp4`` with ffmpeg where matplotlib finds it.

The geometry comes from the bag's run description (custom data ``dp_run``:
thruster positions and directions, limits, current), written by ``dp-run``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from dp_analysis.bag import BagError
from dp_core.geometry import body_to_world, hull_outline, limit_of

GREEN = "#1a9e40"
ORANGE = "#f08c0d"
RED = "#d41a1a"
#: Arrow length at a thruster's limit, as a fraction of the hull length.
ARROW_AT_LIMIT = 0.45
CAPTION_SECONDS = 6.0


class Progress:
    """A progress bar on stderr: a redrawn line on a terminal, a line per tenth otherwise."""

    def __init__(self, total: int, what: str, enabled: bool = True):
        self.total, self.what, self.enabled = total, what, enabled
        self.tty = sys.stderr.isatty()
        self.start = time.monotonic()
        self._decile = -1

    def show(self, done: int) -> None:
        if not self.enabled:
            return
        frac = done / self.total if self.total else 1.0
        line = f"[{'#' * int(30 * frac):<30}] {done}/{self.total} {self.what}  {time.monotonic() - self.start:5.1f} s"
        if self.tty:
            sys.stderr.write("\r" + line + ("\n" if done >= self.total else ""))
            sys.stderr.flush()
        elif int(frac * 10) > self._decile:
            self._decile = int(frac * 10)
            print(line, file=sys.stderr, flush=True)


def writer_for(path: Path, fps: float):
    """The matplotlib writer for ``path``'s suffix; BagError naming what is missing otherwise."""
    from matplotlib import animation

    suffix = path.suffix.lower()
    if suffix == ".gif":
        return animation.PillowWriter(fps=fps)
    if suffix == ".mp4":
        if not animation.writers.is_available("ffmpeg"):
            raise BagError(f"--animate {path}: no .mp4 writer here (matplotlib finds no ffmpeg); write a .gif instead")
        return animation.FFMpegWriter(fps=fps, codec="h264", bitrate=2400)
    raise BagError(
        f"--animate {path}: the file must end in .gif (or .mp4 where ffmpeg exists), got {suffix or 'no suffix'}"
    )


def _geometry(info: dict, n: int):
    """Thruster positions and directions from the run description; a ring for bags that lack them."""
    if info.get("positions") and info.get("directions") and len(info["positions"]) == n:
        return np.asarray(info["positions"], dtype=float), np.asarray(info["directions"], dtype=float)
    angles = np.linspace(0, 2 * math.pi, n, endpoint=False) + math.pi / 4
    return 0.5 * np.column_stack((np.cos(angles), np.sin(angles))), np.column_stack((np.cos(angles), np.sin(angles)))


def frame_count(duration: float, fps: float, speed: float) -> int:
    """Frames for ``duration`` s of run at ``speed`` run-seconds per video-second: one per 1/fps, both ends included."""
    return int(math.floor(duration / speed * fps + 1e-9)) + 1


def animate(
    recording, path: Path, *, fps: float = 10.0, speed: float | None = None, dpi: int = 100, progress: bool = True
) -> dict:
    """Write the animation of ``recording`` (:func:`dp_analysis.analysis.open_bag`) to ``path``; returns what was written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    run, info = recording.run, recording.info
    for name in ("/dp/sim/odom", "/dp/sim/thruster_force"):
        if name in recording.missing:
            raise BagError(f"--animate needs {name}, missing in {recording.bag}")
    path = Path(path)
    writer = writer_for(path, fps)
    duration = float(run.t[-1] - run.t[0]) if len(run.t) > 1 else 0.0
    speed = speed if speed is not None else max(1.0, duration / 20.0)
    frames = frame_count(duration, fps, speed)
    n = len(run.names)
    positions, directions = _geometry(info, n)
    hull = hull_outline(positions)
    hull_length = float(np.ptp(hull[:, 0]))
    arrow_len = ARROW_AT_LIMIT * hull_length
    L = np.where(np.isfinite(run.L), run.L, -1.0)
    U = np.where(np.isfinite(run.U), run.U, 1.0)
    eta, t = run.eta, run.t - run.t[0]
    healthy_alloc = run.healthy if len(run.healthy) else np.ones((0, n), dtype=bool)
    # Events in the run's time (a real-time bag stamps some with the wall clock).
    faults = [
        e if e.t <= duration + 1.0 else type(e)(e.t - float(run.t[0]), e.kind, e.text)
        for e in recording.events
        if e.kind in ("fault", "restore", "accommodate")
    ]
    physically_failed_from = {}
    for e in faults:
        if e.kind in ("fault", "restore"):
            physically_failed_from.setdefault(e.text.split()[0], []).append((e.t, e.kind == "fault"))

    # Fixed axes around everything the run visits.
    pts = [eta[:, :2]]
    if np.isfinite(run.eta_ref).all() and len(run.eta_ref):
        pts.append(run.eta_ref[:, :2])
    allp = np.vstack(pts)
    margin = 1.5 * hull_length + 1.0
    n_lo, e_lo = allp.min(axis=0) - margin
    n_hi, e_hi = allp.max(axis=0) + margin

    fig, ax = plt.subplots(figsize=(8, 6), dpi=dpi)
    fig.subplots_adjust(left=0.09, right=0.97, bottom=0.09, top=0.86)
    # Equal scales: widen the shorter side of the box to the axes' aspect.
    box_aspect = (0.86 - 0.09) * 6 / ((0.97 - 0.09) * 8)
    span_e, span_n = e_hi - e_lo, n_hi - n_lo
    if span_n / span_e < box_aspect:
        grow = (box_aspect * span_e - span_n) / 2
        n_lo, n_hi = n_lo - grow, n_hi + grow
    else:
        grow = (span_n / box_aspect - span_e) / 2
        e_lo, e_hi = e_lo - grow, e_hi + grow
    ax.set_xlim(e_lo, e_hi)
    ax.set_ylim(n_lo, n_hi)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("east e (m)")
    ax.set_ylabel("north n (m)")
    ax.grid(True, color="#e4e4e4", linewidth=0.6)
    fig.suptitle(
        f"{run.scenario}: top-down view; thrust arrows reach the grey bars' ends at the limits", fontsize=10, y=0.985
    )
    (trail,) = ax.plot([], [], color="#777777", linewidth=1.0, label="trail")
    hull_patch = Polygon(
        np.zeros((len(hull), 2)), closed=True, facecolor="#cfdcf0", edgecolor="#1f3f7a", linewidth=1.4, zorder=3
    )
    ax.add_patch(hull_patch)
    limit_bars = [ax.plot([], [], color="#c8c8c8", linewidth=1.2, solid_capstyle="butt", zorder=4)[0] for _ in range(n)]
    (failed_marks,) = ax.plot(
        [], [], marker="X", color=RED, markersize=9, linestyle="none", zorder=7, label="failed thruster"
    )
    arrows = [
        ax.annotate(
            "",
            xy=(0, 0),
            xytext=(0, 0),
            zorder=5,
            arrowprops=dict(arrowstyle="-|>", color=GREEN, linewidth=2.0, mutation_scale=12),
        )
        for _ in range(n)
    ]
    (sp_marker,) = ax.plot(
        [],
        [],
        marker="x",
        color="#8c26bf",
        markersize=10,
        markeredgewidth=2,
        linestyle="none",
        label="set-point",
        zorder=6,
    )
    (sp_heading,) = ax.plot([], [], color="#8c26bf", linewidth=1.5, zorder=6)
    cur = info.get("current") or {}
    if cur.get("speed"):
        d = math.radians(float(cur.get("direction_deg", 0.0)))
        base = (e_lo + 0.1 * (e_hi - e_lo), n_lo + 0.1 * (n_hi - n_lo))
        k = 0.08 * (e_hi - e_lo) / max(float(cur["speed"]), 1e-9) * float(cur["speed"])
        ax.annotate(
            "",
            xy=(base[0] + k * math.sin(d), base[1] + k * math.cos(d)),
            xytext=base,
            arrowprops=dict(arrowstyle="-|>", color="#0099cc", linewidth=2.0),
        )
        ax.text(
            base[0], base[1] - 0.04 * (n_hi - n_lo), f"current {float(cur['speed']):g} m/s", color="#0099cc", fontsize=8
        )
    status = fig.text(0.09, 0.875, "", va="bottom", ha="left", fontsize=10, family="monospace")
    caption = ax.text(
        0.5,
        0.02,
        "",
        transform=ax.transAxes,
        va="bottom",
        ha="center",
        fontsize=10,
        color=RED,
        bbox=dict(facecolor="white", edgecolor=RED, alpha=0.9),
    )
    ax.legend(loc="upper right", fontsize=8)

    def physically_failed(name: str, at: float) -> bool:
        state = False
        for t_e, failed in physically_failed_from.get(name, []):
            if t_e <= at:
                state = failed
        return state

    bar = Progress(frames, "frames", progress)
    trail_steps = int(round(30.0 / run.dt))
    with writer.saving(fig, str(path), dpi):
        for f in range(frames):
            tf = min(duration, f * speed / fps)
            k = int(min(len(t) - 1, max(0, round(tf / run.dt))))
            j = min(k, run.steps - 1)  # per-step arrays have one entry fewer
            pose = eta[k]
            world = body_to_world(hull, pose)
            hull_patch.set_xy(world[:, ::-1])
            tr = eta[max(0, k - trail_steps) : k + 1]
            trail.set_data(tr[:, 1], tr[:, 0])
            forces = run.u_applied[j] if j >= 0 else np.zeros(n)
            alpha = float(run.alpha[j]) if j >= 0 else 1.0
            failed_at = []
            for i in range(n):
                u = float(forces[i]) if np.isfinite(forces[i]) else 0.0
                lim = limit_of(u, L[i], U[i])
                # The bar spans both limits: -|L| behind the thruster, U ahead (arrows reach its ends at the limits).
                lo = body_to_world(positions[i] - directions[i] * arrow_len, pose)[0]
                hi = body_to_world(positions[i] + directions[i] * arrow_len, pose)[0]
                start = body_to_world(positions[i], pose)[0]
                end = body_to_world(positions[i] + directions[i] * (u / lim) * arrow_len, pose)[0] if lim > 0 else start
                limit_bars[i].set_data([lo[1], hi[1]], [lo[0], hi[0]])
                ok = bool(healthy_alloc[j][i]) if j >= 0 and len(healthy_alloc) else True
                ok = ok and not physically_failed(run.names[i], float(t[k]))
                colour = RED if not ok else ORANGE if (alpha < 1.0 or abs(u) >= 0.999 * lim) else GREEN
                if not ok:
                    failed_at.append(start)
                arrows[i].xy = (end[1], end[0])
                arrows[i].set_position((start[1], start[0]))
                arrows[i].arrow_patch.set_color(colour)
            failed_marks.set_data([p[1] for p in failed_at], [p[0] for p in failed_at])
            if j >= 0 and np.isfinite(run.eta_ref[j]).all():
                ref = run.eta_ref[j]
                sp_marker.set_data([ref[1]], [ref[0]])
                h = 0.6 * hull_length
                sp_heading.set_data([ref[1], ref[1] + h * math.sin(ref[2])], [ref[0], ref[0] + h * math.cos(ref[2])])
            status.set_text(
                f"t = {t[k]:6.1f} s   alpha = {alpha:5.3f}   "
                f"n = {pose[0]:6.2f} m  e = {pose[1]:6.2f} m  psi = {math.degrees(pose[2]):6.1f} deg"
            )
            recent = [e for e in faults if e.t <= t[k] < e.t + CAPTION_SECONDS]
            caption.set_text("\n".join(f"t = {e.t:.1f} s: {e.text}" for e in recent[-2:]))
            caption.set_visible(bool(recent))
            writer.grab_frame()
            bar.show(f + 1)
    width, height = fig.canvas.get_width_height()
    plt.close(fig)
    return {"file": str(path), "frames": frames, "fps": fps, "speed": speed, "width": width, "height": height}
