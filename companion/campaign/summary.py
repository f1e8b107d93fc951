"""A campaign's summary: per controller x gains point, the distribution of its figures, and
every failed run with the ``companion sim`` command that replays it alone.

Percentiles are over the runs where the figure exists (``rms_position_error_m`` and
``max_position_error_m`` need a flight past the 5 s settling time): p50, p90, p99 and max of
the errors and of the saturation share, and of the commanded thrust's minimum its low tail
(p50, p10, p1, min), which is where a thrust law fails.
"""

from __future__ import annotations

import json
import math
import shlex
from pathlib import Path

import numpy as np

from companion.campaign import sim_fields
from companion.campaign.plan import RunSpec

HIGH = (("p50", 50.0), ("p90", 90.0), ("p99", 99.0), ("max", 100.0))
LOW = (("p50", 50.0), ("p10", 10.0), ("p1", 1.0), ("min", 0.0))
FIGURES = (("rms_position_error_m", HIGH), ("max_position_error_m", HIGH),
           ("rms_position_error_all_m", HIGH), ("min_thrust_cmd_N", LOW),
           ("saturation_share", HIGH))


def replay_command(run: RunSpec, gains_arg: str) -> list[str]:
    """The companion sim command line that flies ``run`` alone (``gains_arg``: its gains
    file, or the variant written for it)."""
    return ["companion", "sim", "--vehicle", run.vehicle, "--gains", gains_arg,
            "--reference", run.reference, "--controller", run.controller,
            *sim_fields.replay_options(run.sim_config())]


def _number(value) -> float | None:
    if value is None or isinstance(value, bool):
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _stats(values: list[float | None], points) -> dict:
    finite = [v for v in values if v is not None]
    out = {"n": len(finite)}
    for name, q in points:
        out[name] = float(np.percentile(finite, q)) if finite else None
    return out


def summarize(rows: list[dict], plan: dict[str, RunSpec], gains_args: dict[str, str]) -> dict:
    """The summary of ``rows`` (``plan``: the runs by key; ``gains_args``: each run key's
    --gains argument)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["controller"], row["gains_label"]), []).append(row)
    cases = []
    for (controller, label), members in groups.items():
        entry = {"controller": controller, "gains": members[0]["gains"], "gains_label": label,
                 "runs": len(members), "failed": sum(bool(r.get("failed")) for r in members),
                 "diverged": sum(bool(r.get("diverged")) for r in members),
                 "errors": sum(r.get("diverged") is None and bool(r.get("failed"))
                               for r in members)}
        for figure, points in FIGURES:
            entry[figure] = _stats([_number(r.get(figure)) for r in members], points)
        cases.append(entry)
    failures = []
    for row in rows:
        if not row.get("failed"):
            continue
        run = plan[row["key"]]
        command = replay_command(run, gains_args[row["key"]])
        failures.append({"run": row["run"], "controller": row["controller"],
                         "gains_label": row["gains_label"], "reference": row["reference"],
                         "failure": row.get("failure"), "replay": shlex.join(command)})
    return {"runs": len(rows), "failed": sum(bool(r.get("failed")) for r in rows),
            "cases": cases, "failures": failures}


def write_summary(summary: dict, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n",
                   encoding="utf-8")
    tmp.replace(path)


def _cm(value) -> str:
    return "n/a" if value is None else f"{100.0 * value:.2f}"


def format_summary(summary: dict, max_failures: int = 20) -> str:
    """The printed table (errors in cm, thrust in N, saturation in %), then the failures
    with their replay commands (the first ``max_failures``; summary.json has them all)."""
    head = ("controller", "gains", "runs", "failed", "rms p50/p90/p99/max cm",
            "max err p50/p90/max cm", "min thrust p1/min N", "saturated p50/max %")
    lines = []
    for c in summary["cases"]:
        rms = c["rms_position_error_m"] if c["rms_position_error_m"]["n"] else \
            c["rms_position_error_all_m"]
        mark = "" if c["rms_position_error_m"]["n"] else " (all t)"
        err, thrust, sat = (c["max_position_error_m"], c["min_thrust_cmd_N"],
                            c["saturation_share"])
        lines.append((
            c["controller"], c["gains_label"], str(c["runs"]), str(c["failed"]),
            "/".join(_cm(rms[k]) for k in ("p50", "p90", "p99", "max")) + mark,
            "/".join(_cm(err[k]) for k in ("p50", "p90", "max")),
            "/".join("n/a" if thrust[k] is None else f"{thrust[k]:.2f}" for k in ("p1", "min")),
            "/".join("n/a" if sat[k] is None else f"{100 * sat[k]:.1f}" for k in ("p50", "max"))))
    widths = [max(len(h), *(len(row[i]) for row in lines)) if lines else len(h)
              for i, h in enumerate(head)]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    out += ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in lines]
    fails = summary["failures"]
    out.append(f"{summary['runs']} runs, {summary['failed']} failed")
    for f in fails[:max_failures]:
        out.append(f"  run {f['run']} ({f['controller']}, {f['gains_label']}, "
                   f"{f['reference']}): {f['failure']}")
        out.append(f"    replay: {f['replay']}")
    if len(fails) > max_failures:
        out.append(f"  ... and {len(fails) - max_failures} more (summary.json)")
    return "\n".join(out)
