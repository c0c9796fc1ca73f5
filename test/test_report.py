"""The paper report: verdict logic on synthetic runs, and ``python -m dp_analysis.paper``
end to end on four short runs (not the 200 s paper set) on ROS_DOMAIN_IDs 80..83.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from dp_analysis import report
from dp_analysis.plots import FIGURES, PIXELS, png_size
from dp_core.config import load_vehicle
from dp_core.rundata import RunData

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config"
PY = sys.executable
DOMAINS = (80, 81, 82, 83)
#: The methods the end-to-end report compares: three of four keeps the test short (qp's graph runs are
#: covered by the graph-equals-reference tests); scaled is reused from runs 1 and 3.
COMPARED = ("scaled", "clipped", "direct")
#: The first end-to-end test builds the whole report (eleven graph runs) in its set-up;
#: beside another xdist worker on two cores that can pass the suite's 300 s default.
END_TO_END_TIMEOUT = 900


# ---------------------------------------------------------------- synthetic runs


def synthetic(error_n, dt: float = 0.05, step_at: int = 20) -> RunData:
    """A run whose n error (after a 10 m step at ``step_at``) is ``error_n``; e and psi track perfectly."""
    err = np.asarray(error_n, dtype=float)
    N = len(err)
    eta_ref = np.zeros((N, 3))
    eta_ref[step_at:, 0] = 10.0
    eta = np.zeros((N + 1, 3))
    eta[:N, 0] = eta_ref[:, 0] - np.where(np.arange(N) >= step_at, err, 0.0)
    eta[N, 0] = eta[N - 1, 0]
    z3, z4 = np.zeros((N, 3)), np.zeros((N, 4))
    return RunData(
        "synthetic",
        dt,
        ("a", "b", "c", "d"),
        np.full(4, -150.0),
        np.full(4, 150.0),
        np.arange(N + 1) * dt,
        eta,
        np.zeros((N + 1, 3)),
        eta_ref,
        z3,
        z3,
        z3,
        np.ones(N),
        z4,
        z4,
        np.ones((N, 4), dtype=bool),
    )


def test_stability_classes():
    t = np.arange(3000) * 0.05
    settled = report.stability(synthetic(10.0 * np.exp(-t / 5.0)))
    assert settled.kind == "settled" and not settled.unstable and settled.settle_time is not None
    decaying = report.stability(synthetic(10.0 * np.exp(-t / 60.0) * np.cos(t)))
    assert decaying.kind == "decaying" and not decaying.unstable and decaying.ratio < report.DECAY_RATIO
    sustained = report.stability(synthetic(5.0 * np.cos(t)))
    assert sustained.kind == "sustained" and sustained.unstable
    growing = report.stability(synthetic(0.5 * np.exp(t / 60.0) * np.cos(t)))
    assert growing.kind == "growing" and growing.unstable and growing.ratio > report.GROWTH_RATIO
    diverged = synthetic(np.zeros(100))
    diverged.eta[50, 0] = math.nan
    assert report.stability(diverged).kind == "diverged"


def _summary(
    iae=(100.0, 100.0, 1.0), final=(0.0, 0.0, 0.0), over=(0.0, 0.0, 0.0), violations=0, min_alpha=0.5, umax=150.0
):
    axes = ("n", "e", "psi")
    return {
        "iae": dict(zip(axes, iae)),
        "final_error": dict(zip(axes, final)),
        "max_overshoot": dict(zip(axes, over)),
        "thrust_limit_violations": violations,
        "min_alpha": min_alpha,
        "saturated_fraction": 0.1,
        "max_abs_thrust": {"a": umax},
        "real_time_factor": 10.0,
    }


def _result(k, s, run):
    return report.RunResult(k, f"run-{k}", Path(f"run-{k}.yaml"), Path(f"out/run-{k}"), summary=s, run=run)


def test_verdicts_follow_the_numbers():
    t = np.arange(3000) * 0.05
    good_run = synthetic(10.0 * np.exp(-t / 5.0))
    bad_run = synthetic(5.0 * np.cos(t))
    ok = {
        1: _result(1, _summary(), good_run),
        2: _result(2, _summary(iae=(300, 300, 3), violations=5, umax=9e4), good_run),
        3: _result(3, _summary(iae=(120, 110, 1.2)), good_run),
        4: _result(4, _summary(final=(5, 0, 0), violations=9), bad_run),
    }
    extended_unstable = report.stability(bad_run)
    verdicts = report.verdicts(ok, extended_unstable)
    assert [v.outcome for v in verdicts] == ["agrees", "agrees", "agrees", "agrees"]
    # The same claims judged on other numbers give other verdicts: nothing is written in by hand.
    changed = dict(ok)
    changed[1] = _result(1, _summary(violations=3), good_run)
    changed[2] = _result(2, _summary(iae=(150, 150, 1.5), violations=5), good_run)
    changed[3] = _result(3, _summary(iae=(200, 110, 1.2)), good_run)
    verdicts = report.verdicts(changed, report.stability(good_run))
    assert [v.outcome for v in verdicts] == ["does not agree", "does not agree", "does not agree", "partly agrees"]
    converging = dict(ok)
    converging[4] = _result(4, _summary(final=(5, 0, 0), violations=9), synthetic(10.0 * np.exp(-t / 60.0) * np.cos(t)))
    assert report.verdicts(converging, report.stability(good_run))[3].outcome == "does not agree"
    failed = dict(ok)
    failed[2] = report.RunResult(2, "run-2", Path("x"), Path("y"), error="dp-run exited with code 3")
    assert report.verdicts(failed, None)[1].outcome == "not evaluated"


# ---------------------------------------------------------------- end to end, short


def write_short_scenarios(directory: Path) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for number, name, aw, fault in (
        (1, "paper-1-nominal-aw", True, False),
        (2, "paper-2-nominal-no-aw", False, False),
        (3, "paper-3-fault-aw", True, True),
        (4, "paper-4-fault-no-aw", False, True),
    ):
        data = {
            "name": f"short-{number}",
            "duration": 12.0,
            "control_rate": 20.0,
            "sim_substeps": 10,
            "anti_windup": aw,
            "current": {"speed": 0.5, "direction_deg": 20.0},
            "initial": {"n": 0.0, "e": 0.0, "psi_deg": 0.0},
            "setpoints": [
                {"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0},
                {"t": 2.0, "n": 3.0, "e": 2.0, "psi_deg": 30.0},
            ],
            "faults": [{"t": 0.0, "thruster": "stern_port", "accommodate": True}] if fault else [],
            "vehicle": str(CONFIG / "vehicle.yaml"),
            "controller": str(CONFIG / "controller.yaml"),
        }
        (directory / f"{name}.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    worst = dict(
        data,
        name="short-worst",
        faults=[],
        anti_windup=True,
        setpoints=[{"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0}, {"t": 2.0, "n": 10.0, "e": 10.0, "psi_deg": 45.0}],
    )
    (directory / "methods-worst-direction.yaml").write_text(yaml.safe_dump(worst, sort_keys=False))
    six = dict(
        worst,
        name="short-six",
        vehicle=str(CONFIG / "vehicle_six.yaml"),
        controller=str(CONFIG / "controller_auto.yaml"),
        setpoints=[{"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0}, {"t": 2.0, "n": 20.0, "e": 20.0, "psi_deg": 90.0}],
    )
    (directory / "methods-six-thrusters.yaml").write_text(yaml.safe_dump(six, sort_keys=False))
    # Experiment 5, short: an unannounced stern_port failure 3 s into the step, without, with and without feedback.
    for key, detection, present in (("none", False, True), ("feedback", True, True), ("motion", True, False)):
        data = {
            "name": f"short-5-{key}",
            "duration": 12.0,
            "control_rate": 20.0,
            "sim_substeps": 10,
            "anti_windup": True,
            "current": {"speed": 0.5, "direction_deg": 20.0},
            "initial": {"n": 0.0, "e": 0.0, "psi_deg": 0.0},
            "setpoints": [
                {"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0},
                {"t": 2.0, "n": 3.0, "e": 2.0, "psi_deg": 30.0},
            ],
            "faults": [{"t": 5.0, "thruster": "stern_port", "kind": "failed"}],
            "fault_detection": detection,
            "feedback_present": present,
            "feedback_noise": 2.0,
            "feedback_seed": 5,
            "vehicle": str(CONFIG / "vehicle.yaml"),
            "controller": str(CONFIG / "controller.yaml"),
        }
        (directory / f"exp-5-fdi-{key}.yaml").write_text(yaml.safe_dump(data, sort_keys=False))


def run_paper(*args, timeout: float = 480.0) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    proc = subprocess.Popen(
        [PY, "-m", "dp_analysis.paper", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory):
    root = tmp_path_factory.mktemp("paper")
    write_short_scenarios(root / "scenarios")
    out = root / "out"
    result = run_paper(
        "--out",
        out,
        "--scenario-dir",
        root / "scenarios",
        "--domain-ids",
        ",".join(map(str, DOMAINS)),
        "--methods",
        ",".join(COMPARED),
        # The capability section has its own tests (test/test_capability_cli.py, test/core/test_capability.py).
        "--no-capability",
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return {"out": out, "result": result, "root": root}


@pytest.mark.timeout(END_TO_END_TIMEOUT)
def test_report_names_all_four_runs(paper_out):
    out = paper_out["out"]
    text = (out / "report.md").read_text()
    for k in range(1, 5):
        assert f"short-{k}" in text
        run_dir = out / f"short-{k}"
        assert (run_dir / "summary.json").is_file() and (run_dir / "bag" / "metadata.yaml").is_file()
        for name in FIGURES:
            assert png_size(run_dir / "figures" / f"{name}.png") == PIXELS
    # One table row per run, every figure linked relatively, one verdict per claim.
    assert len(re.findall(r"^\| [1-4] `short-[1-4]` \|", text, flags=re.M)) >= 4
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert (
        len([x for x in links if not x.startswith("methods/")]) == 4 * len(FIGURES) + 1 + 3
    )  # experiment 5: the comparison and one figure per run
    for link in links:
        assert not Path(link).is_absolute() and (out / link).is_file(), link
    verdicts = re.findall(r"Verdict: (agrees|does not agree|partly agrees|not evaluated)\.", text)
    assert len(verdicts) == 4
    assert "Current (from the scenario files): 0.5 m/s" in text and "n 3 m, e 2 m, ψ 30°" in text
    assert re.search(r"Total wall time .*\*\*\d+\.\d s\*\*", text)
    for column in (
        "IAE n",
        "final error",
        "overshoot",
        "max commanded force",
        "limit violations",
        "min α",
        "saturated fraction",
        "real-time factor",
    ):
        assert column in text
    stdout = paper_out["result"].stdout
    assert len(re.findall(r"^claim [1-4] ", stdout, flags=re.M)) == 4 and "total wall time" in stdout


@pytest.mark.timeout(END_TO_END_TIMEOUT)
def test_existing_output_is_not_overwritten(paper_out):
    out = paper_out["out"]
    before = (out / "report.md").stat().st_mtime_ns
    result = run_paper("--out", out, "--scenario-dir", paper_out["root"] / "scenarios", "--domain-ids", "84,85,86,87")
    assert result.returncode == 2 and "--force" in result.stderr
    assert (out / "report.md").stat().st_mtime_ns == before


def test_bad_scenario_dir(tmp_path):
    result = run_paper("--out", tmp_path / "out", "--scenario-dir", tmp_path / "none", "--domain-ids", "84,85,86,87")
    assert result.returncode == 2 and "paper-1-nominal-aw.yaml" in result.stderr
    assert not (tmp_path / "out").exists()


def _section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n### ", start + len(heading))
    return text[start:] if end < 0 else text[start:end]


def _cells(line: str) -> list[str]:
    """The cells of one markdown table row (``\\|`` inside a cell is not a separator)."""
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]


def _table(text: str, first_header: str) -> dict[str, dict[str, str]]:
    """The markdown table in ``text`` whose header starts with ``first_header``: ``{first cell: {header: cell}}``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|") and _cells(line)[0] == first_header)
    headers = _cells(lines[start])
    assert set(lines[start + 1].replace("|", "").strip()) <= set("-: "), lines[start + 1]  # the separator row
    rows = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = _cells(line)
        if len(cells) != len(headers):  # a row that says why a run is missing spans fewer cells
            cells = cells + [""] * (len(headers) - len(cells))
        rows[cells[0]] = dict(zip(headers, cells))
    return rows


