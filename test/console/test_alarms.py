"""The alarm list's rules (dp_console.alarms): raise, clear, escalate, acknowledge, and what stays shown."""

from __future__ import annotations

import threading

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dp_console.alarms import ERROR, OK, STALE, WARN, AlarmStore


def _only(store: AlarmStore) -> dict:
    alarms = store.list()
    assert len(alarms) == 1, alarms
    return alarms[0]


def test_a_non_ok_entry_raises_an_alarm_with_its_details():
    store = AlarmStore()
    store.update("allocator: thruster a", ERROR, "failed", 12.5)
    a = _only(store)
    assert a["level"] == "ERROR" and a["name"] == "allocator: thruster a" and a["message"] == "failed"
    assert a["time"] == 12.5 and a["active"] and not a["acknowledged"]
    store.update("allocator: thruster a", ERROR, "failed", 13.5)  # the same report at 1 Hz: nothing new
    assert _only(store) == a


def test_an_unacknowledged_error_stays_until_acknowledged_even_if_it_has_cleared():
    store = AlarmStore()
    store.update("x", ERROR, "broken", 1.0)
    alarm_id = _only(store)["id"]
    store.update("x", OK, "fine", 2.0)
    a = _only(store)
    assert a["id"] == alarm_id and not a["active"] and not a["acknowledged"]
    assert store.acknowledge(alarm_id).ok
    assert store.list() == []


def test_an_error_that_falls_back_to_warn_before_clearing_still_waits_for_its_acknowledgement():
    store = AlarmStore()
    store.update("x", ERROR, "stopped", 1.0)
    store.update("x", WARN, "recovering", 2.0)
    store.update("x", OK, "", 3.0)
    a = _only(store)
    assert not a["active"] and not a["acknowledged"] and a["level"] == "WARN"
    store.acknowledge(a["id"])
    assert store.list() == []


def test_a_stale_entry_latches_like_an_error():
    store = AlarmStore()
    store.update("x", STALE, "no report", 1.0)
    store.update("x", OK, "", 2.0)
    assert not _only(store)["active"]


def test_an_acknowledged_alarm_goes_when_it_clears_and_a_cleared_warning_goes_at_once():
    store = AlarmStore()
    store.update("x", ERROR, "broken", 1.0)
    store.acknowledge(_only(store)["id"])
    a = _only(store)
    assert a["acknowledged"] and a["active"]  # acknowledged, still there while it lasts
    store.update("x", OK, "", 2.0)
    assert store.list() == []
    store.update("w", WARN, "late", 3.0)
    store.update("w", OK, "", 4.0)
    assert store.list() == []


def test_an_escalation_to_error_must_be_acknowledged_anew():
    store = AlarmStore()
    store.update("x", WARN, "slow", 1.0)
    alarm_id = _only(store)["id"]
    store.acknowledge(alarm_id)
    store.update("x", WARN, "slower", 2.0)  # a new message at the same level keeps the acknowledgement
    assert _only(store)["acknowledged"] and _only(store)["message"] == "slower"
    store.update("x", ERROR, "stopped", 3.0)
    a = _only(store)
    assert a["id"] == alarm_id and a["level"] == "ERROR" and a["time"] == 3.0 and not a["acknowledged"]
    store.acknowledge(alarm_id)
    store.update("x", WARN, "recovering", 4.0)  # a de-escalation keeps it
    assert _only(store)["acknowledged"] and _only(store)["level"] == "WARN"


def test_a_new_raise_after_a_clear_is_a_new_alarm():
    store = AlarmStore()
    store.update("x", ERROR, "first", 1.0)
    first = _only(store)["id"]
    store.update("x", OK, "", 2.0)
    store.update("x", ERROR, "second", 3.0)
    alarms = store.list()
    assert [a["message"] for a in alarms] == ["second", "first"]  # newest first
    assert alarms[0]["id"] != first and alarms[0]["active"] and not alarms[1]["active"]


