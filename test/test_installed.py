"""The installed layout: dp-run and the nodes work from any directory, and as a colcon workspace.

1. From a temporary working directory, ``dp-run`` on a scenario file that
   names no vehicle or controller finds the default files as package data.
2. ``colcon build`` (colcon-common-extensions from PyPI) of the packages
   into a fresh install space, then ``dp-run`` and its nodes from that install
   space, sourced the usual way: defaults from ``share/dp_core/config``,
   interface definitions from ``share/dp_interfaces``, every module from the
   install space, none from this checkout.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PACKAGES = ("src", "dp_graph", "dp_control", "dp_sim", "dp_bringup", "dp_analysis", "dp_console", "dp_interfaces")
#: The colcon package names of the Python packages (``src/`` is dp_core).
PYTHON_PACKAGES = ("dp_core", "dp_graph", "dp_control", "dp_sim", "dp_bringup", "dp_analysis", "dp_console")
DOMAIN_INSTALLED = 90
DOMAIN_COLCON = 91


def bare_scenario(path: Path) -> Path:
    """A short scenario that names no vehicle and no controller file."""
    data = {
        "name": "anywhere",
        "duration": 2.0,
        "control_rate": 20.0,
        "sim_substeps": 10,
        "anti_windup": True,
        "current": {"speed": 0.3, "direction_deg": 30.0},
        "initial": {"n": 0.0, "e": 0.0, "psi_deg": 0.0},
        "setpoints": [{"t": 0.0, "n": 1.0, "e": 0.5, "psi_deg": 5.0}],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def env_for(domain_id: int, **extra) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", **extra)
    env.pop("PYTHONPATH", None)
    return env


def check_run(out: Path, config_dir: Path) -> None:
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 40 and summary["thrust_limit_violations"] == 0
    params = yaml.safe_load((out / "params.yaml").read_text())
    common = params["/**"]["ros__parameters"]
    assert Path(common["vehicle_file"]) == config_dir / "vehicle.yaml"
    assert Path(params["/**/motion_controller"]["ros__parameters"]["controller_file"]) == config_dir / "controller.yaml"


def test_dp_run_from_any_directory(tmp_path):
    cwd = tmp_path / "elsewhere"
    scenario = bare_scenario(tmp_path / "scenarios" / "anywhere.yaml")
    cwd.mkdir()
    result = subprocess.run(
        [str(BIN / "dp-run"), str(scenario), "--out", "out", "--no-progress", "--domain-id", str(DOMAIN_INSTALLED)],
        cwd=cwd,
        env=env_for(DOMAIN_INSTALLED),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    from dp_core.config import CONFIG_DIR

    check_run(cwd / "out", CONFIG_DIR)
    assert (CONFIG_DIR / "vehicle.yaml").is_file()


#: The colcon build space: the venv's ``build/``, where ``make setup`` has configured and compiled
#: dp_interfaces with CMake already (tools/bootstrap.sh). The rosidl generation and compilation is
#: most of a build's CPU (minutes on two cores in a fresh clone); configured again with the same
#: build type for colcon's install prefix, CMake compiles only what changed since, and installs.
#: The Python packages' build folders are removed before each build, so that nothing stale of
#: theirs reaches the install space.
BUILD_BASE = Path(sys.prefix) / "build"
#: The bootstrap's CMake build type of dp_interfaces: another would compile it all again.
BUILD_TYPE = "Release"


def fresh_build_base() -> Path:
    BUILD_BASE.mkdir(parents=True, exist_ok=True)
    for name in PYTHON_PACKAGES:
        shutil.rmtree(BUILD_BASE / name, ignore_errors=True)
    return BUILD_BASE


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """The packages built with colcon into a fresh install space (install and log in a temporary workspace)."""
    colcon = BIN / "colcon"
    if not colcon.exists():
        pytest.fail("colcon is not installed in the venv: make setup installs the 'colcon' extra")
    ws = tmp_path_factory.mktemp("colcon_ws")
    venv = Path(sys.prefix)
    env = dict(
        os.environ,
        AMENT_PREFIX_PATH=str(venv),
        CMAKE_PREFIX_PATH=str(venv),
        PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
        MAKEFLAGS="-j2",
    )
    env.pop("PYTHONPATH", None)
    argv = [
        str(colcon),
        "--log-base",
        str(ws / "log"),
        "build",
        "--base-paths",
        *(str(REPO / p) for p in PACKAGES),
        "--build-base",
        str(fresh_build_base()),
        "--install-base",
        str(ws / "install"),
        "--event-handlers",
        "console_direct-",
        # CMake is configured again for the new install prefix (colcon would keep the cached one);
        # what it generates and compiles is rebuilt only where its inputs changed.
        "--cmake-force-configure",
        "--cmake-args",
        f"-DPython3_EXECUTABLE={sys.executable}",
        "-DBUILD_TESTING=OFF",
        f"-DCMAKE_BUILD_TYPE={BUILD_TYPE}",
    ]
    result = subprocess.run(argv, cwd=ws, env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    assert f"{len(PACKAGES)} packages finished" in result.stdout + result.stderr
    return ws


#: The scenario files of the paper report (``dp-paper``): its experiments, the methods comparison, experiment 5.
REPORT_PREFIXES = ("paper-", "methods-", "exp-5-", "exp-6-")


def in_install_space(
    ws: Path, command: str, cwd: Path, domain_id: int, timeout: float = 120
) -> subprocess.CompletedProcess:
    """``command`` in bash after sourcing the install space's setup.bash, as a ROS user would."""
    env = env_for(domain_id)
    env.pop("AMENT_PREFIX_PATH", None)
    script = f"source {ws / 'install' / 'setup.bash'} && {command}"
    return subprocess.run(["bash", "-c", script], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.timeout(1200)
def test_colcon_build_and_run_from_install_space(workspace, tmp_path):
    install = workspace / "install"
    for package in (*PYTHON_PACKAGES, "dp_interfaces"):
        assert (install / package / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
    assert (install / "dp_core" / "share" / "dp_core" / "config" / "vehicle.yaml").is_file()
    assert (install / "dp_core" / "share" / "dp_core" / "config" / "fastdds.xml").is_file()
    where = in_install_space(
        workspace,
        (
            f'{sys.executable} -c "import dp_core.config as c, dp_graph, dp_control, dp_sim, dp_bringup, dp_analysis, dp_console.app, dp_interfaces, json; '
            "from dp_analysis.bag import typestore; typestore(); "
            'print(json.dumps([m.__file__ for m in (c, dp_graph, dp_control, dp_sim, dp_bringup, dp_analysis, dp_console.app, dp_interfaces)] + [str(c.CONFIG_DIR)]))"'
        ),
        tmp_path,
        DOMAIN_COLCON,
    )
    assert where.returncode == 0, where.stderr
    files = json.loads(where.stdout)
    assert all(f.startswith(str(install)) for f in files), files
    assert not any(f.startswith(str(REPO)) for f in files), files

    # The whole graph from the install space, its nodes started as installed modules.
    scenario = bare_scenario(tmp_path / "scenarios" / "anywhere.yaml")
    run = in_install_space(
        workspace,
        f"{install / 'dp_bringup' / 'lib' / 'dp_bringup' / 'dp-run'} {scenario} --out out --no-progress --domain-id {DOMAIN_COLCON}",
        tmp_path,
        DOMAIN_COLCON,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    check_run(tmp_path / "out", install / "dp_core" / "share" / "dp_core" / "config")

    # dp-paper from the install space finds every scenario and vehicle file of the whole report there.
    config = install / "dp_core" / "share" / "dp_core" / "config"
    check = in_install_space(
        workspace, f"{install / 'dp_analysis' / 'lib' / 'dp_analysis' / 'dp-paper'} --check", tmp_path, DOMAIN_COLCON
    )
    assert check.returncode == 0, check.stdout + check.stderr
    needed = [Path(line) for line in check.stdout.split()]
    report = {p.name for p in (REPO / "config" / "scenarios").glob("*.yaml") if p.name.startswith(REPORT_PREFIXES)}
    assert {p.name for p in needed} == report | {"vehicle_six.yaml"}
    assert all(p.is_relative_to(config) for p in needed), needed
    # Every scenario and the vessel library are installed too, each beside what it names.
    for source in (*(REPO / "config" / "scenarios").glob("*.yaml"), *(REPO / "config" / "vessels").glob("*.yaml")):
        assert (config / source.relative_to(REPO / "config")).is_file(), source
    # And a node's own executable from lib/<package>, as `ros2 run` would start it: bad parameter -> exit 2.
    node = in_install_space(
        workspace,
        f"{install / 'dp_control' / 'lib' / 'dp_control' / 'allocator'} --ros-args -p watchdog_timeout:=100.0",
        tmp_path,
        DOMAIN_COLCON,
        timeout=60,
    )
    assert node.returncode == 2 and "watchdog_timeout" in node.stderr, node.stderr
