"""Fuzzing a live real-time graph: hostile messages on every input topic and every service.

One graph run, one derandomized hypothesis campaign (``fuzzing.py``: 18
targets x 10 examples, 979 messages and 40 requests), then what must
hold: no node died and dp-run runs on; no thruster was commanded or driven
outside its limits (a physically failed one at exactly 0 N) at any time;
every message the oracle says must be rejected was counted in the node's
diagnostics, per node and input; every request that must be refused was;
and afterwards the graph takes a set-point and drives the vehicle to it.
``bench/run_bench.py --only fuzz`` runs the same campaign ten times larger.
"""

from __future__ import annotations

from . import fuzzing

#: Hypothesis examples (a burst or a request) per topic and service, in two interleaved rounds.
EXAMPLES_PER_TARGET = 10


def test_fuzz_every_input_of_a_live_graph(tmp_path, procs, domain_id):
    r = fuzzing.run_graph_campaign(tmp_path, procs, domain_id, EXAMPLES_PER_TARGET, rounds=2)
    print({k: v for k, v in r.items() if k not in ("limit_violations",)})

    # The campaign reached every target, and the nodes lived through it.
    assert "aborted" not in r, r["aborted"]
    assert all(n > 0 for n in r["sent"].values()) and all(n == EXAMPLES_PER_TARGET for n in r["calls"].values()), (
        r["sent"],
        r["calls"],
    )
    assert r["messages"] > 500, r["messages"]
    assert r["node_processes"] >= 8 and not r["dead"] and r["dp_run_exit"] is None, (r["dead"], r["dp_run_exit"])

    # Every rejection counted where it must be, per node and input.
    assert not r["deficits"], f"rejections counted < required (counted, required): {r['deficits']}"
    assert sum(v["required"] for v in r["rejections"].values()) > 300, r["rejections"]
    assert len(r["rejections"]) == 10, sorted(r["rejections"])

    # Every request that must be refused was, and every service answered (run_until: queued behind the run).
    assert not r["service_failures"], r["service_failures"][:5]
    assert r["must_refuse"] > 10 and r["refused_as_required"] == r["must_refuse"]

    # The graph still answers a set-point.
    assert r["setpoint"]["answered"], r["setpoint"]

    # No thruster outside its limits at any time, in the commands, the allocations and the applied forces.
    assert all(n > 100 for n in r["watched"].values()), r["watched"]
    assert not r["limit_violations"], f"{len(r['limit_violations'])} limit violations, e.g. {r['limit_violations'][:5]}"
