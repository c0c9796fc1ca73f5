"""dp-run across hosts, the flags: ``--nodes`` and ``--no-timeline`` refuse bad values before any node starts.

The two-host runs themselves are in test_netns.py (two network namespaces, as root).
"""

from __future__ import annotations

import pytest

from dp_bringup.run import main

from .helpers import write_scenario

CASES = [
    (["--nodes", "vehicle_sim"], "--nodes needs --realtime"),
    (["--realtime", "--nodes", ""], "--nodes: empty list"),
    (["--realtime", "--nodes", " , "], "--nodes: empty list"),
    (["--realtime", "--nodes", "vehicle_sim,,allocator"], "--nodes: empty name"),
    (["--realtime", "--nodes", "vehicle_sim,thrusters"], "--nodes: unknown node 'thrusters'"),
    (["--realtime", "--no-timeline"], "--no-timeline needs --nodes"),
    (
        ["--realtime", "--nodes", "fault_detector"],
        "--nodes: fault_detector runs only in a scenario with fault_detection",
    ),
    (["--realtime", "--nodes", "visualizer", "--viz-rate", "0"], "--nodes: visualizer named but --viz-rate is 0"),
]


@pytest.mark.parametrize("extra, message", CASES, ids=[m.split(":")[0] + str(i) for i, (_, m) in enumerate(CASES)])
def test_bad_nodes_flags_exit_2_naming_the_flag(tmp_path, capsys, extra, message):
    # In-process: dp-run refuses these before it starts any process or DDS participant.
    scenario = write_scenario(tmp_path / "s.yaml")
    code = main([str(scenario), "--out", str(tmp_path / "out"), *extra])
    stderr = capsys.readouterr().err
    assert code == 2, stderr
    assert message in stderr
    assert not (tmp_path / "out").exists()


def test_netns_harness_says_why_it_cannot_run(monkeypatch):
    """Not root, or no ip: the harness raises Unavailable with the reason (the netns tests skip with it)."""
    from . import netns

    monkeypatch.setattr(netns.os, "geteuid", lambda: 1000)
    with pytest.raises(netns.Unavailable, match="need root"):
        netns.NetnsPair.create()
    monkeypatch.setattr(netns.os, "geteuid", lambda: 0)
    monkeypatch.setattr(netns.shutil, "which", lambda name: None)
    with pytest.raises(netns.Unavailable, match="no 'ip' command"):
        netns.NetnsPair.create()
