"""The shape of the code base: no import cycle, no oversized module, and tracked files that speak only of the project.

The layering between packages is import-linter's (``make lint``); these are
the rules it does not state: no cycle between any two modules, even through a
lazy import inside a function; no module of the packages over 500 lines; and
no tracked file that names a build machine's paths, a sandbox, a file outside
the repository or an issue tracker that users do not have.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import grimp
import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("dp_core", "dp_graph", "dp_control", "dp_sim", "dp_bringup", "dp_analysis", "dp_console")
PACKAGE_DIRS = ("src/dp_core", "dp_graph/dp_graph", "dp_control/dp_control", "dp_sim/dp_sim",
                "dp_bringup/dp_bringup", "dp_analysis/dp_analysis", "dp_console/dp_console")  # fmt: skip
MAX_MODULE_LINES = 500


def _cycles(graph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each a cycle of imports."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(node: str) -> None:
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for succ in graph.find_modules_directly_imported_by(node):
            if succ not in graph.modules:
                continue
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for module in sorted(graph.modules):
        if module not in index:
            visit(module)
    return found


def _without_package_inits(graph) -> None:
    # A package's __init__ re-exporting its modules is not a cycle of jobs: drop the
    # parent -> child edges that every package has by construction.
    for module in list(graph.modules):
        for child in graph.find_children(module):
            if graph.direct_import_exists(importer=module, imported=child):
                graph.remove_import(importer=module, imported=child)


def test_no_import_cycle():
    graph = grimp.build_graph(*PACKAGES)
    _without_package_inits(graph)
    cycles = _cycles(graph)
    assert not cycles, f"modules that import each other (directly or in a ring): {cycles}"


def test_cycle_detection_finds_a_ring():
    graph = grimp.ImportGraph()
    for name in ("a", "b", "c", "d"):
        graph.add_module(name)
    graph.add_import(importer="a", imported="b")
    graph.add_import(importer="b", imported="c")
    graph.add_import(importer="c", imported="a")
    graph.add_import(importer="c", imported="d")
    assert _cycles(graph) == [["a", "b", "c"]]


def test_no_module_over_500_lines():
    long = {}
    for directory in PACKAGE_DIRS:
        for path in sorted((REPO / directory).rglob("*.py")):
            n = len(path.read_text().splitlines())
            if n > MAX_MODULE_LINES:
                long[str(path.relative_to(REPO))] = n
    assert not long, f"modules over {MAX_MODULE_LINES} lines (split them by job): {long}"


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"not a git checkout: {exc}")
    return [REPO / line for line in out.splitlines() if line]


# Written in pieces so that this file does not match itself.
MACHINE_PATH = re.compile("(?<![\\w.])/" + "(?:work|home|root|tmp)/[\\w.-]+")
SANDBOX = re.compile("isolated" + "\\.sh")
OUTSIDE = re.compile("shared" + "/|NOTES" + "\\.md")
ISSUE = re.compile("\\bissues?" + " #?[0-9]+", re.IGNORECASE)


def _offending(pattern: re.Pattern, files) -> dict[str, list[int]]:
    hits: dict[str, list[int]] = {}
    for path in files:
        if path.suffix in (".png", ".gif", ".mcap", ".db3") or not path.is_file():
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        lines = [i for i, line in enumerate(text.splitlines(), 1) if pattern.search(line)]
        if lines:
            hits[str(path.relative_to(REPO))] = lines
    return hits


def test_tracked_files_name_no_machine_path_or_sandbox():
    files = [p for p in _tracked() if p != Path(__file__).resolve()]
    assert not _offending(MACHINE_PATH, files), "absolute paths of a machine in tracked files"
    assert not _offending(SANDBOX, files), "a sandbox script that users do not have"


def test_outside_the_tests_nothing_names_a_file_outside_the_repository_or_an_issue():
    files = [p for p in _tracked() if p.relative_to(REPO).parts[0] != "test"]
    assert not _offending(OUTSIDE, files), "a file outside the repository"
    assert not _offending(ISSUE, files), "issue numbers of a tracker that is not in the repository"
