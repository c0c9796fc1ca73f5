"""Where the project's configuration files are: the checkout's ``config/``, or an install's ``share/dp_core/config``."""

from __future__ import annotations

import os
from pathlib import Path

#: Where the default files are installed under a prefix (colcon's install
#: space, or a pip-installed environment): ``<prefix>/share/dp_core/config``.
SHARE_SUBDIR = Path("share") / "dp_core" / "config"


def config_dir_candidates() -> list[Path]:
    """Where the default vehicle and controller files are looked for, in order.

    1. The checkout this ``dp_core`` is imported from (an editable install: the
       checkout's ``config/`` is the package data, and edits to it take effect).
    2. ``share/dp_core/config`` under every prefix of ``AMENT_PREFIX_PATH`` (the
       ament index: a colcon install space), then under ``sys.prefix`` (a pip
       install). Never the current working directory.
    """
    import sys

    package = Path(__file__).resolve().parents[1]  # .../dp_core
    checkout = package.parents[1]
    candidates = []
    if package.parent.name == "src" and (checkout / "src" / "package.xml").is_file():
        candidates.append(checkout / "config")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    candidates += [Path(p) / SHARE_SUBDIR for p in prefixes]
    return candidates


def default_config_dir() -> Path:
    """The first candidate holding ``vehicle.yaml`` (else the first candidate: loading then names the missing file)."""
    candidates = config_dir_candidates()
    for directory in candidates:
        if (directory / "vehicle.yaml").is_file():
            return directory
    return candidates[0]


#: The project's default files, used when a scenario names none.
CONFIG_DIR = default_config_dir()
DEFAULT_VEHICLE = CONFIG_DIR / "vehicle.yaml"
DEFAULT_CONTROLLER = CONFIG_DIR / "controller.yaml"
