"""What the nodes accept from the graph: frames, plausibility limits and counts, checked in one place.

Every check raises :class:`~dp_core.errors.InputError` naming what is wrong;
a node catches it, counts the input as rejected and keeps its last safe
behaviour. Finiteness alone is not enough: ``1e308`` is a finite float, and a
set-point, an odometry or a wrench of that size overflows the controller's
arithmetic into ``inf`` and ``NaN`` a step later (found by fuzzing the live
graph, ``test/graph/test_fuzz.py``). The limits below are far beyond any
vessel this project models, so only garbage crosses them.
"""

from __future__ import annotations

import math

from .errors import InputError

#: m, the largest |north| or |east| accepted in a set-point or an odometry:
#: a local NED frame 1000 km across (the simulator's initial position has the same range).
POSITION_LIMIT = 1.0e6
#: m/s and rad/s, the largest |u|, |v| and |r| accepted in an odometry.
VELOCITY_LIMIT = 1.0e3
#: N and N m, the largest |X|, |Y| and |N| accepted as an unconstrained demand tau_uc.
DEMAND_LIMIT = 1.0e12


def check_frame(frame_id: str, expected: str, what: str) -> None:
    """Accept ``expected`` or ``''`` (a publisher that leaves frames unset); anything else is an error."""
    if frame_id and frame_id != expected:
        shown = frame_id if len(frame_id) <= 40 else f"{frame_id[:40]}... ({len(frame_id)} characters)"
        raise InputError(f"{what} frame must be '{expected}', got '{shown}'")


def _bounded(what: str, names: str, values, limit: float, unit: str) -> None:
    for name, value in zip(names.split(), values):
        if not math.isfinite(value):
            raise InputError(f"{what}: {name} is not finite ({value})")
        if abs(value) > limit:
            raise InputError(f"{what}: |{name}| = {abs(value):.6g} {unit} exceeds {limit:g} {unit}")


def check_position(what: str, n: float, e: float) -> None:
    """North and east finite and within :data:`POSITION_LIMIT` (m)."""
    _bounded(what, "n e", (n, e), POSITION_LIMIT, "m")


def check_state(eta, nu) -> None:
    """An odometry's ``eta`` (n, e, psi) and ``nu`` (u, v, r): finite, within the position and velocity limits."""
    check_position("odometry", eta[0], eta[1])
    if not math.isfinite(eta[2]):
        raise InputError(f"odometry: psi is not finite ({eta[2]})")
    _bounded("odometry", "u v r", nu, VELOCITY_LIMIT, "m/s or rad/s")


def check_demand(tau_uc) -> None:
    """An unconstrained demand ``tau_uc`` (X, Y, N): finite and within :data:`DEMAND_LIMIT`.

    Larger demands overflow ``B† tau_uc`` to ``inf`` and the scaled command to
    ``NaN``; no controller of a real vessel asks for a teranewton.
    """
    _bounded("tau_uc", "X Y N", tau_uc, DEMAND_LIMIT, "N or N m")


def check_wrench(what: str, tau) -> None:
    """A generalised force fed back (``tau_d``): finite and within :data:`DEMAND_LIMIT`.

    Not the attainable set: with anti-windup off (the paper's experiments 2
    and 4) ``tau_d = tau_uc`` by design. Beyond the limit it is garbage, and fed
    into the anti-windup filter it would hold ``x`` off for minutes.
    """
    _bounded(what, "X Y N", tau, DEMAND_LIMIT, "N or N m")


#: Fraction of a thruster's range ``U - L`` an estimated force may lie beyond a limit.
ESTIMATE_TOLERANCE = 0.05


def clamp_estimates(forces, L, U, what: str, tolerance: float = ESTIMATE_TOLERANCE) -> list[float]:
    """Estimated per-thruster forces (N) clamped into ``[L_i, U_i]``; beyond ``tolerance (U - L)`` an error.

    A stuck thruster's force is estimated from noisy feedback: one stuck at
    its limit reads a little beyond it, which is the limit. Far beyond it
    (1e308 N) it is no estimate of anything.
    """
    if len(forces) != len(L):
        raise InputError(f"{what} must have {len(L)} entries (one per thruster), got {len(forces)}")
    out = []
    for i, (f, lo, hi) in enumerate(zip(forces, L, U)):
        f = float(f)
        slack = tolerance * (hi - lo)
        if not (math.isfinite(f) and lo - slack <= f <= hi + slack):
            raise InputError(
                f"{what}[{i}] = {f} N is outside the thruster's limits [{lo:g}, {hi:g}] N (by more than {slack:g} N)"
            )
        out.append(min(max(f, lo), hi))
    return out


def check_counts(pairs) -> dict[str, int]:
    """``(key, value)`` string pairs of a status message as counts: every value a decimal integer >= 0."""
    out = {}
    for key, value in pairs:
        text = str(value).strip()
        if not text.isdecimal() or not text.isascii():
            raise InputError(f"count of {key[:60]!r} must be a non-negative integer, got {text[:60]!r}")
        out[str(key)] = int(text)
    return out


def check_per_thruster(what: str, n: int, **arrays) -> None:
    """Each named array has one entry per thruster (``n``); every float in them is finite."""
    for name, values in arrays.items():
        if len(values) != n:
            raise InputError(f"{what}: {name} must have {n} entries (one per thruster), got {len(values)}")
        if any(isinstance(v, float) and not math.isfinite(v) for v in values):
            raise InputError(f"{what}: {name} must be finite")


def check_finite(what: str, values) -> None:
    """Every value finite."""
    if not all(math.isfinite(float(v)) for v in values):
        raise InputError(f"{what}: values must be finite, got {list(values)[:8]}")
