"""The console's alarms, raised from ``diagnostics`` and acknowledged by the operator.

Every status entry that leaves OK raises an alarm (a new ``id`` per raise). The rules are the
usual ones of an alarm list on a bridge: an operator must see every ERROR, so an alarm that has
been an ERROR (or a STALE: a node that stopped reporting) since it was last acknowledged stays
listed until someone acknowledges it, even once it has cleared; a WARN that clears, or any alarm
that is both cleared and acknowledged, goes. While an entry stays non-OK its alarm follows it: a
new level or message updates the alarm, and one that becomes an ERROR (or a WARN that goes
STALE) must be acknowledged anew, since what the operator acknowledged was less.

Fed from other threads (the rclpy executor, a bag's playback), read by the web app: every
method takes the store's lock. The list is bounded: beyond ``max_alarms`` the oldest cleared
alarms go first, then the oldest of all.
"""

from __future__ import annotations

import threading
from dataclasses import asdict, dataclass

from dp_console.backend import Outcome

#: diagnostic_msgs/DiagnosticStatus levels.
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}
#: Alarms that stay until acknowledged, even once cleared.
LATCHING = (ERROR, STALE)
#: The default bound on the alarms kept.
MAX_ALARMS = 500


@dataclass
class Alarm:
    """One raise of a status entry: ``time`` [s] of the raise (or of its last change of level)."""

    id: int
    time: float
    level: int
    name: str
    message: str
    active: bool = True
    acknowledged: bool = False
    #: Has been an ERROR or STALE since it was last acknowledged: it stays until acknowledged.
    latched: bool = False

    def json(self) -> dict:
        out = asdict(self)
        del out["latched"]
        out["level"] = LEVEL_NAMES.get(self.level, str(self.level))
        return out


def _needs_new_acknowledgement(old: int, new: int) -> bool:
    """An entry that became an ERROR, or a WARN that went STALE: more than what was acknowledged."""
    return new != old and (new == ERROR or (new == STALE and old == WARN))


class AlarmStore:
    """The alarm list: ``update`` from diagnostics, ``acknowledge`` by id, ``list`` for the state."""

    def __init__(self, max_alarms: int = MAX_ALARMS):
        if max_alarms < 1:
            raise ValueError(f"max_alarms must be at least 1, got {max_alarms}")
        self.max_alarms = max_alarms
        self._lock = threading.Lock()
        self._alarms: dict[int, Alarm] = {}  # by id, in the order raised
        self._active: dict[str, int] = {}  # entry name -> id of its active alarm
        self._next_id = 1
        self._version = 0

    @property
    def version(self) -> int:
        """Grows with every change of the list (a raise, a clear, an update, an acknowledgement)."""
        with self._lock:
            return self._version

    def update(self, name: str, level: int, message: str, t: float) -> None:
        """Entry ``name`` reports ``level`` (0 OK, 1 WARN, 2 ERROR, 3 STALE) with ``message`` at time ``t`` [s]."""
        level = int(level)
        with self._lock:
            current = self._alarms.get(self._active.get(name, 0))
            if level == OK:
                if current is not None:
                    self._clear(current)
                return
            if current is None:
                self._raise(name, level, message, t)
                return
            if level == current.level and message == current.message:
                return  # the same report again (diagnostics come at 1 Hz)
            if _needs_new_acknowledgement(current.level, level):
                current.acknowledged = False
            if level != current.level:
                current.time = t
            current.level = level
            current.message = message
            current.latched = current.latched or (level in LATCHING and not current.acknowledged)
            self._version += 1

    def acknowledge(self, alarm_id) -> Outcome:
        """Acknowledge alarm ``alarm_id``; a cleared one then goes. Unknown ids are refused, with the reason."""
        with self._lock:
            alarm = self._alarms.get(alarm_id) if isinstance(alarm_id, int) and not isinstance(alarm_id, bool) else None
            if alarm is None:
                return Outcome(False, f"id: no alarm {alarm_id!r} (acknowledged and cleared already, or never raised)")
            if alarm.acknowledged:
                return Outcome(True, f"alarm {alarm.id} ({alarm.name}) was acknowledged already")
            alarm.acknowledged = True
            alarm.latched = False
            if not alarm.active:
                del self._alarms[alarm.id]
            self._version += 1
            return Outcome(True, f"alarm {alarm.id} ({alarm.name}) acknowledged")

    def list(self) -> list[dict]:
        """The alarms shown, newest first, as JSON-able dicts (``level`` by name: WARN, ERROR, STALE)."""
        with self._lock:
            return [a.json() for a in reversed(self._alarms.values())]

    def reset(self) -> None:
        """Forget every alarm and start the ids again (a bag replayed from its start raises the same ids)."""
        with self._lock:
            self._alarms.clear()
            self._active.clear()
            self._next_id = 1
            self._version += 1

    # ------------------------------------------------------------ under the lock

    def _raise(self, name: str, level: int, message: str, t: float) -> None:
        alarm = Alarm(self._next_id, float(t), level, name, message, latched=level in LATCHING)
        self._next_id += 1
        self._alarms[alarm.id] = alarm
        self._active[name] = alarm.id
        self._version += 1
        while len(self._alarms) > self.max_alarms:
            self._evict()

    def _clear(self, alarm: Alarm) -> None:
        alarm.active = False
        del self._active[alarm.name]
        if not alarm.latched:
            del self._alarms[alarm.id]
        self._version += 1

    def _evict(self) -> None:
        victim = next((a for a in self._alarms.values() if not a.active), None)
        if victim is None:
            victim = next(iter(self._alarms.values()))
            del self._active[victim.name]
        del self._alarms[victim.id]
