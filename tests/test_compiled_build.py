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

# companion sim's own command lines (--json, 6 s each)
FLIGHTS = [
    ("paper-figure8", ["--reference", "figure8"]),
    ("observer-gusts-lag", ["--reference", "hover", "--gains", "disturbance-observer",
                            "--wind", "2,1,0,0.5", "--drag", "0.3", "--motor-lag-ms", "30",
                            "--seed", "2"]),
    ("noisy-circle", ["--reference", "circle", "--gains", "noisy-extended-2mm",
                      "--reference-rate", "30", "--reference-noise-m", "0.002", "--seed", "4"]),
    ("lee-kf-noise-latency", ["--controller", "lee-kf", "--reference", "figure8",
                              "--latency-ms", "10", "--initial-attitude-error-deg", "60",
                              "--sensor-noise", "0.01,0.05,0.001,0.01", "--seed", "3"]),
]


def _env(path_first: Path | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "COMPANION_INTERPRETED")}
    if path_first is not None:
        env["PYTHONPATH"] = str(path_first)
    return env


def _companion(cwd: Path, path_first: Path | None, *args: str) -> str:
    """``companion ARGS`` in a child process, from the installed package (``path_first``
    None, run outside the tree) or from ``path_first``."""
    done = subprocess.run([sys.executable, "-m", "companion.cli.main", *args], cwd=cwd,
                          env=_env(path_first), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def _fly(cwd: Path, path_first: Path | None, args: list[str]) -> dict:
    summary = json.loads(_companion(cwd, path_first, "sim", *args, "--duration", "6",
                                    "--json"))
    summary.pop("wall_time_s")
    summary.pop("gains")  # the gains file's path: the installed copy's or the tree's
    return summary


def _installed_build(tmp_path: Path) -> list[str]:
    done = subprocess.run([sys.executable, "-c",
                           "import json; from companion.tools.build_info import compiled_modules; "
                           "print(json.dumps(compiled_modules()))"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60, env=_env(None))
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _installed_origin(tmp_path: Path) -> Path:
    done = subprocess.run([sys.executable, "-c", "import companion; print(companion.__file__)"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60, env=_env(None))
    assert done.returncode == 0, done.stderr
    return Path(done.stdout.strip()).resolve().parent


@pytest.fixture(scope="module")
def installed_compiled(tmp_path_factory) -> list[str]:
    """The compiled modules of the installed package. An editable install is this tree,
    where nothing is compiled by design: then there is nothing to compare. A regular install
    without them fails, unless it was built so on purpose (COMPANION_PURE_PYTHON=1)."""
    outside = tmp_path_factory.mktemp("outside-tree")
    if _installed_origin(outside) == ROOT / "companion":
        pytest.skip("an editable install runs this tree's .py files: no compiled build here")
    compiled = _installed_build(outside)
    if not compiled:
        if os.environ.get("COMPANION_PURE_PYTHON", "") not in ("", "0"):
            pytest.skip("installed with COMPANION_PURE_PYTHON=1: nothing compiled on purpose")
        pytest.fail("a regular install holds no compiled module: was it built without a C "
                    "compiler? (install with COMPANION_PURE_PYTHON=1 to mean it)")
    return compiled


def test_a_regular_install_compiles_the_hot_modules(installed_compiled):
    for name in ("companion.control.paper_controller", "companion.control.so3",
                 "sitl_model.physics", "companion.tools.sim"):
        assert name in installed_compiled


@pytest.mark.parametrize("args", [f[1] for f in FLIGHTS], ids=[f[0] for f in FLIGHTS])
def test_the_compiled_build_flies_the_same_floats(args, installed_compiled, tmp_path):
    # each side runs the build it is meant to
    assert f"({len(installed_compiled)} modules compiled:" in _companion(tmp_path, None,
                                                                        "--version")
    assert _companion(tmp_path, ROOT, "--version") == "companion 0.1.0 (interpreted)\n"
    compiled = _fly(tmp_path, None, args)
    interpreted = _fly(tmp_path, ROOT, args)  # the tree holds no extension module
    assert compiled == interpreted
    assert compiled["control_steps"] == 1500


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
    env = _env(None)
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
