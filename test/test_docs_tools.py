"""The docs' generators and checks: committed results name no machine path, links resolve, pages generate."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


gen_docs = _load("gen_docs", ROOT / "tools" / "gen_docs.py")
check_links = _load("check_links", ROOT / "tools" / "check_links.py")


def test_bench_results_name_no_machine_path():
    results = json.loads((ROOT / "bench" / "results.json").read_text())
    assert gen_docs.absolute_paths(results) == []


def test_bench_writer_makes_paths_relative(tmp_path):
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        run_bench = _load("run_bench", ROOT / "bench" / "run_bench.py")
    finally:
        sys.path.remove(str(ROOT / "bench"))
    work = tmp_path / "dp-bench-x"
    res = {
        "warning": f"{ROOT / 'bench' / 'executor_probe.py'}:1: RuntimeWarning",
        "argv": [f"-p output:={work / 'blast' / 'bag'}"],
        "topics": ["/dp/sim/odom", "/clock"],
    }
    clean = run_bench.without_machine_paths(res, work)
    assert clean == {
        "warning": "bench/executor_probe.py:1: RuntimeWarning",
        "argv": ["-p output:=blast/bag"],
        "topics": ["/dp/sim/odom", "/clock"],
    }
    assert gen_docs.absolute_paths(clean) == []


def test_readme_and_docs_links_resolve():
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    assert [line for f in files for line in check_links.broken(f)] == []


def test_broken_links_are_found(tmp_path):
    page = tmp_path / "page.md"
    (tmp_path / "there.md").write_text("# there\n")
    page.write_text(
        "[ok](there.md#x) [web](https://example.org) [gone](missing.md)\n"
        "`[code](ignored.md)`\n```\n[fenced](ignored.md)\n```\n![img](/abs.png)\n"
    )
    assert [line.split(": ", 1)[1] for line in check_links.broken(page)] == [
        "missing.md does not exist",
        "absolute link /abs.png",
    ]


def test_generated_pages(tmp_path):
    code = gen_docs.main(["--out", str(tmp_path / "gen"), "--paper", str(tmp_path / "no-runs")])
    assert code == 0
    perf = (tmp_path / "gen" / "performance.md").read_text()
    assert "`recorder_overhead_frac`" in perf and "| measure | key | value | target | met |" in perf
    assert "make run" in (tmp_path / "gen" / "paper-results.md").read_text()
