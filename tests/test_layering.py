"""The layering rules of docs/design.md ("Layering"), checked on the source and in fresh
interpreters: the flight path stands without the simulator, control is pure, and sitl_model
imports only what it may."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COMPANION = ROOT / "companion"

# what each companion subpackage may import from the companion (itself always allowed)
ALLOWED = {
    "control": set(),
    "config": {"control"},
    "vehicle": {"control", "config"},
    "link": {"control", "config", "vehicle", "records"},
    "records": {"control", "config", "vehicle"},
    "reference": {"control", "config", "vehicle", "link", "records"},
    "flight": {"control", "config", "vehicle", "link", "records", "reference"},
    "tools": {"control", "config", "vehicle", "link", "records", "reference", "flight"},
    "campaign": {"control", "config", "vehicle", "records", "reference", "tools"},
    "cli": {"control", "config", "vehicle", "link", "records", "reference", "flight", "tools",
            "campaign"},
}
# the companion modules sitl_model may import (the simulator stands on these, never on the
# flight path, the tools, the CLI or the references)
SITL_MAY_IMPORT = ("companion.control", "companion.vehicle", "companion.config",
                   "companion.records", "companion.link.autopilot_modes",
                   "companion.link.signing", "companion.link.connection",
                   "companion.link.mavlink2", "companion.link.param_encoding")


def _imports(path: Path) -> list[tuple[int, str]]:
    """Every absolute module an import statement in ``path`` names (with its line)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: relative import"
            found.append((node.lineno, node.module or ""))
            found += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return found


def _package_of(path: Path) -> str | None:
    parts = path.relative_to(COMPANION).parts
    return parts[0] if len(parts) > 1 else None


def test_every_companion_module_lives_in_a_subpackage_with_a_contract():
    loose = sorted(p.name for p in COMPANION.glob("*.py") if p.name != "__init__.py")
    assert loose == [], f"modules outside a subpackage: {loose}"
    for package in ALLOWED:
        init = COMPANION / package / "__init__.py"
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8")))
        assert doc and "May import" in doc, f"{init}: no contract (what it may import)"


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_companion_subpackages_import_only_what_they_may(package):
    allowed = ALLOWED[package] | {package}
    bad = []
    for path in sorted((COMPANION / package).rglob("*.py")):
        for line, name in _imports(path):
            if name.startswith("sitl_model"):
                if path != COMPANION / "tools" / "simulator.py":
                    bad.append(f"{path.relative_to(ROOT)}:{line}: {name}")
            elif name.startswith("companion."):
                target = name.split(".")[1]
                if target in ALLOWED and target not in allowed:
                    bad.append(f"{path.relative_to(ROOT)}:{line}: {name}")
    assert bad == [], "imports that break the layering:\n" + "\n".join(bad)


def test_sitl_model_imports_only_the_companion_layers_it_stands_on():
    bad = []
    for path in sorted((ROOT / "sitl_model").rglob("*.py")):
        for line, name in _imports(path):
            if name.startswith("companion.") and not name.startswith(SITL_MAY_IMPORT):
                bad.append(f"{path.relative_to(ROOT)}:{line}: {name}")
    assert bad == [], "sitl_model imports the companion's upper layers:\n" + "\n".join(bad)


@pytest.mark.parametrize("module", ["companion.flight", "companion.flight.run",
                                    "companion.link.connection", "companion.reference.sources",
                                    "companion.reference.live_target", "companion.vehicle",
                                    "companion.control.controller", "companion.cli.main"])
def test_the_flight_path_loads_no_simulator_code(module):
    code = (f"import {module}, sys; "
            "bad = [m for m in sys.modules if m.startswith('sitl_model')]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_control_loads_nothing_outside_itself():
    code = ("import companion.control.controller, sys; "
            "bad = [m for m in sys.modules if m.startswith(('companion.', 'sitl_model', "
            "'pymavlink', 'yaml')) and not m.startswith('companion.control')]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_one_module_selects_mavlink_2():
    """pymavlink reads MAVLINK20 at its first import: only companion/link/mavlink2.py sets it
    and imports mavutil; everything else takes mavutil from there."""
    bad = []
    for folder in ("companion", "sitl_model", "tests", "scripts"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if path.name in ("mavlink2.py", "test_layering.py"):
                continue
            text = path.read_text(encoding="utf-8")
            if "MAVLINK20" in text.replace("without MAVLINK20", ""):
                bad.append(f"{path.relative_to(ROOT)}: sets MAVLINK20")
            for line, name in _imports(path):
                if name == "pymavlink.mavutil":
                    bad.append(f"{path.relative_to(ROOT)}:{line}: imports mavutil directly")
    assert bad == [], "\n".join(bad)


def test_every_package_is_in_the_wheel():
    """pyproject.toml lists every package folder (an installed companion must not miss one)."""
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    for init in sorted(COMPANION.rglob("__init__.py")):
        name = ".".join(init.parent.relative_to(ROOT).parts)
        assert f'"{name}"' in text, f"{name} is missing from pyproject.toml packages"
