"""A campaign's figures (matplotlib, the ``plot`` extra; without it they are skipped, saying
so): the distribution of the position errors per controller x gains point, and the worst
runs, flown again with a control log, their error traces in one figure and each run's
``companion plot`` figures.

- ``plots/error_distributions.png``: empirical CDFs of the RMS and maximum position error
  (t >= 5 s; over all t for flights shorter than that);
- ``worst/run-N-control.csv`` (+ ``.meta.json``): the control logs of the worst runs
  (failed ones first, then the largest RMS error);
- ``plots/worst_runs.png`` and ``worst/run-N_plots/``: their error traces and figures
  (``worst/index.json`` lists them: the same command again flies none of them again).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from companion.campaign.flight import fly
from companion.campaign.plan import RunSpec
from companion.campaign.report import finite_metric

MAX_CURVES = 12
INSTALL_HINT = "matplotlib is not installed (pip install 'geometric-companion[plot]')"


def _matplotlib():
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        return None
    return Figure, FigureCanvasAgg


def case_name(row: dict) -> str:
    """``controller: gains label``, or the label alone when it names the controller."""
    label = row["gains_label"]
    return label if label == row["controller"] else f"{row['controller']}: {label}"


def error_key(rows: list[dict]) -> str:
    """The RMS error figure to rank and draw: t >= 5 s, or all t when no flight got there."""
    if any(finite_metric(r, "rms_position_error_m") is not None for r in rows):
        return "rms_position_error_m"
    return "rms_position_error_all_m"


def worst_rows(rows: list[dict], count: int) -> list[dict]:
    """The ``count`` worst runs: failed ones first (in run order), then the largest error."""
    key = error_key(rows)
    failed = sorted((r for r in rows if r.get("failed")), key=lambda r: r["run"])
    rest = sorted((r for r in rows if not r.get("failed") and finite_metric(r, key) is not None),
                  key=lambda r: -finite_metric(r, key))
    return (failed + rest)[:count]


def plot_distributions(rows: list[dict], out_dir: Path) -> list[Path]:
    mpl = _matplotlib()
    if mpl is None or not rows:
        return []
    import numpy as np

    Figure, Canvas = mpl
    rms_key = error_key(rows)
    max_key = "max_position_error_m" if rms_key == "rms_position_error_m" else None
    groups: dict[str, list[dict]] = {}
    for row in rows:
        groups.setdefault(case_name(row), []).append(row)

    def median(members):
        values = [finite_metric(r, rms_key) for r in members]
        values = [v for v in values if v is not None]
        return float(np.median(values)) if values else math.inf

    names = sorted(groups, key=lambda n: median(groups[n]))[:MAX_CURVES]
    panels = [(rms_key, "RMS position error")] + ([(max_key, "max position error")]
                                                  if max_key else [])
    fig = Figure(figsize=(10.0, 4.8), dpi=110, layout="constrained")
    Canvas(fig)
    for i, (key, title) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1)
        for name in names:
            values = sorted(v for v in (finite_metric(r, key) for r in groups[name])
                            if v is not None)
            if values:
                share = np.arange(1, len(values) + 1) / len(groups[name])
                ax.step(np.array(values) * 100.0, share, where="post", label=name)
        ax.set_xscale("log")
        ax.set_xlabel(f"{title}, cm" + ("" if key != "rms_position_error_all_m" else " (all t)"))
        ax.set_ylabel("share of runs at or below")
        ax.grid(True, alpha=0.3)
    shown = "" if len(groups) <= MAX_CURVES else f" ({MAX_CURVES} best of {len(groups)} shown)"
    fig.suptitle(f"position error per controller and gains, {len(rows)} runs{shown}")
    fig.axes[0].legend(fontsize=7, loc="lower right")
    out = out_dir / "plots"
    out.mkdir(parents=True, exist_ok=True)
    path = out / "error_distributions.png"
    fig.savefig(path)
    return [path]


def _worst_index(folder: Path) -> dict:
    try:
        return json.loads((folder / "index.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def plot_worst(rows: list[dict], plan: dict[str, RunSpec], out_dir: Path, count: int
               ) -> tuple[list[Path], list[str]]:
    """Fly the worst ``count`` runs again with a control log and draw them (their figures
    when matplotlib is there). A worst run already flown again for the same key (listed in
    ``worst/index.json``) is not flown again. Returns (paths written or kept, notes)."""
    from companion.tools.plotting import PlotUnavailable, plot_flight, read_control_log

    worst = worst_rows(rows, count)
    if not worst:
        return [], []
    folder = out_dir / "worst"
    folder.mkdir(parents=True, exist_ok=True)
    index = _worst_index(folder)
    kept: dict[str, int] = {}
    written, notes, traces = [], [], []
    has_mpl = _matplotlib() is not None
    for row in worst:
        log = folder / f"run-{row['run']}-control.csv"
        figures = folder / f"run-{row['run']}_plots"
        done = index.get(row["key"]) == row["run"] and log.exists() and \
            (figures.is_dir() or not has_mpl)
        if not done:
            for old in (log, log.with_suffix(".meta.json")):
                if old.exists():
                    old.unlink()
            again, _ = fly(plan[row["key"]], log_path=log)
            if again.get("diverged") is None and again.get("failed"):
                notes.append(f"run {row['run']} flown again: {again.get('failure')}")
        if not log.exists():
            continue
        kept[row["key"]] = row["run"]
        written.append(log)
        try:
            data = read_control_log(log)
        except ValueError as exc:  # a log with no rows (a run that failed at once)
            notes.append(f"run {row['run']}: no figures ({exc})")
            continue
        traces.append((row, data["t_s"], data["pos_err_m"]))
        if done and figures.is_dir():
            written += sorted(figures.glob("*.png"))
            continue
        try:
            written += plot_flight(log, figures)
        except PlotUnavailable:
            pass
    (folder / "index.json").write_text(json.dumps(kept, indent=1) + "\n", encoding="utf-8")
    mpl = _matplotlib()
    if mpl is not None and traces:
        import numpy as np

        Figure, Canvas = mpl
        fig = Figure(figsize=(9.0, 5.0), dpi=110, layout="constrained")
        Canvas(fig)
        ax = fig.add_subplot(1, 1, 1)
        floor = math.inf
        for row, times_s, error_m in traces:
            error_cm = error_m * 100.0
            ax.plot(times_s, error_cm,
                    label=f"run {row['run']}: {case_name(row)}, {row['reference']}"
                          + (" (failed)" if row.get("failed") else ""))
            if len(error_cm):
                floor = min(floor, 0.1 * float(np.nanmedian(error_cm)))
        ax.set_xlabel("t, s")
        ax.set_ylabel("position error, cm")
        ax.set_yscale("log")
        if math.isfinite(floor) and floor > 0:
            ax.set_ylim(bottom=floor)  # not the first steps' near-zero error
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        fig.suptitle(f"the {len(traces)} worst runs, flown again")
        (out_dir / "plots").mkdir(parents=True, exist_ok=True)
        path = out_dir / "plots" / "worst_runs.png"
        fig.savefig(path)
        written.append(path)
    return written, notes


def make_plots(rows: list[dict], plan: dict[str, RunSpec], out_dir: Path, worst: int
               ) -> tuple[list[Path], list[str]]:
    """Every figure; (paths, notes). Without matplotlib: the worst runs' logs only, and a
    note saying the plots were skipped."""
    notes = [] if _matplotlib() is not None else [f"plots skipped: {INSTALL_HINT}"]
    paths = plot_distributions(rows, out_dir)
    more, worst_notes = plot_worst(rows, plan, out_dir, worst) if worst > 0 else ([], [])
    return paths + more, notes + worst_notes
