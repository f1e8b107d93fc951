"""companion campaign: the file's checks, the draws, resuming, failures, parallel workers, the
table's formats, the replay commands, the docs tables and the shipped campaigns.

Every campaign here is tiny (a few runs of 2 to 3 simulated seconds), written into tmp_path.
"""

from __future__ import annotations

import dataclasses
import io
import json
import shlex
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from companion.campaign import sim_fields
from companion.campaign.plan import build_plan, draw_values
from companion.campaign.progress import Progress
from companion.campaign.report import write_report
from companion.campaign.run import CampaignOptions, run_campaign
from companion.campaign.spec import read_campaign
from companion.campaign.store import Journal, read_table, write_table
from companion.cli.main import main
from companion.config.files import ConfigError
from companion.config.gains import load_gains

ROOT = Path(__file__).resolve().parents[1]
# figures that depend on the machine, not on the flight
TIMING = ("wall_time_s", "flight_wall_s")

SMALL = """\
name: small
seed: 11
runs: 2
references: [circle]
sim:
  duration_s: 2.5
  drag: 0.3
dispersions:
  mass_scale: {uniform: [0.9, 1.1]}
  wind_speed_m_s: {uniform: [0, 2]}
  wind_direction_deg: {uniform: [0, 360]}
  latency_ms: {choice: [0, 10]}
controllers:
  - paper
  - {label: lee-kf, controller: lee-kf}
"""


