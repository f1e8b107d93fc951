"""``companion bench sim``: the real-time factor of ``companion sim``, compiled against
interpreted (figures, not tests).

Each flight is one ``companion sim --json`` in a child process of its own, the build's (the
compiled modules installed where this process found ``companion``) and the interpreted one's
(the same files, ``COMPANION_INTERPRETED=1``) taking turns, so a machine whose speed drifts
over the minute (a shared machine's does) moves both alike; the figures are the medians and
the best of each, and the ratio of the medians. Without a compiled build only the interpreted
figures are printed.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import companion
from companion.tools.build_info import compiled_on_disk


def _flight(interpreted: bool, controller: str, reference: str, duration_s: float) -> float:
    """One ``companion sim`` in a child process; its real-time factor (simulated over wall
    seconds). The child imports ``companion`` from where this process did (first on its path,
    run from an empty folder), so both measure the same installation."""
    env = dict(os.environ)
    env.pop(companion.INTERPRETED_ENV, None)
    if interpreted:
        env[companion.INTERPRETED_ENV] = "1"
    env["PYTHONPATH"] = str(Path(companion.__file__).resolve().parents[1])
    with tempfile.TemporaryDirectory() as folder:
        done = subprocess.run(
            [sys.executable, "-m", "companion.cli.main", "sim", "--controller", controller,
             "--reference", reference, "--duration", str(duration_s), "--json"],
            cwd=folder, env=env, capture_output=True, text=True, check=True, timeout=600)
    summary = json.loads(done.stdout)
    return summary["sim_time_s"] / summary["wall_time_s"]


def bench_sim(duration_s: float = 30.0, rounds: int = 5, controller: str = "paper",
              reference: str = "figure8") -> dict:
    builds = {"interpreted": True}
    if compiled_on_disk():
        builds = {"compiled": False, "interpreted": True}
    factors: dict[str, list[float]] = {name: [] for name in builds}
    for _ in range(rounds):
        for name, interpreted in builds.items():
            factors[name].append(_flight(interpreted, controller, reference, duration_s))
    figures: dict[str, float] = {"compiled_modules": len(compiled_on_disk()),
                                 "sim_duration_s": duration_s, "rounds": rounds}
    for name, values in factors.items():
        figures[f"{name}_realtime_factor_median"] = statistics.median(values)
        figures[f"{name}_realtime_factor_best"] = max(values)
    if "compiled" in factors:
        figures["compiled_over_interpreted"] = (figures["compiled_realtime_factor_median"]
                                                / figures["interpreted_realtime_factor_median"])
    return figures