@pytest.mark.timeout(END_TO_END_TIMEOUT)
def test_report_compares_the_methods(paper_out):
    out = paper_out["out"]
    text = (out / "report.md").read_text()
    assert "## Allocation methods side by side" in text
    # The known answers of the paper's layout, computed, not typed in.
    assert re.search(r"^\| nominal \| 0\.6667 \| 1\.5000 \| no \|", text, flags=re.M)
    assert re.search(r"^\| stern_port failed \| 1\.0000 \| 1\.0000 \| yes \|", text, flags=re.M)
    figures = re.findall(r"!\[[^\]]*\]\((methods/[^)]+)\)", text)
    assert len(figures) == 1 + 4
    for link in figures:
        assert png_size(out / link) == PIXELS
    cases = {"exp1": "(`short-1`)", "exp3": "(`short-3`)", "worst": "(`short-worst`)"}
    for key, name in cases.items():
        part = _section(text, f"### {report_case_title(key)} {name}")
        table = _table(part, "method")
        assert set(COMPARED) <= set(table) and "not run" not in part, part
        # Direction error: 0 for the direction-preserving methods, > 0 for clipped once it clips.
        direction = {m: table[m]["max direction error [deg]"] for m in COMPARED}
        assert direction["scaled"] == "0" and direction["direct"] == "0", direction
        assert float(direction["clipped"]) > 0.0, direction
        # Each method ran as itself, through the graph, equal to its reference simulation.
        for m in COMPARED:
            run_dir = out / table[m]["run"].split("`")[1]
            assert json.loads((run_dir / "summary.json").read_text())["allocation"] == m
            versus = table[m]["graph vs reference"]
            ref = re.fullmatch(r"from step \d+, rel\. (\S+), max \\\|Δη\\\| (\S+)", versus)
            assert versus == "identical" or (ref and float(ref.group(1)) < 1e-9 and float(ref.group(2)) < 1e-6), versus
    # The six-thruster vehicle: scaled refuses it by name, the others run it and direct keeps the direction.
    part = _section(text, f"### {report_case_title('six')} (`short-six`)")
    table = _table(part, "method")
    assert table["scaled"]["IAE n [m s]"].startswith("**not run**:") and "jet_port" in table["scaled"]["IAE n [m s]"]
    # Its two antiparallel one-way jets: B† gives them forces of opposite signs, so within [0, U] both
    # are 0 and the scaled set lies in the plane where they would act: flat, its volume 0 in exact
    # arithmetic (the report prints the computed ratio, round-off of order 1e-17, and calls it flat).
    six = load_vehicle(CONFIG / "vehicle_six.yaml").thrusters
    rows = np.linalg.pinv(six.B)
    one_way = [i for i in range(len(six)) if six.L[i] == 0.0 or six.U[i] == 0.0]
    assert any(
        np.allclose(rows[i], -c * rows[j]) and c > 0
        for i in one_way
        for j in one_way
        if i < j
        for c in [np.linalg.norm(rows[i]) / np.linalg.norm(rows[j])]
    ), "no antiparallel pair of one-way thrusters in B†: the scaled set would not be flat"
    flat = re.search(r"Its scaled set is flat \(volume ratio (\S+) to the AMS\)", part)
    assert flat and float(flat.group(1)) < 1e-12, part
    for m in ("clipped", "direct"):
        assert m in table and "not run" not in " ".join(table[m].values()), table.get(m)
    assert table["direct"]["max direction error [deg]"] == "0", table["direct"]
    # After the failure B is square: direct gives what scaled gives, and the report says so.
    assert "direct gains nothing here" in _section(text, f"### {report_case_title('exp3')}")
    assert "direct gains nothing here" not in _section(text, f"### {report_case_title('exp1')}")


