"""The environment of the processes the project starts (``dp_graph.domain``): domain, discovery, DDS profile."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from dp_core.config import CONFIG_DIR
from dp_graph import domain

NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _clean(monkeypatch, **env):
    for name in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "OPENBLAS_NUM_THREADS", *domain.PROFILE_VARIABLES):
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)


def test_a_child_gets_the_domain_loopback_discovery_the_profile_and_one_blas_thread(monkeypatch):
    _clean(monkeypatch)
    env = domain.ros_env(42)
    assert env["ROS_DOMAIN_ID"] == "42" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["OPENBLAS_NUM_THREADS"] == "1" and env["PYTHONUNBUFFERED"] == "1"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(CONFIG_DIR / "fastdds.xml")


def test_what_the_caller_set_wins(monkeypatch, tmp_path):
    mine = tmp_path / "mine.xml"
    _clean(monkeypatch, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", OPENBLAS_NUM_THREADS="4")
    for variable in domain.PROFILE_VARIABLES:  # either of Fast DDS's two names keeps ours out
        monkeypatch.setenv(variable, str(mine))
        env = domain.ros_env(7)
        assert env[variable] == str(mine)
        assert all(env.get(other) in (None, str(mine)) for other in domain.PROFILE_VARIABLES)
        monkeypatch.delenv(variable)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and env["OPENBLAS_NUM_THREADS"] == "4"


def test_discovery_defaults_fill_a_given_mapping_only():
    given = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}
    env = domain.discovery_defaults(given)
    assert env is given
    assert env == {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF",
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(CONFIG_DIR / "fastdds.xml"),
    }


def test_the_profile_is_the_default_participant_profile_and_sets_only_discovery_timing():
    root = ET.parse(CONFIG_DIR / domain.PROFILE_FILE).getroot()
    (participant,) = root.findall("p:participant", NS)
    assert participant.get("is_default_profile") == "true"
    discovery = participant.find("p:rtps/p:builtin/p:discovery_config", NS)
    assert [child.tag.split("}")[1] for child in discovery] == ["leaseAnnouncement", "leaseDuration"]
    period = discovery.find("p:leaseAnnouncement", NS)
    seconds = int(period.find("p:sec", NS).text) + int(period.find("p:nanosec", NS).text) * 1e-9
    lease = int(discovery.find("p:leaseDuration/p:sec", NS).text)
    # Announced well within the lease: a participant is dropped only after many missed announcements.
    assert seconds == 0.5 and lease == 20
    assert participant.find("p:rtps/p:userTransports", NS) is None  # transports stay the RMW's
