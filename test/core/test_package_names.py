"""The core's public names: each resolves from ``dp_core``, and importing one module imports only what it needs."""

from __future__ import annotations

import json
import subprocess
import sys

import dp_core


def test_every_public_name_resolves_to_its_module():
    for name in dp_core.__all__:
        value = getattr(dp_core, name)
        assert getattr(value, "__name__", name) == name, name
    assert set(dir(dp_core)) >= set(dp_core.__all__)


def test_a_missing_name_is_an_attribute_error():
    try:
        dp_core.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("dp_core.no_such_name resolved")


def _imported_after(statement: str) -> set[str]:
    code = (
        f"import json, sys; {statement}; print(json.dumps(sorted(m for m in sys.modules if m.startswith('dp_core'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(json.loads(out))


def test_a_node_reading_its_vehicle_file_does_not_import_the_scenario_or_the_simulations():
    """What a node process pays at start-up: the vehicle file's reader, not the scenario's or a run's."""
    loaded = _imported_after("from dp_core.config import load_vehicle; from dp_core.errors import ConfigError")
    assert "dp_core.config.vehicle_file" in loaded
    for heavy in ("dp_core.config.scenario_file", "dp_core.simulation", "dp_core.batch", "dp_core.capability"):
        assert heavy not in loaded, heavy
    # And the scenario's names still come from the package on first use.
    assert "dp_core.config.scenario_file" in _imported_after("from dp_core.config import load_scenario")
