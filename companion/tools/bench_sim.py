"""``companion bench sim``: the real-time factor of ``companion sim``, compiled against
interpreted (figures, not tests).

Each flight runs in a child process of its own, the build's (the installed compiled modules)
and the interpreted one's (the same files, ``COMPANION_INTERPRETED=1``) taking turns, so a
machine whose speed drifts over the minute (a shared machine's does) moves both alike; the
figures are the medians and the best of each, and the ratio of the medians. Without a
compiled build only the interpreted figures are printed.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys

from companion import INTERPRETED_ENV
from companion.tools.build_info import compiled_on_disk

_FLIGHT = """
import json, sys
from companion.config.gains import load_gains
from companion.control.controller import ControllerKind
from companion.reference import load_trajectory
from companion.tools.sim import SimConfig, run_simulation
from companion.vehicle import load_vehicle
controller, reference, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
metrics = run_simulation(load_vehicle("f450"), load_gains("default"), load_trajectory(reference),
                         SimConfig(controller=ControllerKind(controller),
                                   duration_s=duration)).metrics
print(json.dumps({"sim_s": metrics["sim_time_s"], "wall_s": metrics["wall_time_s"]}))
"""


def _flight(interpreted: bool, controller: str, reference: str, duration_s: float) -> float:
    """One flight in a child process; its real-time factor (simulated over wall seconds)."""
    env = dict(os.environ)
    env.pop(INTERPRETED_ENV, None)
    if interpreted:
        env[INTERPRETED_ENV] = "1"
    done = subprocess.run([sys.executable, "-c", _FLIGHT, controller, reference,
                           str(duration_s)], env=env, capture_output=True, text=True,
                          check=True, timeout=600)
    figures = json.loads(done.stdout)
    return figures["sim_s"] / figures["wall_s"]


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