def test_acknowledging_an_unknown_id_is_refused_with_the_reason():
    store = AlarmStore()
    store.update("x", ERROR, "broken", 1.0)
    for bad in (999, "1", None, True):
        outcome = store.acknowledge(bad)
        assert not outcome.ok and "no alarm" in outcome.reason
    alarm_id = _only(store)["id"]
    assert store.acknowledge(alarm_id).ok
    again = store.acknowledge(alarm_id)
    assert again.ok and "already" in again.reason


def test_the_list_is_bounded_cleared_ones_going_first():
    store = AlarmStore(max_alarms=5)
    for i in range(4):
        store.update(f"old{i}", ERROR, "", float(i))
        store.update(f"old{i}", OK, "", float(i) + 0.5)  # cleared, unacknowledged: shown
    for i in range(4):
        store.update(f"new{i}", ERROR, "", 10.0 + i)
    names = {a["name"] for a in store.list()}
    assert len(names) == 5 and {"new0", "new1", "new2", "new3"} <= names
    for i in range(4, 12):
        store.update(f"new{i}", ERROR, "", 20.0 + i)
    alarms = store.list()
    assert len(alarms) == 5 and all(a["active"] for a in alarms)
    store.update("new0", OK, "", 40.0)  # evicted long ago: its clear must not fail
    with pytest.raises(ValueError):
        AlarmStore(max_alarms=0)


def test_version_moves_with_every_change_only():
    store = AlarmStore()
    v0 = store.version
    store.update("x", OK, "", 0.0)
    assert store.version == v0
    store.update("x", WARN, "a", 1.0)
    v1 = store.version
    assert v1 > v0
    store.update("x", WARN, "a", 2.0)
    assert store.version == v1
    store.acknowledge(_only(store)["id"])
    assert store.version > v1


def test_updates_from_several_threads():
    store = AlarmStore(max_alarms=10_000)

    def feed(k: int) -> None:
        for i in range(300):
            store.update(f"t{k}:{i % 7}", (i % 3), str(i), float(i))

    threads = [threading.Thread(target=feed, args=(k,)) for k in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    alarms = store.list()
    assert len({a["id"] for a in alarms}) == len(alarms)
    assert len([a for a in alarms if a["active"]]) == len({a["name"] for a in alarms if a["active"]})


_names = st.sampled_from(["a", "b", "c"])
_ops = st.lists(
    st.one_of(
        st.tuples(st.just("update"), _names, st.sampled_from([OK, WARN, ERROR, STALE]), st.sampled_from(["m", "n"])),
        st.tuples(st.just("ack"), st.integers(0, 12)),
    ),
    max_size=60,
)


@settings(max_examples=300, deadline=None)
@given(_ops)
def test_the_rules_hold_for_any_sequence(ops):
    store = AlarmStore()
    level: dict[str, int] = {}  # each entry's last reported level
    must_stay: set[int] = set()  # alarms that have been an unacknowledged ERROR or STALE
    for t, op in enumerate(ops):
        if op[0] == "update":
            _, name, lvl, msg = op
            store.update(name, lvl, msg, float(t))
            level[name] = lvl
        elif store.acknowledge(op[1]).ok:
            must_stay.discard(op[1])
        alarms = store.list()
        by_id = {a["id"]: a for a in alarms}
        assert len(by_id) == len(alarms)  # ids unique per raise
        # Exactly one active alarm per entry that is not OK, at the entry's level.
        active = [a for a in alarms if a["active"]]
        assert sorted(a["name"] for a in active) == sorted(n for n, v in level.items() if v != OK)
        for a in active:
            assert a["level"] == {WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}[level[a["name"]]]
        # An alarm that has been an unacknowledged ERROR or STALE is still shown ...
        assert must_stay <= set(by_id)
        must_stay |= {a["id"] for a in alarms if a["level"] in ("ERROR", "STALE") and not a["acknowledged"]}
        # ... and it is all that stays once cleared: no cleared alarm that is acknowledged, or only ever a WARN.
        for a in alarms:
            if not a["active"]:
                assert not a["acknowledged"] and a["id"] in must_stay
