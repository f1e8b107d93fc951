"""Flying one campaign run: the vehicle, the reference and the SimConfig built as
``companion sim`` builds them, one call of :func:`companion.tools.sim.run_simulation`, and
the row the table keeps. Whatever goes wrong (an exception included) ends in the row as its
``failure`` text; nothing is raised, so a bad run never stops a campaign.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import traceback
from pathlib import Path

from companion.campaign.plan import RunSpec

# the columns every row starts with, in this order (then the parameters, then the figures)
ID_COLUMNS = ("run", "draw", "key", "reference", "controller", "gains", "gains_label", "seed")
OUTCOME_COLUMNS = ("saturation_share", "thrust_headroom_N", "diverged", "failed", "failure",
                   "flight_wall_s")
ERROR_BOUND_TEXT = "left the error bound (position error beyond its start plus 1 m)"


def _plain(value):
    """A value for one table cell: NaN and infinities as None, lists and mappings as text."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list | tuple):
        return ",".join(format(v, "g") if isinstance(v, float) else str(v) for v in value)
    if isinstance(value, dict):
        return json.dumps(value, sort_keys=True)
    if hasattr(value, "item"):  # a numpy scalar
        return _plain(value.item())
    return value


def base_row(run: RunSpec) -> dict:
    row = {"run": run.run, "draw": run.draw, "key": run.key, "reference": run.reference,
           "controller": run.controller, "gains": run.case, "gains_label": run.gains_label,
           "seed": run.values["seed"]}
    for name, value in run.params.items():
        row.setdefault(name, value)
    return row


def load_inputs(run: RunSpec):
    """(vehicle, trajectory) as companion sim loads them (the seed reaches a random
    trajectory such as ``target`` too)."""
    from companion.reference.sources import load_reference
    from companion.vehicle import load_vehicle

    return load_vehicle(run.vehicle), load_reference(run.reference, seed=run.values["seed"])


def fly(run: RunSpec, log_path: Path | None = None):
    """(row, SimResult or None) of one flight of ``run`` (with a control log at
    ``log_path`` when given)."""
    from companion.tools.sim import run_simulation
    from companion.vehicle.normalization import actuator_scales

    start = time.perf_counter()
    row = base_row(run)
    try:
        vehicle, trajectory = load_inputs(run)
        config = run.sim_config()
        if log_path is not None:
            config = dataclasses.replace(config, log_path=log_path)
        result = run_simulation(vehicle, run.gains, trajectory, config)
        f_max = actuator_scales(vehicle).max_collective_thrust_N
    except Exception as exc:  # recorded, never raised: the campaign goes on
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        where = f" ({Path(last[0].filename).name}:{last[0].lineno})" if last else ""
        row.update(saturation_share=None, thrust_headroom_N=None, diverged=None, failed=True,
                   failure=f"error: {type(exc).__name__}: {exc}{where}",
                   flight_wall_s=time.perf_counter() - start)
        return row, None
    for key, value in result.metrics.items():
        value = _plain(value)
        if key in row:
            if row[key] == value or key in ("seed", "failure"):
                continue
            key = f"sim_{key}"
        row[key] = value
    m = result.metrics
    steps = m.get("control_steps") or 0
    diverged = bool(m.get("diverged"))
    row.update(
        saturation_share=(m.get("saturated_steps", 0) / steps) if steps else None,
        thrust_headroom_N=_plain(f_max - m["max_thrust_cmd_N"])
        if m.get("max_thrust_cmd_N") is not None else None,
        diverged=diverged, failed=diverged,
        failure=(m.get("failure") or ERROR_BOUND_TEXT) if diverged else None,
        flight_wall_s=time.perf_counter() - start)
    return row, result


def fly_row(run: RunSpec) -> dict:
    """The row of one flight (what the workers run)."""
    return fly(run)[0]


def failure_row(run: RunSpec, text: str) -> dict:
    """The row of a run that did not come back from its worker (the worker died, or the
    cluster lost it): failed, with ``text`` as its failure."""
    row = base_row(run)
    row.update(saturation_share=None, thrust_headroom_N=None, diverged=None, failed=True,
               failure=text, flight_wall_s=None)
    return row