def write(tmp_path: Path, text: str, name: str = "c.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def fly(path: Path, out: Path, **options) -> object:
    options.setdefault("workers", 1)
    options.setdefault("plots", False)
    return run_campaign(path, CampaignOptions(out=out, stream=io.StringIO(), **options))


def figures(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def journal_rows(out: Path) -> list[dict]:
    rows = Journal(out / "runs.jsonl").read()
    return sorted(rows, key=lambda r: r["run"])


# --- the file's checks --------------------------------------------------------------------

BAD_FILES = [
    ("colour: red\n", "field 'colour'", "unknown field"),
    ("sim: {duration_s: 3, windd: 1}\n", "field 'sim.windd'", "unknown simulation field"),
    ("sim: {duration_s: 3}\ncontrollers: [{controller: paper, gainz: default}]\n",
     "field 'controllers[0].gainz'", "unknown field"),
    ("controllers: [{controller: pid}]\n", "field 'controllers[0].controller'", "expected one of"),
    ("runs: 2\ndispersions: {mass_scale: {gaussian: [1, 0.1]}}\n",
     "field 'dispersions.mass_scale.gaussian'", "expected exactly one of"),
    ("runs: 2\ndispersions: {mass_scale: {uniform: [1.2, 0.8]}}\n",
     "field 'dispersions.mass_scale'", "is above HI"),
    ("runs: 2\ndispersions: {reference_jitter: {uniform: [0, 2]}}\n",
     "field 'dispersions.reference_jitter'", "out of range"),
    ("runs: 2\ndispersions: {mass_scale: {normal: {mean: 1, std: 0.5}}}\n",
     "field 'dispersions.mass_scale'", "add clip"),
    ("runs: 2\ndispersions: {mass_scale: {normal: {mean: 1, std: 0.1, clip: [0.5]}}}\n",
     "field 'dispersions.mass_scale.clip'", "expected [LO, HI]"),
    ("sim: {mass_scale: 0}\n", "field 'sim.mass_scale'", "out of range"),
    ("sim: {latency_ms: 2000}\n", "field 'sim.latency_ms'", "[0, 1000] ms"),
    ("sweep: {reference_noise_m: []}\n", "field 'sweep.reference_noise_m'", "non-empty list"),
    ("sim: {wind: '1,0,0'}\nruns: 2\ndispersions: {wind_speed_m_s: {uniform: [0, 1]}}\n",
     "field 'wind_speed_m_s'", "builds wind"),
    ("dispersions: {mass_scale: {uniform: [0.9, 1.1]}}\n", "field 'runs'", "missing"),
    ("controllers: [{controller: paper, grid: {paper.gamma9_s: [0.1]}}]\n",
     "field 'controllers[0].grid.paper.gamma9_s'", "has no field 'gamma9_s'"),
    ("controllers: [{controller: paper, set: {paper.kalman: 1}}]\n",
     "field 'controllers[0].set.paper.kalman'", "is a section"),
    ("controllers: [{controller: paper, grid: {paper.gamma1_s: [-0.1]}}]\n",
     "field 'controllers[0]", "expected > 0"),
    ("controllers: [paper, {controller: paper}]\n", "field 'controllers'", "used twice"),
    ("sweep: {'control_rate_hz, physics_rate_hz': [[250, 1000, 5]]}\n",
     "field 'sweep.control_rate_hz, physics_rate_hz'", "expected 2 values"),
]


@pytest.mark.parametrize(("text", "where", "what"), BAD_FILES)
def test_a_bad_campaign_file_is_refused_naming_the_file_and_the_key(tmp_path, text, where,
                                                                     what):
    path = write(tmp_path, text, "bad.yaml")
    with pytest.raises(ConfigError) as err:
        build_plan(read_campaign(path))
    message = str(err.value)
    assert str(path) in message and where in message and what in message, message


def test_the_command_line_refuses_a_bad_file_in_one_line_before_flying(tmp_path, capsys):
    path = write(tmp_path, "runs: 2\ndispersions: {latency_ms: {uniform: [0, 5000]}}\n")
    assert main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "dispersions.latency_ms" in err and str(path) in err
    assert not (tmp_path / "out").exists()


def test_every_sim_setting_maps_to_a_companion_sim_option():
    """Each SimConfig field a campaign can set has a companion sim option, and a replay
    command setting all of them at once parses into the same SimConfig."""
    from companion.cli.parser import build_parser

    assert sorted(sim_fields.FIELDS) == sorted(sim_fields.settable_fields())
    values = {"duration_s": 3.5, "control_rate_hz": 500.0, "physics_rate_hz": 2000.0,
              "reference_rate_hz": 30.0, "reference_noise_m": 0.002, "reference_jitter": 0.2,
              "motor_lag": True, "motor_lag_ms": 20.0, "initial_attitude_error_deg": -30.0,
              "initial_position_offset_m": (-1.0, 0.5, 0.0), "wind": "-1.5,0.5,0.0,0.3",
              "drag": 0.3, "mass_scale": 1.1, "inertia_scale": 0.9, "latency_ms": 10.0,
              "sensor_noise": "0.01,0.02,0.001,0.01", "thrust_law": "lee", "seed": 9}
    config = sim_fields.sim_config(values, "lee-kf")
    argv = ["sim", "--controller", "lee-kf", *sim_fields.replay_options(config)]
    args = build_parser().parse_args(argv)
    from companion.config.arguments import realism_options

    parsed = {"duration_s": args.duration, "control_rate_hz": args.control_rate,
              "physics_rate_hz": args.physics_rate, "reference_rate_hz": args.reference_rate,
              "reference_noise_m": args.reference_noise_m,
              "reference_jitter": args.reference_jitter, "motor_lag": args.motor_lag,
              "initial_attitude_error_deg": args.initial_attitude_error_deg,
              "initial_position_offset_m": args.initial_position_offset,
              "thrust_law": args.thrust_law, "seed": args.seed, **realism_options(args)}
    assert parsed == values


# --- draws and reproducibility --------------------------------------------------------------

def test_a_draw_depends_only_on_the_campaign_seed_and_its_index(tmp_path):
    two = read_campaign(write(tmp_path, SMALL))
    five = read_campaign(write(tmp_path, SMALL.replace("runs: 2", "runs: 5"), "five.yaml"))
    other = read_campaign(write(tmp_path, SMALL.replace("seed: 11", "seed: 12"), "o.yaml"))
    assert draw_values(two, 1) == draw_values(five, 1) == draw_values(two, 1)
    assert draw_values(two, 1) != draw_values(other, 1)
    plan = build_plan(five)
    # every flight of one draw flies the same dispersions (paired comparison)
    draw3 = [r for r in plan if r.draw == 3]
    assert len(draw3) == 2 and draw3[0].values == draw3[1].values
    assert [r.key for r in build_plan(two)] == [r.key for r in plan[:4]]
    low, high = 0.9, 1.1
    assert all(low <= r.values["mass_scale"] <= high for r in plan)


def test_the_same_campaign_flies_the_same_figures(tmp_path):
    path = write(tmp_path, SMALL)
    a = fly(path, tmp_path / "a")
    b = fly(path, tmp_path / "b")
    assert a.flown == b.flown == 4
    rows_a, rows_b = journal_rows(tmp_path / "a"), journal_rows(tmp_path / "b")
    assert figures(rows_a) == figures(rows_b)
    assert all(r["rms_position_error_all_m"] > 0 and not r["failed"] for r in rows_a)
    assert len({r["mass_scale"] for r in rows_a}) == 2  # two draws, two vehicles


def test_two_worker_processes_give_the_table_of_one(tmp_path):
    path = write(tmp_path, SMALL.replace("runs: 2", "runs: 3"))
    fly(path, tmp_path / "one", workers=1)
    fly(path, tmp_path / "two", workers=2)
    one = read_table(tmp_path / "one" / "results.parquet")
    two = read_table(tmp_path / "two" / "results.parquet")
    assert [r["run"] for r in two] == list(range(6))  # the table is in run order
    assert figures(one) == figures(two)


# --- resuming -------------------------------------------------------------------------------

def test_a_second_invocation_flies_nothing_and_a_changed_file_is_refused(tmp_path):
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    first = fly(path, out)
    lines = (out / "runs.jsonl").read_text().splitlines()
    again = fly(path, out)
    assert (first.flown, again.flown, again.resumed) == (4, 0, 4)
    assert (out / "runs.jsonl").read_text().splitlines() == lines
    assert again.summary["runs"] == 4
    # more draws and one more controller entry: only the new runs fly
    grown = SMALL.replace("runs: 2", "runs: 3") + "  - {label: exact, controller: lee-exact}\n"
    path.write_text(grown, encoding="utf-8")
    more = fly(path, out)
    assert (more.flown, more.resumed) == (9 - 4, 4)
    # a changed range would mix results: refused, unless started over
    path.write_text(grown.replace("[0.9, 1.1]", "[0.8, 1.2]"), encoding="utf-8")
    with pytest.raises(ValueError, match="changed since they were flown"):
        fly(path, out)
    fresh = fly(path, out, fresh=True)
    assert (fresh.flown, fresh.resumed) == (9, 0)


def test_a_run_cut_short_in_the_journal_is_flown_again(tmp_path):
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    fly(path, out)
    journal = out / "runs.jsonl"
    lines = journal.read_text().splitlines(keepends=True)
    journal.write_text("".join(lines[:3]) + lines[3][:40], encoding="utf-8")  # killed mid-line
    again = fly(path, out)
    assert (again.flown, again.resumed) == (1, 3)
    assert len(journal.read_text().splitlines()) == 4


# --- failures ---------------------------------------------------------------------------------

FAILING = """\
name: failing
references: [hover]
sim: {duration_s: 3, thrust_law: lee}
sweep:
  initial_attitude_error_deg: [0, 170]
controllers: [paper]
"""


def test_failed_runs_are_recorded_and_the_campaign_goes_on(tmp_path):
    text = FAILING.replace("controllers: [paper]", textwrap.dedent("""\
        controllers:
          - paper
          - {label: windy, controller: paper, set: {paper.alpha_x: 1.0}}
        """))
    # a wind without drag: companion sim refuses it, so the run raises (recorded as such)
    text = text.replace("sweep:", "dispersions: {wind_speed_m_s: {choice: [0.0, 2.0]}}\n"
                                  "runs: 3\nsweep:")
    path = write(tmp_path, text)
    result = fly(path, tmp_path / "out", workers=2)
    rows = journal_rows(tmp_path / "out")
    assert result.flown == len(rows) == 12
    flipped = [r for r in rows if r["initial_attitude_error_deg"] == 170.0]
    assert all(r["failed"] and r["failure"] for r in flipped)
    raised = [r for r in rows if r["failure"] and r["failure"].startswith("error:")]
    assert raised and all(r["diverged"] is None and "drag" in r["failure"] for r in raised)
    fine = [r for r in rows if not r["failed"]]
    assert fine and all(r["initial_attitude_error_deg"] == 0.0 and r["wind_speed_m_s"] == 0.0
                        for r in fine)
    assert result.summary["failed"] == len(rows) - len(fine)
    assert len(result.summary["failures"]) == result.summary["failed"]


def test_a_failures_replay_command_reproduces_it_through_companion_sim(tmp_path, capsys):
    path = write(tmp_path, FAILING.replace("controllers: [paper]", textwrap.dedent("""\
        controllers:
          - label: slow
            controller: paper
            grid: {"paper.gamma3_s, paper.gamma4_s": [0.02]}
        """)))
    result = fly(path, tmp_path / "out")
    (failure,) = result.summary["failures"]
    row = next(r for r in journal_rows(tmp_path / "out") if r["run"] == failure["run"])
    argv = shlex.split(failure["replay"])
    assert argv[:2] == ["companion", "sim"] and "--gains" in argv
    gains_file = argv[argv.index("--gains") + 1]
    assert load_gains(gains_file).paper.gamma3_s == 0.02  # the grid point's variant
    capsys.readouterr()
    assert main(argv[1:] + ["--json"]) == 1  # diverged, as in the campaign
    replay = json.loads(capsys.readouterr().out)
    for key in ("rms_position_error_all_m", "min_thrust_cmd_N", "control_steps", "failure"):
        assert replay[key] == row[key], key


# --- what comes out ---------------------------------------------------------------------------

def test_the_table_falls_back_to_csv_without_pyarrow(tmp_path):
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    result = fly(path, out, parquet=False)
    assert result.table == out / "results.csv" and not (out / "results.parquet").exists()
    table = read_table(result.table)
    rows = journal_rows(out)
    assert [r["key"] for r in table] == [r["key"] for r in rows]
    assert [float(r["rms_position_error_all_m"]) for r in table] == \
        [r["rms_position_error_all_m"] for r in rows]
    assert {r["failed"] for r in table} == {"false"}
    # the writer's own switch, on rows with mixed types and missing cells
    mixed = [{"run": 0, "key": "a", "x": 1, "y": None}, {"run": 1, "key": "b", "x": 2.5}]
    csv_path = write_table(mixed, tmp_path, parquet=False)
    assert read_table(csv_path) == [{"run": "0", "draw": "", "key": "a", "reference": "",
                                     "controller": "", "gains": "", "gains_label": "",
                                     "seed": "", "x": "1.0", "y": ""},
                                    {"run": "1", "draw": "", "key": "b", "reference": "",
                                     "controller": "", "gains": "", "gains_label": "",
                                     "seed": "", "x": "2.5", "y": ""}]
    parquet = read_table(write_table(mixed, tmp_path, parquet=True))
    assert [r["x"] for r in parquet] == [1.0, 2.5] and not (tmp_path / "results.csv").exists()


def test_summary_figures_and_worst_runs(tmp_path):
    path = write(tmp_path, FAILING.replace("controllers: [paper]", "controllers: [paper, lee-kf]"))
    out = tmp_path / "out"
    result = fly(path, out, plots=True, worst=2)
    summary = json.loads((out / "summary.json").read_text())
    assert summary == json.loads(json.dumps(result.summary))
    cases = {c["controller"]: c for c in summary["cases"]}
    assert set(cases) == {"paper", "lee-kf"} and all(c["runs"] == 2 for c in cases.values())
    rms = cases["lee-kf"]["rms_position_error_all_m"]
    assert rms["n"] == 2 and rms["p50"] <= rms["p90"] <= rms["p99"] <= rms["max"]
    thrust = cases["paper"]["min_thrust_cmd_N"]
    assert thrust["min"] <= thrust["p1"] <= thrust["p10"] <= thrust["p50"]
    names = {p.name for p in result.plots}
    assert {"error_distributions.png", "worst_runs.png", "commands.png"} <= names
    logs = sorted(p.name for p in (out / "worst").glob("run-*-control.csv"))
    assert len(logs) == 2  # the two failed runs (the 170 degree ones) come first
    assert logs == sorted(f"run-{f['run']}-control.csv" for f in summary["failures"])
    stamps = {p: p.stat().st_mtime_ns for p in (out / "worst").rglob("*") if p.is_file()
              and p.name != "index.json"}
    again = fly(path, out, plots=True, worst=2)
    assert again.flown == 0 and {p.name for p in again.plots} == names
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # not flown or drawn again


def test_without_matplotlib_the_plots_are_skipped_saying_so(tmp_path):
    path = write(tmp_path, FAILING)
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from companion.cli.main import main\n"
            f"sys.exit(main(['campaign', {str(path)!r}, '--out', {str(tmp_path / 'o')!r}, "
            "'--workers', '1']))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "plots skipped: matplotlib is not installed" in done.stderr
    assert (tmp_path / "o" / "results.parquet").exists()
    assert list((tmp_path / "o" / "worst").glob("run-*-control.csv"))  # logs still written


def test_the_progress_bar_prints_a_line_every_tenth_without_a_terminal():
    stream = io.StringIO()
    progress = Progress("p", 25, stream=stream, tty=False)
    for i in range(25):
        progress.update(failed=i == 3)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10 and lines[-1].startswith("campaign p [") and "25/25" in lines[-1]
    assert "failed 1" in lines[-1] and "ETA" in lines[0]
    tty = io.StringIO()
    bar = Progress("p", 3, stream=tty, tty=True)
    for _ in range(3):
        bar.update(failed=False)
    bar.close()
    assert tty.getvalue().startswith("\r") and tty.getvalue().endswith("\n")


# --- gains grids, docs tables, shipped campaigns ----------------------------------------------

def test_grid_points_and_bound_constants_become_gains_files_that_fly_the_same(tmp_path):
    path = write(tmp_path, """\
        references: [circle]
        sim: {duration_s: 2}
        sweep: {reference_noise_m: [0.002, 0.005]}
        controllers:
          - label: ext
            controller: paper
            set: {paper.estimator: kalman, paper.kalman.measurement_sigma_m: $reference_noise_m}
            grid:
              "paper.stiffness_s2, paper.k_alpha": [[2.0, 4.0], [3.0, 3.5]]
        """)
    plan = build_plan(read_campaign(path))
    assert len(plan) == 4
    labels = sorted({r.gains_label for r in plan})
    assert labels == ["ext stiffness_s2,k_alpha=2,4", "ext stiffness_s2,k_alpha=3,3.5"]
    run = plan[3]
    assert run.gains.paper.kalman.measurement_sigma_m == run.values["reference_noise_m"] == 0.005
    assert (run.gains.paper.stiffness_s2, run.gains.paper.k_alpha) == (3.0, 3.5)
    result = fly(path, tmp_path / "out")
    assert result.flown == 4
    files = sorted((tmp_path / "out" / "gains").glob("*.yaml"))
    assert len(files) == 4
    from companion.campaign.gains_variants import gains_values

    written = {json.dumps(gains_values(load_gains(f)), sort_keys=True) for f in files}
    assert written == {json.dumps(gains_values(r.gains), sort_keys=True) for r in plan}


def test_a_report_rewrites_only_the_tables_between_their_markers(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# Title\n\nprose before\n\n<!-- campaign-table: t -->\nold table\n"
                    "<!-- end campaign-table -->\n\nprose after\n", encoding="utf-8")
    path = write(tmp_path, """\
        references: [circle, hover]
        sim: {duration_s: 2, seed: 1}
        sweep: {reference_noise_m: [0.0, 0.001]}
        controllers:
          - paper
          - label: slow
            controller: paper
            grid: {"paper.gamma1_s, paper.gamma2_s": [0.02, 0.04]}
        report:
          - table: t
            metric: rms_position_error_all_m
            pick: best
            scale: 100
            unit: cm
            rows: [{field: reference}, {field: reference_noise_m, scale: 1000, unit: mm}]
            row_header: scenario
            columns: gains
            headers: {slow: slow filters}
            ratio: [slow, paper]
        """)
    result = fly(path, tmp_path / "out", report=page)
    assert result.report == ["t"]
    text = page.read_text()
    assert text.startswith("# Title\n\nprose before\n") and text.endswith("\nprose after\n")
    table = text.split("<!-- campaign-table: t -->\n")[1].split("<!-- end")[0].splitlines()
    assert table[0] == "| scenario | paper | slow filters | slow filters / paper |"
    assert [line.split(" | ")[0] for line in table[2:]] == \
        ["| circle, 0", "| circle, 1 mm", "| hover, 0", "| hover, 1 mm"]
    rows = journal_rows(tmp_path / "out")
    best_slow = min(r["rms_position_error_all_m"] for r in rows
                    if r["gains"] == "slow" and r["reference"] == "circle"
                    and r["reference_noise_m"] == 0.0 and not r["failed"])
    assert f"{100 * best_slow:.2f} cm" in table[2]
    (tmp_path / "other.md").write_text("no markers\n")
    with pytest.raises(ValueError, match="campaign-table: t"):
        write_report(read_campaign(path).report, rows, tmp_path / "other.md")


@pytest.mark.parametrize(("name", "flights"), [("noisy-references", 184),
                                               ("filter-constant-sweep", 32),
                                               ("robustness", 400),
                                               ("robustness-table", 28)])
def test_the_shipped_campaigns_plan(name, flights, capsys):
    assert main(["campaign", name, "--dry-run"]) == 0
    counts = json.loads(capsys.readouterr().out)
    assert counts["flights"] == flights
    spec = read_campaign(ROOT / "configs" / "campaigns" / f"{name}.yaml")
    assert spec.name == name


def test_the_noisy_references_extension_grid_keeps_k_alpha_inside_lemma_1():
    plan = build_plan(read_campaign(ROOT / "configs" / "campaigns" / "noisy-references.yaml"))
    ext = [r.gains.paper for r in plan if r.case == "extension"]
    assert len(ext) == 2 * 2 * 8  # references x noise levels x (2 stiffness x 4 lengths)
    for p in ext:
        bound = 9.80665 - p.h2_m_s2 * (1.0 + p.eps0) ** 0.5 - p.stiffness_s2
        assert 0.98 * bound < p.k_alpha < bound  # just inside Lemma 1's cap


def test_bench_campaign_prints_both_throughputs(capsys):
    assert main(["bench", "campaign", "--draws", "1", "--duration", "1", "--repeat", "1",
                 "--json"]) == 0
    figures_ = json.loads(capsys.readouterr().out)
    assert figures_["runs"] == 2
    assert figures_["runs_per_s_1_worker"] > 0 and figures_["runs_per_s_2_workers"] > 0
    assert figures_["speedup_2_workers"] == pytest.approx(
        figures_["runs_per_s_2_workers"] / figures_["runs_per_s_1_worker"])


def test_starting_the_companion_imports_no_dask_or_pyarrow():
    code = ("import companion.cli.main, companion.cli.parser, sys; "
            "companion.cli.parser.build_parser(); "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed', "
            "'pyarrow') or m.startswith('companion.campaign')]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_a_run_spec_pickles_for_the_workers(tmp_path):
    import pickle

    plan = build_plan(read_campaign(write(tmp_path, SMALL)))
    again = pickle.loads(pickle.dumps(plan[1]))
    assert again == plan[1] and dataclasses.asdict(again)["values"] == plan[1].values
