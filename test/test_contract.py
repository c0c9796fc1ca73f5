"""The graph contract: relative names, namespaces, and what the CLIs' bar and snapshot show."""

from __future__ import annotations

import pytest

from dp_graph import contract


def test_names_are_relative_and_resolve_to_todays_without_a_namespace():
    for name in contract.TOPICS:
        if name != contract.CLOCK:
            assert not name.startswith("/"), name
    for name in (*contract.TOPICS, *contract.SERVICES):
        if name != contract.CLOCK:
            assert contract.resolve(name) == "/" + name
    assert contract.resolve(contract.TOPIC_TAU_UC) == "/dp/tau_uc"
    assert contract.resolve(contract.TOPIC_TAU_UC, "vessel2") == "/vessel2/dp/tau_uc"
    assert contract.resolve(contract.CLOCK, "vessel2") == "/clock"
    assert contract.resolve(contract.TOPIC_DIAGNOSTICS, "/fleet/v1/") == "/fleet/v1/diagnostics"


@pytest.mark.parametrize(
    "given, expected",
    [("", ""), ("/", ""), ("vessel1", "/vessel1"), ("/vessel1/", "/vessel1"), ("fleet/_v2", "/fleet/_v2"), (None, "")],
)
def test_namespace_spellings(given, expected):
    assert contract.namespace_of(given) == expected


@pytest.mark.parametrize("bad", ["9lives", "a//b", "a-b", "a b", "ü"])
def test_bad_namespaces_are_refused(bad):
    with pytest.raises(ValueError, match="not a valid ROS namespace"):
        contract.namespace_of(bad)


def test_recorded_names_go_back_to_the_contract():
    recorded = [contract.resolve(t, "v1") for t in contract.TOPICS]
    assert contract.namespace_of_topics(recorded) == "/v1"
    assert {contract.canonical(t, "/v1") for t in recorded} == {contract.resolve(t) for t in contract.TOPICS}
    assert contract.namespace_of_topics([contract.resolve(t) for t in contract.TOPICS]) == ""


def test_force_bar():
    from dp_bringup.status import bar

    assert bar(0.0, -150, 150, 5) == "     |     "
    assert bar(150.0, -150, 150, 5) == "     |█████"
    assert bar(-75.0, -150, 150, 4) == "  ██|    "
    assert bar(200.0, -150, 150, 3).endswith("!")
    assert "?" in bar(float("nan"), -150, 150, 3)
