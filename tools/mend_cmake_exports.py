#!/usr/bin/env python3
"""Mend the ROS wheels' exported CMake targets inside a venv.

The ros-jazzy-* wheels were built in a manylinux container, and their exported
CMake targets (``share/*/cmake/*Export.cmake``) name include directories of
that container, e.g.::

    /opt/python/cp311-cp311/include/python3.11
    /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include

Neither exists here, and CMake's generate step rejects imported targets with
missing INTERFACE_INCLUDE_DIRECTORIES. This script rewrites them, in the venv
only, to the running interpreter's include directory
(``sysconfig.get_paths()['include']``) and to ``numpy.get_include()``.

Run it with the venv's interpreter. It is idempotent: a second run changes
nothing. It prints how many files it changed, and exits non-zero if any
``/opt/python/cp3XX-cp3XX`` path is left that it does not know how to map.

Usage: .venv/bin/python tools/mend_cmake_exports.py [PREFIX]   (default: sys.prefix)
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

BUILD_ROOT = r"/opt/python/cp3\d+-cp3\d+"
# Order matters: the numpy path is more specific than anything else.
NUMPY_RE = re.compile(BUILD_ROOT + r"/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include")
PYINC_RE = re.compile(BUILD_ROOT + r"/include/python3\.\d+")
LEFTOVER_RE = re.compile(BUILD_ROOT + r"[^\s;\"')]*")


def _numpy_include() -> str:
    import numpy  # imported lazily: only needed when there is something to mend

    return numpy.get_include()


def mend(prefix: Path) -> tuple[int, list[str]]:
    """Return (number of files changed, list of unmapped leftover paths)."""
    share = prefix / "share"
    py_include = sysconfig.get_paths()["include"]
    np_include: str | None = None
    changed = 0
    leftovers: list[str] = []
    for path in sorted(share.rglob("*.cmake")):
        if not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        if "/opt/python/" not in text:
            continue
        new = text
        if NUMPY_RE.search(new):
            if np_include is None:
                np_include = _numpy_include()
            new = NUMPY_RE.sub(lambda _m, inc=np_include: inc, new)
        new = PYINC_RE.sub(lambda _m: py_include, new)
        for m in LEFTOVER_RE.finditer(new):
            leftovers.append(f"{path}: {m.group(0)}")
        if new != text:
            tmp = path.with_name(path.name + ".mend-tmp")
            tmp.write_text(new, encoding="utf-8")
            tmp.replace(path)
            changed += 1
    return changed, leftovers


def main(argv: list[str]) -> int:
    prefix = Path(argv[1]) if len(argv) > 1 else Path(sys.prefix)
    if not (prefix / "share").is_dir():
        print(f"mend_cmake_exports: no share/ under {prefix}", file=sys.stderr)
        return 2
    changed, leftovers = mend(prefix)
    print(f"mend_cmake_exports: {changed} file(s) changed under {prefix / 'share'}")
    if leftovers:
        print("mend_cmake_exports: unmapped build-machine paths remain:", file=sys.stderr)
        for item in leftovers:
            print(f"  {item}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
