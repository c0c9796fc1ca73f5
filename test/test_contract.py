"""The graph contract: relative names, namespaces, and what the CLIs' bar and snapshot show."""

from __future__ import annotations

import pytest

from dp_graph import names


def test_names_are_relative_and_resolve_to_todays_without_a_namespace():
    for name in names.TOPICS:
        if name != names.CLOCK:
            assert not name.startswith("/"), name
    for name in (*names.TOPICS, *names.SERVICES):
        if name != names.CLOCK:
            assert names.resolve(name) == "/" + name
    assert names.resolve(names.TOPIC_TAU_UC) == "/dp/tau_uc"
    assert names.resolve(names.TOPIC_TAU_UC, "vessel2") == "/vessel2/dp/tau_uc"
    assert names.resolve(names.CLOCK, "vessel2") == "/clock"
    assert names.resolve(names.TOPIC_DIAGNOSTICS, "/fleet/v1/") == "/fleet/v1/diagnostics"


@pytest.mark.parametrize(
    "given, expected",
    [("", ""), ("/", ""), ("vessel1", "/vessel1"), ("/vessel1/", "/vessel1"), ("fleet/_v2", "/fleet/_v2"), (None, "")],
)
def test_namespace_spellings(given, expected):
    assert names.namespace_of(given) == expected


@pytest.mark.parametrize("bad", ["9lives", "a//b", "a-b", "a b", "ü"])
def test_bad_namespaces_are_refused(bad):
    with pytest.raises(ValueError, match="not a valid ROS namespace"):
        names.namespace_of(bad)


def test_recorded_names_go_back_to_the_contract():
    recorded = [names.resolve(t, "v1") for t in names.TOPICS]
    assert names.namespace_of_topics(recorded) == "/v1"
    assert {names.canonical(t, "/v1") for t in recorded} == {names.resolve(t) for t in names.TOPICS}
    assert names.namespace_of_topics([names.resolve(t) for t in names.TOPICS]) == ""


def test_force_bar():
    from dp_bringup.status import bar

    assert bar(0.0, -150, 150, 5) == "     |     "
    assert bar(150.0, -150, 150, 5) == "     |█████"
    assert bar(-75.0, -150, 150, 4) == "  ██|    "
    assert bar(200.0, -150, 150, 3).endswith("!")
    assert "?" in bar(float("nan"), -150, 150, 3)