def report_case_title(key: str) -> str:
    from dp_analysis.methods import CASES

    return next(c.title for c in CASES if c.key == key)


def test_unknown_method_is_refused(tmp_path):
    result = run_paper("--out", tmp_path / "out", "--methods", "scaled,bogus", "--domain-ids", "84,85,86,87")
    assert result.returncode == 2 and "bogus" in result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.timeout(END_TO_END_TIMEOUT)
def test_experiment_5_section(paper_out):
    """Three runs through the graph: a table row each, detection times from the bags, text from the numbers."""
    out = paper_out["out"]
    text = (out / "report.md").read_text()
    section = text[text.index("## Experiment 5") :]
    table = _table(section, "run")
    labels = {"none": "no detection", "feedback": "detection with feedback", "motion": "motion-only detection"}
    assert set(labels.values()) <= set(table), section
    assert "no detector" in " ".join(table[labels["none"]].values())
    for key in ("feedback", "motion"):
        row = table[labels[key]]
        detection = row["detection time"]
        assert re.fullmatch(r"\d+\.\d\d s", detection) and float(detection.split()[0]) <= 5.0, row
        assert row["kind found"] == "failed", row
        assert f"{LABEL[key]}: stern_port confirmed **failed**" in section
    assert "without detection" in section and "no healthy thruster was blamed" in section
    for key in ("none", "feedback", "motion"):
        assert png_size(out / f"short-5-{key}" / "figures" / "detection.png") == PIXELS
    assert png_size(out / "exp-5-excursion.png") == PIXELS
    assert re.findall(r"^experiment 5, .*: detection", paper_out["result"].stdout, flags=re.M).__len__() == 3


LABEL = {"feedback": "detection with feedback", "motion": "motion-only detection"}
