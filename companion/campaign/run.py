"""``companion campaign FILE``: read the file, plan the flights, fly those not flown yet,
write the table, the summary, the figures and (``--report``) a docs page's tables.

The output folder (default ``runs/campaign-<name>/``) holds::

    campaign.json      what was flown: the file, its name, the number of flights
    runs.jsonl         the journal: one line per finished run (what resuming reads)
    results.parquet    the table (results.csv without pyarrow)
    summary.json       per controller x gains point, and every failure with its replay
    gains/             the gains variants of grid points, as gains files (for the replays)
    plots/, worst/     the figures, and the worst runs flown again with control logs

Resuming: a run whose key (:mod:`.plan`) is in the journal is not flown again, so the same
command a second time flies nothing. A journal holding runs that are not in the campaign as it
is now (the file, or a file it names, changed) is refused unless ``fresh`` starts over.
"""

from __future__ import annotations

import io
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from companion.campaign import execute, store
from companion.campaign.gains_variants import write_gains_file
from companion.campaign.plan import RunSpec, build_plan, plan_summary, variant_file_name
from companion.campaign.progress import Progress
from companion.campaign.spec import CampaignSpec, read_campaign
from companion.campaign.summary import summarize, write_summary

TABLE_EVERY_S = 60.0  # the table is rewritten from the journal this often while flying
MANIFEST = "campaign.json"
SUMMARY = "summary.json"
OWN = (MANIFEST, store.JOURNAL, store.PARQUET, store.CSV, SUMMARY, "gains", "plots", "worst")


@dataclass
class CampaignOptions:
    out: Path | None = None  # default runs/campaign-<name>
    workers: int | None = None  # default: every core
    scheduler: str | None = None  # a Dask scheduler address: fly there
    fresh: bool = False  # discard the folder's earlier results first
    plots: bool = True
    worst: int = 3  # worst runs flown again with a control log
    report: Path | None = None  # a docs page whose tables to regenerate
    parquet: bool | None = None  # None: Parquet when pyarrow imports, else CSV
    overrides: dict = field(default_factory=dict)  # --set KEY=VALUE
    dry_run: bool = False
    stream: object = None  # where progress goes (a text stream; None: nowhere)
    tty: bool | None = None  # the progress bar's mode (default: whether stream is a TTY)


@dataclass
class CampaignResult:
    spec: CampaignSpec
    out_dir: Path
    flights: int
    flown: int = 0
    resumed: int = 0
    table: Path | None = None
    summary: dict | None = None
    plots: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    report: list[str] = field(default_factory=list)


def output_dir(spec: CampaignSpec, out: Path | None) -> Path:
    return Path(out) if out is not None else Path("runs") / f"campaign-{spec.name}"


def _discard(out: Path) -> None:
    for name in OWN:
        path = out / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()


def _gains_args(plan: list[RunSpec], out: Path) -> dict[str, str]:
    """Each run's --gains for its replay: its gains file, or the variant written into
    ``out/gains/`` (absolute paths, so the commands work from anywhere)."""
    folder = out / "gains"
    written: dict[str, str] = {}
    args = {}
    for run in plan:
        if run.gains_name is not None:
            args[run.key] = run.gains_name
            continue
        if run.gains_digest not in written:
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / variant_file_name(run.case, run.gains_digest)
            if not path.exists():
                write_gains_file(path, run.gains, run.gains_label)
            written[run.gains_digest] = str(path.resolve())
        args[run.key] = written[run.gains_digest]
    return args


def _journal_rows(journal: store.Journal, plan: list[RunSpec], out: Path, fresh: bool,
                  path: Path) -> list[dict]:
    rows = journal.read()
    keys = {run.key for run in plan}
    stale = [r for r in rows if r["key"] not in keys]
    if stale and not fresh:
        raise ValueError(
            f"{out} holds {len(stale)} run(s) (of {len(rows)}) that are not runs of {path} as "
            "it is now: the campaign file, or a file it names, changed since they were flown, "
            "and the results would mix. Start over with --fresh (discards the results in "
            f"{out}) or give another --out DIR")
    return rows


def table_rows(plan: list[RunSpec], by_key: dict[str, dict]) -> list[dict]:
    """The journal's rows in plan order, numbered as the plan numbers them now."""
    out = []
    for run in plan:
        row = by_key.get(run.key)
        if row is not None:
            out.append({**row, "run": run.run, "draw": run.draw})
    return out


def run_campaign(path: str | Path, options: CampaignOptions | None = None) -> CampaignResult:
    """Fly the campaign in ``path`` (module docstring). Raises ConfigError or ValueError for
    a bad file or folder, before anything flies."""
    options = options or CampaignOptions()
    stream = options.stream if options.stream is not None else io.StringIO()
    from companion.config.files import resolve_config_path

    path = resolve_config_path("campaigns", str(path))  # a file, or a shipped campaign's name
    spec = read_campaign(path, options.overrides)
    plan = build_plan(spec)
    out = output_dir(spec, options.out)
    result = CampaignResult(spec, out, len(plan))
    if options.dry_run:
        result.notes.append(json.dumps(plan_summary(spec, plan)))
        return result
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: not a folder")
    out.mkdir(parents=True, exist_ok=True)
    journal = store.Journal(out / store.JOURNAL)
    if options.fresh:
        _discard(out)
    by_key = {r["key"]: r for r in _journal_rows(journal, plan, out, options.fresh, path)}
    (out / MANIFEST).write_text(json.dumps(
        {"name": spec.name, "file": str(path.resolve()), "description": spec.description,
         "seed": spec.seed, **plan_summary(spec, plan)}, indent=1) + "\n", encoding="utf-8")
    gains_args = _gains_args(plan, out)
    todo = [run for run in plan if run.key not in by_key]
    result.resumed = len(plan) - len(todo)
    workers = options.workers or execute.default_workers()
    where = (f"on the Dask cluster at {options.scheduler}" if options.scheduler else
             f"on {min(workers, max(1, len(todo)))} local worker process(es)")
    stream.write(f"campaign {spec.name}: {len(plan)} flights, {result.resumed} already in "
                 f"{out}, {len(todo)} to fly {where}\n")
    stream.flush()
    progress = Progress(spec.name, len(todo), stream=stream, tty=options.tty)
    last_table = [time.monotonic()]

    def write_table() -> Path:
        return store.write_table(table_rows(plan, by_key), out, options.parquet)

    def on_row(row: dict) -> None:
        journal.append(row)
        by_key[row["key"]] = row
        result.flown += 1
        progress.update(bool(row.get("failed")))
        if time.monotonic() - last_table[0] > TABLE_EVERY_S:
            last_table[0] = time.monotonic()
            write_table()

    try:
        if todo and options.scheduler:
            execute.run_dask(todo, on_row, options.scheduler)
        elif todo:
            execute.run_local(todo, on_row, min(workers, len(todo)))
    finally:
        journal.close()
        progress.close()
        if by_key:
            result.table = write_table()
    rows = table_rows(plan, by_key)
    result.summary = summarize(rows, {r.key: r for r in plan}, gains_args)
    write_summary(result.summary, out / SUMMARY)
    if options.plots:
        from companion.campaign.plots import make_plots

        result.plots, notes = make_plots(rows, {r.key: r for r in plan}, out, options.worst)
        result.notes += notes
    if options.report is not None:
        from companion.campaign.report import write_report

        result.report = write_report(spec.report, rows, options.report)
    return result
