"""The optional compiled build (setup.py) flies the same floats as the interpreted modules.

The installed package is what a console script imports; a regular install compiles the hot
modules. Each flight below runs twice in a child process: once on the installed package
(compiled), once on this tree's ``.py`` files (interpreted, put first on ``sys.path``), and
every figure of the two summaries must be equal, bit for bit. With an editable install
nothing is compiled by design and there is nothing to compare.
"""

from __future__ import annotations

import importlib.machinery
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_FLIGHT = """
import json, sys
from companion.tools.build_info import compiled_modules
from companion.config.gains import load_gains
from companion.control.controller import ControllerKind
from companion.reference import load_trajectory
from companion.tools.sim import SimConfig, run_simulation
from companion.vehicle import load_vehicle
controller, reference, gains, extra = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
summary = run_simulation(load_vehicle("f450"), load_gains(gains), load_trajectory(reference),
                         SimConfig(controller=ControllerKind(controller), duration_s=6.0,
                                   **extra)).metrics
summary.pop("wall_time_s")
print(json.dumps({"compiled": compiled_modules(), "summary": summary}, sort_keys=True))
"""

FLIGHTS = [
    ("paper", "figure8", "default", {}),
    ("paper", "hover", "disturbance-observer",
     {"wind": "2,1,0,0.5", "drag": 0.3, "motor_lag_ms": 30.0, "seed": 2}),
    ("paper", "circle", "noisy-extended-2mm",
     {"reference_rate_hz": 30.0, "reference_noise_m": 0.002, "seed": 4}),
    ("lee-kf", "figure8", "default", {"latency_ms": 10.0, "initial_attitude_error_deg": 60.0,
                                       "sensor_noise": "0.01,0.05,0.001,0.01", "seed": 3}),
]


def _fly(cwd: Path, path_first: Path | None, *flight) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if path_first is not None:
        env["PYTHONPATH"] = str(path_first)
    controller, reference, gains, extra = flight
    done = subprocess.run([sys.executable, "-c", _FLIGHT, controller, reference, gains,
                           json.dumps(extra)],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _installed_build(tmp_path: Path) -> list[str]:
    done = subprocess.run([sys.executable, "-c",
                           "import json; from companion.tools.build_info import compiled_modules; "
                           "print(json.dumps(compiled_modules()))"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60,
                          env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def installed_compiled(tmp_path_factory) -> list[str]:
    compiled = _installed_build(tmp_path_factory.mktemp("outside-tree"))
    if not compiled:
        pytest.skip("the installed package runs interpreted (an editable install, "
                    "COMPANION_PURE_PYTHON=1 or no C compiler at install): nothing to compare")
    return compiled


def test_a_regular_install_compiles_the_hot_modules(installed_compiled):
    for name in ("companion.control.paper_controller", "companion.control.so3",
                 "sitl_model.physics", "companion.tools.sim"):
        assert name in installed_compiled


@pytest.mark.parametrize("flight", FLIGHTS, ids=[f"{f[0]}-{f[1]}-{f[2]}" for f in FLIGHTS])
def test_the_compiled_build_flies_the_same_floats(flight, installed_compiled, tmp_path):
    compiled = _fly(tmp_path, None, *flight)
    interpreted = _fly(tmp_path, ROOT, *flight)
    assert compiled["compiled"] == installed_compiled
    assert interpreted["compiled"] == []  # the tree holds no extension modules
    assert compiled["summary"] == interpreted["summary"]
    assert compiled["summary"]["control_steps"] == 1500


def test_the_tree_never_holds_a_compiled_module():
    """An extension beside its source would shadow every later edit of that source, so
    setup.py never builds in place (editable installs stay interpreted)."""
    suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    found = [str(p.relative_to(ROOT)) for package in ("companion", "sitl_model")
             for p in (ROOT / package).rglob("*") if p.name.endswith(suffixes)]
    assert found == []


def test_interpreted_on_request_loads_every_module_from_its_source(installed_compiled, tmp_path):
    """COMPANION_INTERPRETED=1 runs an installed compiled build from its .py files."""
    code = ("import json, companion.tools.sim, sitl_model.physics, companion.control.so3 as s; "
            "from companion.tools.build_info import compiled_modules; "
            "print(json.dumps([sitl_model.physics.__file__, s.__file__, "
            "companion.tools.sim.__file__, compiled_modules()]))")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["COMPANION_INTERPRETED"] = "1"
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    *files, compiled = json.loads(done.stdout)
    assert all(f.endswith(".py") for f in files), files
    assert compiled == []
    version = subprocess.run(["companion", "--version"], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=60)
    assert version.returncode == 0
    assert f"interpreted: COMPANION_INTERPRETED is set; {len(installed_compiled)} modules" \
        in version.stdout


def test_version_says_the_tree_runs_interpreted():
    """``python -m`` from the tree imports the tree's modules: none compiled."""
    done = subprocess.run([sys.executable, "-m", "companion.cli.main", "--version"],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "companion 0.1.0 (interpreted)\n"


def test_bench_sim_prints_both_builds_figures(tmp_path):
    done = subprocess.run(["companion", "bench", "sim", "--duration", "0.5", "--rounds", "1",
                           "--json"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert figures["rounds"] == 1 and figures["sim_duration_s"] == 0.5
    assert figures["interpreted_realtime_factor_median"] > 1.0
    if figures["compiled_modules"]:
        assert figures["compiled_realtime_factor_median"] > 1.0
        assert figures["compiled_over_interpreted"] == pytest.approx(
            figures["compiled_realtime_factor_median"]
            / figures["interpreted_realtime_factor_median"])
    else:
        assert "compiled_over_interpreted" not in figures
