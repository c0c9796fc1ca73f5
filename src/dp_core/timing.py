"""The control-step time base, one rule for the scenario, the runner and every node.

``t_k = k / control_rate``, carried in messages as an integer of nanoseconds
rounded to the nearest. A time ``t`` belongs to the first step at or after it:
an event at ``t`` acts from that step on, and a stamp ``t_k`` (which is at most
half a nanosecond off ``k / rate``) maps back to exactly ``k``.
"""

from __future__ import annotations

import math

#: Slack, in steps, for times that sit on a step up to rounding: far above the
#: half-nanosecond of a stamp (1e-8 steps at 20 Hz) and far below any real offset.
STEP_TOLERANCE = 1e-6


def step_time_ns(k: int, rate: float) -> int:
    """The stamp of control step ``k`` in integer nanoseconds: ``round(k / rate * 1e9)``."""
    return round(k * 1e9 / rate)


def step_at(t: float, rate: float) -> int:
    """The first control step ``k >= 0`` with ``t_k >= t`` (``t`` in s)."""
    return max(0, math.ceil(t * rate - STEP_TOLERANCE))


def step_of_ns(ns: int, rate: float) -> int:
    """The step a stamp of ``ns`` nanoseconds belongs to; the inverse of :func:`step_time_ns`."""
    return step_at(ns * 1e-9, rate)
