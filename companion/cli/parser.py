"""The ``companion`` argument parser: every subcommand, its options, defaults and units."""

from __future__ import annotations

import argparse
from pathlib import Path

from companion.cli.commands import (
    cmd_bench_campaign,
    cmd_bench_control,
    cmd_bench_link,
    cmd_bench_sim,
    cmd_campaign,
    cmd_demo,
    cmd_gains_check,
    cmd_keygen,
    cmd_plot,
    cmd_provision,
    cmd_reference_inspect,
    cmd_run,
    cmd_sim,
)
from companion.cli.values import (
    names_of,
    parse_fraction,
    parse_vec3,
    parse_window,
    positive_number,
    rate_list,
)
from companion.config.arguments import StrictParser
from companion.records.files import DEFAULT_LOG_MAX_MB


class _VersionAction(argparse.Action):
    """``--version``: the version and the build (compiled or interpreted modules)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        from companion.tools.build_info import build_description

        print(build_description())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    from companion.config.arguments import add_realism_arguments
    from companion.control.controller import ControllerKind
    from companion.link.output import Output
    from companion.records.tracking import SETTLE_TIME_S

    parser = StrictParser(
        prog="companion",
        description="Offboard companion running the Kumar-Roy-Sujit geometric tracking "
                    "controller: fly it over MAVLink against the built-in SITL or a real PX4 / "
                    "ArduPilot (run, demo), simulate it in-process (sim), draw a flight's "
                    "control log (plot), check gains, inspect references, benchmark, and make "
                    "MAVLink 2 signing keys.",
        epilog="Every command has --help. Exit status: 0 done, 1 a sim that diverged, 2 bad "
               "input (one line on stderr), 3 a flight or provisioning refused.")
    parser.add_argument("--version", action=_VersionAction,
                        help="print the version and which modules run compiled, then exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = sub.add_parser(
        "sim", help="fly one controller in-process on the built-in physics; print the "
                    "tracking summary",
        description="Closed-loop simulation of one controller on the built-in physics (the "
                    "SITL's, no MAVLink), the vehicle starting on the reference. Prints the "
                    "tracking summary, errors against the true reference: "
                    "rms_position_error_m and max_position_error_m over t >= settle_time_s "
                    f"({SETTLE_TIME_S:g} s; n/a, null in JSON, for a shorter flight), the "
                    "others over the whole flight. Exit status 1 if the flight diverged.")
    sim.add_argument("--vehicle", default="f450", metavar="NAME_OR_FILE",
                     help=f"built-in vehicle ({names_of('vehicles')}) or vehicle YAML file "
                          "(default: f450)")
    sim.add_argument("--gains", default=None, metavar="NAME_OR_FILE",
                     help=gains_help())
    sim.add_argument("--reference", default="figure8", metavar="REFERENCE",
                     help=reference_help("sim"))
    sim.add_argument("--controller", choices=[k.value for k in ControllerKind], default="paper",
                     help="paper: the paper's controller (extensions set in the gains file); "
                          "lee-exact, lee-fd, lee-fd-lpf, lee-kf: Lee 2010 with exact, finite-"
                          "difference, low-pass filtered difference or Kalman-filter "
                          "derivatives (default: paper)")
    sim.add_argument("--thrust-law", choices=("paper", "lee", "kar"), default=None,
                     help="paper: eq. (pos4), positive and bounded; lee: |f_d| cos(angle), "
                          "negative beyond 90 degrees; kar: |f_d| (default: the gains file's "
                          "for paper, lee for the Lee baselines)")
    sim.add_argument("--duration", type=positive_number(), default=None, metavar="S",
                     help="simulated seconds (default: a replayed log's own length, the part "
                          "replayed; 30 for a built-in or a looped replay)")
    sim.add_argument("--control-rate", type=positive_number(), default=250.0, metavar="HZ",
                     help="controller rate, Hz (default 250)")
    sim.add_argument("--physics-rate", type=positive_number(), default=1000.0, metavar="HZ",
                     help="physics integration rate, Hz (default 1000)")
    sim.add_argument("--reference-rate", type=positive_number(), default=None, metavar="HZ",
                     help="sample rate of a built-in or YAML reference, Hz (default: a sample "
                          "every control step); a replayed log keeps its own timing")
    sim.add_argument("--reference-noise-m", type=positive_number(allow_zero=True), default=0.0,
                     metavar="SIGMA", help="white noise on a built-in or YAML reference's "
                                           "sampled positions, standard deviation in m "
                                           "(default 0)")
    sim.add_argument("--reference-jitter", type=parse_fraction, default=0.0, metavar="FRACTION",
                     help="jitter of a built-in or YAML reference's sample interval, +- this "
                          "fraction of it, 0 to 0.9 (default 0)")
    sim.add_argument("--motor-lag", action="store_true",
                     help="first-order rotor lag, the vehicle file's motor_time_constant_s "
                          "(default off)")
    sim.add_argument("--initial-attitude-error-deg", type=float, default=0.0, metavar="A",
                     help="initial roll error about the body x axis, degrees (default 0)")
    sim.add_argument("--initial-position-offset", type=parse_vec3, default=(0.0, 0.0, 0.0),
                     metavar="X,Y,Z", help="initial offset from the reference's start, NED, m "
                                           "(default 0,0,0)")
    add_realism_arguments(sim)  # sitl-vehicle's, one definition
    sim.add_argument("--seed", type=int, default=0, metavar="N",
                     help="seed of the reference noise and jitter, of the built-in 'target' "
                          "trajectory, and of the gusts and the sensor noise (each its own "
                          "stream; default 0)")
    sim.add_argument("--json", action="store_true",
                     help="print the summary as one JSON object (null for a metric that does "
                          "not exist)")
    sim.add_argument("--log", type=Path, default=None, metavar="FILE",
                     help="write the per-step control log (CSV, one row per control step) to "
                          "FILE, and the vehicle and its limits beside it (<stem>.meta.json) "
                          "for companion plot")
    replay_arguments(sim, "sim")
    sim.set_defaults(handler=cmd_sim)

    campaign_arguments(sub)

    gains = sub.add_parser("gains", help="gains tools", description="Gains tools.")
    gains_sub = gains.add_subparsers(dest="gains_command", required=True, metavar="ACTION")
    check = gains_sub.add_parser(
        "check", help="evaluate Lemma 1, (Gain1)-(Gain6) and the gains' asks of the actuators",
        description="Evaluate Lemma 1 and the paper's conditions (Gain1)-(Gain6) of Theorem 2 "
                    "for a vehicle and gains file: which hold, which fail, by how much (each "
                    "margin with its unit), and which (Gain3, Gain6) are not unit-consistent. "
                    "Then set what the gains ask against what the vehicle can give: Lemma 1's "
                    "thrust bound alpha1 against the collective thrust F_max, alpha2 against "
                    "0, and the moment k_R e_R at 2, 5 and 10 degrees of attitude error "
                    "against the roll, pitch and yaw authority (full scale and at hover), "
                    "with the error angle at which k_R e_R alone saturates each axis. Ends "
                    "with a verdict for this vehicle and these gains. A report: the exit "
                    "status is 0 whatever the verdict.")
    check.add_argument("--vehicle", default="f450", help="vehicle name or file (default: f450)")
    check.add_argument("--gains", default=None,
                       help="gains name or file, or auto with --reference (default: the "
                            "vehicle's own gains file if shipped, else 'default')")
    check.add_argument("--h2", type=positive_number(), default=None, metavar="A",
                       help="bound on |x_d''| in m/s^2 (default: the gains file's h2, or the "
                            "one --gains auto chose for --reference)")
    check.add_argument("--reference", default=None, metavar="REFERENCE",
                       help="a built-in trajectory (sampled at 250 Hz), trajectory YAML or pose "
                            "log: check the gains --gains auto chooses for it (--gains auto); "
                            "its measured h2 is set against the gains' on stderr")
    check.add_argument("--json", action="store_true",
                       help="print the result as strict JSON (NaN and infinities as null)")
    check.set_defaults(handler=cmd_gains_check)

    run = sub.add_parser(
        "run", help="fly the controller over MAVLink (the SITL or a real autopilot)",
        description="Fly the paper's controller over MAVLink against the built-in SITL or a "
                    "real PX4 / ArduPilot autopilot: a 4 s takeoff to the reference's start, "
                    "then --duration s of tracking. Nothing arms unless --arm is given; every "
                    "exit hands the vehicle back to the autopilot (Hold, or Land with "
                    "--land-at-end). Writes DIR/flight-<time>.tlog and the control log "
                    "DIR/flight-<time>-control.csv; prints the tracking summary. Exit status "
                    "3 when the flight is refused (the reason on stderr). Read "
                    "docs/real-vehicle.md before flying a real vehicle.")
    run.add_argument("--connect", default="udpin:0.0.0.0:14540", metavar="URL",
                     help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial device "
                          "such as /dev/ttyACM0 (default udpin:0.0.0.0:14540, where PX4 SITL "
                          "sends)")
    run.add_argument("--baud", type=positive_number(int), default=921600, metavar="BAUD",
                     help="serial baud rate (default 921600)")
    flight_arguments(run, "run")
    run.add_argument("--output", choices=[o.value for o in Output], default="auto",
                     help="actuator: SET_ACTUATOR_CONTROL_TARGET, thrust and moments (PX4 <= "
                          "1.13); rates: SET_ATTITUDE_TARGET body rates from the paper's "
                          "attitude law, the autopilot closes only its rate loop (PX4, "
                          "ArduPilot GUIDED); attitude: SET_ATTITUDE_TARGET R_d, the "
                          "autopilot's attitude loop; auto: what flew best on this autopilot "
                          "and version (README, \"Which output\"; default auto)")
    run.add_argument("--arm", action="store_true",
                     help="let the companion arm the vehicle (default: a disarmed vehicle is "
                          "refused; arm it from the ground station)")
    run.add_argument("--configure-autopilot", action="store_true",
                     help="set the autopilot parameters the companion needs (ArduCopter "
                          "GUID_OPTIONS bit 3, GUID_TIMEOUT; PX4 COM_OF_LOSS_T), showing old "
                          "and new values and reading each back (default: only read them, "
                          "and refuse without GUID_OPTIONS bit 3)")
    run.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                     help="sign the link with this key (companion signing keygen FILE)")
    run.add_argument("--require-signing", action="store_true",
                     help="refuse to fly unless the autopilot signs with the same key")
    run.add_argument("--land-at-end", action="store_true",
                     help="hand back with Land instead of Hold, and follow the landing")
    run.add_argument("--target-system", type=positive_number(int), default=1, metavar="N",
                     help="the autopilot's MAVLink system id (default 1)")
    run.add_argument("--rate", type=positive_number(), default=250.0, metavar="HZ",
                     help="control rate, Hz: attitude samples asked for at this rate, one "
                          "control step each (default 250)")
    run.add_argument("--log-max-mb", type=positive_number(), default=DEFAULT_LOG_MAX_MB,
                     metavar="MB", help="stop writing a log (tlog or control log) at this size; "
                     "the flight goes on (default %(default)g MB, about 2.4 h of control log)")
    run.add_argument("--max-round-trip-ms", type=positive_number(), default=None, metavar="MS",
                     help="the link's round trip allowed, ms, at most 1000 (TIMESYNC; default "
                          "15 for actuator, 50 for rates, 100 for attitude output): raise it "
                          "only for a link whose delay this vehicle's loops are known to tolerate "
                          "(docs/real-vehicle.md)")
    run.add_argument("--hover-thrust-estimate", choices=("on", "off"), default="on",
                     help="attitude and rates output: scale SET_ATTITUDE_TARGET thrust by the "
                          "hover thrust learnt in flight, started from MPC_THR_HOVER / "
                          "MOT_THST_HOVER or the vehicle file (off: the file's map; the "
                          "estimate is still reported; docs/real-vehicle.md; default on)")
    run.set_defaults(handler=cmd_run)

    demo = sub.add_parser(
        "demo", help="start the built-in SITL and fly a figure-8 on it over MAVLink",
        description="Start the built-in SITL (sitl-vehicle, lockstep clock) in a child process "
                    "on a free loopback port, arm it, take off (4 s), fly the reference "
                    "(default: the figure-8) with the paper's controller over real MAVLink, "
                    "land, print the summary and shut the SITL down. Writes "
                    "DIR/flight-<time>.tlog, the control log DIR/flight-<time>-control.csv "
                    "and, with matplotlib installed, its figures in "
                    "DIR/flight-<time>-control_plots/. Exit status 3 when the flight is "
                    "refused. The reference always starts above the vehicle, at its own "
                    "altitude, or 1.5 m above home for a log that starts on the ground "
                    "(companion run has --takeoff-altitude, --anchor and --match-heading).")
    flight_arguments(demo, "demo")
    demo.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                      help="which autopilot the SITL emulates (default px4)")
    demo.add_argument("--autopilot-version", default=None, metavar="X.Y.Z",
                      help="the release the SITL emulates (sitl-vehicle --autopilot-version; "
                           "default px4 1.13.3, ardupilot 4.5.7)")
    demo.add_argument("--output", choices=[o.value for o in Output], default="auto",
                      help="actuator, rates or attitude setpoints, as for run (default auto: "
                           "what flew best on that autopilot and version, README \"Which "
                           "output\")")
    demo.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                      help="sign both ends of the demo's link with this key (companion signing "
                           "keygen FILE)")
    demo.set_defaults(handler=cmd_demo)

    signing = sub.add_parser("signing", help="MAVLink 2 signing keys",
                             description="MAVLink 2 signing: make a key, provision a vehicle.")
    signing_sub = signing.add_subparsers(dest="signing_command", required=True, metavar="ACTION")
    keygen = signing_sub.add_parser("keygen", help="write a new 32-byte key (mode 600)",
                                    description="Write a new random 32-byte signing key, as "
                                                "64 hex characters, readable by you only "
                                                "(mode 600). An existing file is never "
                                                "overwritten; its folder must exist.")
    keygen.add_argument("file", type=Path, metavar="FILE", help="the key file to create")
    keygen.set_defaults(handler=cmd_keygen)
    provision = signing_sub.add_parser(
        "provision", help="send SETUP_SIGNING to a vehicle",
        description="Wait (up to 10 s) for the vehicle's HEARTBEAT, then send it the key with "
                    "SETUP_SIGNING (an autopilot or the SITL). Do this over a link you trust "
                    "(USB, a cable): the key travels in the clear. Exit status 3 when no "
                    "heartbeat comes.")
    provision.add_argument("--connect", required=True, metavar="URL",
                           help="the vehicle's link: udpin:HOST:PORT, udpout:HOST:PORT, "
                                "tcp:HOST:PORT or a serial device such as /dev/ttyACM0")
    provision.add_argument("--baud", type=positive_number(int), default=921600, metavar="BAUD",
                           help="serial baud rate (default 921600)")
    provision.add_argument("--key", type=Path, required=True, metavar="FILE",
                           help="the key file (companion signing keygen FILE; mode 600)")
    provision.add_argument("--target-system", type=positive_number(int), default=1, metavar="N",
                           help="the vehicle's MAVLink system id (default 1)")
    provision.set_defaults(handler=cmd_provision)

    ref = sub.add_parser("reference", help="reference tools", description="Reference tools.")
    ref_sub = ref.add_subparsers(dest="reference_command", required=True, metavar="ACTION")
    inspect = ref_sub.add_parser(
        "inspect", help="check a reference before flying it",
        description="Duration, sample rate and jitter, gaps, noise, the paper's Assumption 1 "
                    "bounds estimated from the samples, whether the vehicle can follow it, and "
                    "the projection bound and filter constants suggested for it. A built-in "
                    "or YAML trajectory is sampled at 50 Hz for 30 s; a pose log as logged "
                    "(before any replay option).")
    inspect.add_argument("source", metavar="SOURCE",
                         help=f"built-in trajectory ({names_of('trajectories')}), trajectory "
                              "YAML file, or a pose log: .csv, .ulg (PX4 ULog), .tlog (MAVLink) "
                              "or .bin (ArduPilot DataFlash); not live:")
    inspect.add_argument("--vehicle", default="f450", metavar="NAME_OR_FILE",
                         help="vehicle to check the reference against: built-in name or vehicle "
                              "YAML file (default f450)")
    inspect.add_argument("--plot", type=Path, default=None, metavar="DIR",
                         help="also draw the reference into DIR: inspect_top_view.png, "
                              "inspect_altitude.png, inspect_intervals.png (needs matplotlib)")
    inspect.add_argument("--json", action="store_true",
                         help="print the result as one JSON object (null for what cannot be "
                              "estimated)")
    reader_arguments(inspect)
    inspect.set_defaults(handler=cmd_reference_inspect)

    bench = sub.add_parser("bench", help="benchmarks (print figures; not tests)",
                           description="Benchmarks: they print figures, they do not pass or "
                                       "fail.")
    bench_sub = bench.add_subparsers(dest="bench_command", required=True, metavar="WHAT")
    control = bench_sub.add_parser(
        "control", help="median time of one control step of each controller, and the "
                        "real-time factor of companion sim",
        description="Median and 99th percentile time (us) of one control step of each "
                    "controller, flying figure8 closed loop on the F450 at 250 Hz, and the "
                    "real-time factor of companion sim on 30 s of figure8.")
    control.add_argument("--json", action="store_true", help="print the figures as JSON")
    control.add_argument("--steps", type=positive_number(int), default=5000, metavar="N",
                         help="control steps timed per controller (default 5000)")
    control.set_defaults(handler=cmd_bench_control)
    link_bench = bench_sub.add_parser(
        "link", help="the companion's loop against the SITL in real time: loop rate, latency, "
                     "CPU split",
        description="Start the built-in SITL in real time and fly a hover at 250 Hz, then at "
                    "500 Hz: loop rate and overruns, latency (us) from a state message's "
                    "arrival to the command's send, and CPU per cycle (decode, control, "
                    "encode and send).")
    link_bench.add_argument("--json", action="store_true", help="print the figures as JSON")
    link_bench.add_argument("--seconds", type=positive_number(), default=6.0, metavar="S",
                            help="seconds of tracking per rate (default 6)")
    link_bench.add_argument("--rates", type=rate_list, default=(250.0, 500.0), metavar="HZ,HZ",
                            help="control rates to measure, comma-separated (default 250,500)")
    link_bench.set_defaults(handler=cmd_bench_link)
    sim_bench = bench_sub.add_parser(
        "sim", help="companion sim's real-time factor, compiled against interpreted",
        description="Fly companion sim's figure-8 (the paper's controller, F450, 250 Hz) in "
                    "child processes, the installed compiled build and the same modules "
                    "interpreted (COMPANION_INTERPRETED=1) taking turns, and print the median "
                    "and best real-time factor of each and the ratio of the medians.")
    sim_bench.add_argument("--json", action="store_true", help="print the figures as JSON")
    sim_bench.add_argument("--duration", type=positive_number(), default=30.0, metavar="S",
                           help="simulated seconds per flight (default 30)")
    sim_bench.add_argument("--rounds", type=positive_number(int), default=5, metavar="N",
                           help="flights per build (default 5)")
    sim_bench.set_defaults(handler=cmd_bench_sim)
    campaign_bench = bench_sub.add_parser(
        "campaign", help="campaign throughput (runs/s) on 1 and on 2 worker processes",
        description="Fly one fixed small campaign (figure8, paper and lee-kf, dispersed mass "
                    "and wind) on 1 local worker process, then on 2, --repeat times each, and "
                    "print the median throughput in runs/s of each and their ratio.")
    campaign_bench.add_argument("--json", action="store_true", help="print the figures as JSON")
    campaign_bench.add_argument("--draws", type=positive_number(int), default=12, metavar="N",
                                help="draws of the campaign; it flies 2 runs per draw "
                                     "(default 12)")
    campaign_bench.add_argument("--duration", type=positive_number(), default=10.0,
                                metavar="S", help="simulated seconds per run (default 10)")
    campaign_bench.add_argument("--repeat", type=positive_number(int), default=3, metavar="N",
                                help="measurements per worker count; medians are printed "
                                     "(default 3)")
    campaign_bench.set_defaults(handler=cmd_bench_campaign)

    plot = sub.add_parser(
        "plot", help="figures (PNG) of a flight from its control log",
        description="Write PNG figures of one flight from its per-step control log (CSV): "
                    "path.png, position_error.png, attitude_error.png, commands.png (against "
                    "the vehicle's thrust and moment limits) and estimates.png (the "
                    "controller's reference-derivative estimates), and print their paths. "
                    "Needs matplotlib: pip install 'geometric-companion[plot]'.")
    plot.add_argument("log", type=Path, metavar="LOG",
                      help="control log CSV: companion sim --log FILE, or the "
                           "flight-<time>-control.csv of companion run and demo")
    plot.add_argument("--out", type=Path, default=None, metavar="DIR",
                      help="folder for the figures (default: <log folder>/<log stem>_plots)")
    plot.add_argument("--vehicle", default=None, metavar="NAME_OR_FILE",
                      help="built-in vehicle name or vehicle YAML file whose thrust and moment "
                           "limits the commands figure draws (default: the vehicle recorded "
                           "beside the log in <log stem>.meta.json; without one, no limits)")
    plot.set_defaults(handler=cmd_plot)
    return parser


def campaign_arguments(sub) -> None:
    """``companion campaign FILE``."""
    p = sub.add_parser(
        "campaign", help="fly many simulated flights over dispersions and gains grids",
        description="Fly the campaign a YAML file describes (docs/campaigns.md): controllers "
                    "and gains (files or grids over named constants), references, fixed, "
                    "swept and randomly dispersed simulation settings, each run one companion "
                    "sim flight. Writes into the output folder the table of every run "
                    "(results.parquet with pyarrow, results.csv without), summary.json "
                    "(percentiles per controller and gains, each failure with the companion "
                    "sim command that replays it) and figures (with matplotlib); prints the "
                    "summary. Runs already in the folder are not flown again. Exit status 0 "
                    "whatever the runs did (failures are results), 2 for a bad file or "
                    "option.")
    p.add_argument("file", type=Path, metavar="FILE",
                   help=f"campaign YAML file, or a shipped campaign ({names_of('campaigns')})")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default runs/campaign-<name>/)")
    p.add_argument("--workers", type=positive_number(int), default=None, metavar="N",
                   help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help="fly on the Dask cluster of this scheduler instead (needs "
                        "pip install 'geometric-companion[campaign]' here and on the workers)")
    p.add_argument("--fresh", action="store_true",
                   help="discard the results already in the output folder and fly everything "
                        "(needed when the campaign file changed since they were flown)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="override runs, seed or a sim: field of the file, e.g. --set "
                        "duration_s=4 --set runs=3 (repeatable; the value is read as YAML)")
    p.add_argument("--report", type=Path, default=None, metavar="PAGE.md",
                   help="regenerate the tables of this docs page from the results (the file's "
                        "report: section; between <!-- campaign-table: ID --> markers)")
    p.add_argument("--worst", type=positive_number(int, allow_zero=True), default=3,
                   metavar="N", help="fly the N worst runs again with a control log and draw "
                                     "them (default 3)")
    p.add_argument("--no-plots", action="store_true", help="no figures, no re-flown runs")
    p.add_argument("--csv", action="store_true",
                   help="write results.csv even when pyarrow is installed")
    p.add_argument("--dry-run", action="store_true",
                   help="check the file and print how many flights it makes; fly nothing")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=cmd_campaign)


def gains_help() -> str:
    """--gains of sim, run and demo."""
    return (f"built-in gains ({names_of('gains')}), a gains YAML file, or auto: chosen from the "
            "reference's measured rate, jitter and noise, within Lemma 1 (default: auto for a "
            "replayed log or a live target; for a built-in, the vehicle's own gains file if "
            "shipped, e.g. lee2010, else default)")


def reference_help(command: str) -> str:
    """--reference: what ``load_reference_arg`` accepts."""
    live = ("" if command == "sim" else
            ", or live:URL@SYSID to follow vehicle SYSID seen on a second MAVLink link URL")
    return (f"what to track: a built-in trajectory ({names_of('trajectories')}), a trajectory "
            "YAML file, a pose log to replay (.csv, .ulg, .tlog, .bin; see the options below)"
            f"{live} (default figure8)")


def replay_arguments(p, command: str) -> None:
    """The replay (and live target) options of ``command``: sim, run or demo."""
    placing = "--standoff, --altitude" if command == "demo" else "--anchor, --standoff, --altitude"
    g = p.add_argument_group(
        "replaying a pose log (--reference LOG.csv|.ulg|.tlog|.bin) or following a live "
        "target (--reference live:URL@SYSID)",
        "A replay keeps the log's own timing (irregular, with gaps) and lasts as long as the "
        "log. A log whose time goes back is split into monotonic segments, the longest "
        "replayed (--segment N picks another); one with a gap over --max-gap, a position jump "
        "no vehicle can fly or units that look wrong is refused, with a --window that avoids "
        "it; samples marked invalid or non-finite and duplicated stamps are dropped with a "
        "warning. A live target takes the position "
        f"options ({placing}) relative to its first pose received. "
        "Their gains are chosen from the measured rate, jitter and noise unless --gains names "
        "them (--gains auto, the default; reference inspect shows the choice).")
    g.add_argument("--window", type=parse_window, default=(None, None), metavar="START:END",
                   help="the part of the log (of its segment, --segment) to replay, s from "
                        "its start; either end may be left out, e.g. 10: (default: all of it)")
    g.add_argument("--speed-factor", type=positive_number(), default=1.0, metavar="N",
                   help="replay N times faster, e.g. 0.5 for half speed (default 1)")
    if command == "sim":
        g.add_argument("--anchor", default="vehicle", metavar="vehicle|log|N,E,D",
                       help="N,E,D: move the reference's first point there, NED m; vehicle "
                            "(default) or log: keep the logged positions (the simulated "
                            "vehicle starts on the first point either way)")
    elif command == "run":
        g.add_argument("--anchor", default="vehicle", metavar="vehicle|log|N,E,D",
                       help="vehicle: the first point goes above the vehicle, at its logged "
                            "height above home, 1.5 m above home for a log that starts on "
                            "the ground, or --takeoff-altitude (default); log: fly the logged "
                            "positions; N,E,D: move the first point there, NED m")
        g.add_argument("--match-heading", action="store_true",
                       help="turn the reference so its first heading is the vehicle's "
                            "(default: the logged headings)")
        g.add_argument("--below-home", choices=("clip", "refuse"), default="clip",
                       help="points of the reference below home (the NED origin): clip flies "
                            "them at home's height, with a warning naming how much and when; "
                            "refuse refuses the flight, naming the times (default clip)")
        g.add_argument("--force", action="store_true",
                       help="fly a reference that reference inspect calls infeasible for the "
                            "vehicle (thrust or tilt beyond what it can give; refused, exit "
                            "3, without it)")
    g.add_argument("--standoff", type=parse_vec3, default=(0.0, 0.0, 0.0), metavar="F,R,D",
                   help="offset from the target in its heading frame: forward, right, down, m "
                        "(default 0,0,0; e.g. -2,0,0: 2 m behind)")
    g.add_argument("--altitude", type=positive_number(), default=None, metavar="M",
                   help="fly at this height above the local NED origin, m, instead of the "
                        "logged one")
    g.add_argument("--loop", action="store_true",
                   help="replay the log again and again, each lap's end blended into its "
                        "start (at most 1 s or a tenth of the log; default: once)")
    g.add_argument("--max-gap", type=positive_number(), default=1.0, metavar="S",
                   help="refuse a log with a gap longer than this, s (default 1)")
    reader_arguments(g)


def reader_arguments(g) -> None:
    """How to read a pose log: shared by replays and ``reference inspect``."""
    g.add_argument("--columns", default=None, metavar="MAP",
                   help=".csv: the header names of the roles time, north, east, down, yaw, "
                        "e.g. time=t,north=x,east=y,down=z,yaw=psi (default time_s, north_m, "
                        "east_m, down_m, yaw_rad or yaw_deg; local NED; units from a name's "
                        "suffix: _s _ms _us, _m _cm _mm, _rad _deg _cdeg; SI without one)")
    g.add_argument("--topic", default=None, metavar="TOPIC",
                   help=".ulg: the position topic: vehicle_local_position (default), "
                        "vehicle_local_position_groundtruth, vehicle_odometry, or any topic "
                        "with x, y, z or position[0..2] in local NED")
    g.add_argument("--instance", type=int, default=None, metavar="N",
                   help=".ulg: the topic's instance (default 0)")
    g.add_argument("--message", default=None, metavar="MESSAGE",
                   help="the position message: .tlog LOCAL_POSITION_NED, ODOMETRY, "
                        "ATT_POS_MOCAP or GLOBAL_POSITION_INT; .bin XKF1, NKF1 or POS "
                        "(default: the first of these with a valid position)")
    g.add_argument("--system", type=int, default=None, metavar="N",
                   help=".tlog: the MAVLink system id whose positions to read (default: the "
                        "only one sending them)")
    g.add_argument("--component", type=int, default=None, metavar="N",
                   help=".tlog: the component id whose positions to read (default: the only "
                        "one sending them)")
    g.add_argument("--segment", type=positive_number(int), default=None, metavar="N",
                   help="a log whose time goes back is split into monotonic segments, "
                        "numbered from 1 in file order: use segment N (default: the longest)")


def flight_arguments(p, command: str) -> None:
    """The options ``run`` and ``demo`` share (``command``: which)."""
    flies = "the vehicle the controller is built for" + (
        " and the SITL flies" if command == "demo" else "")
    p.add_argument("--vehicle", default="f450", metavar="NAME_OR_FILE",
                   help=f"built-in vehicle ({names_of('vehicles')}) or vehicle YAML file: "
                        f"{flies} (default f450)")
    p.add_argument("--gains", default=None, metavar="NAME_OR_FILE",
                   help=gains_help())
    p.add_argument("--reference", default="figure8", metavar="REFERENCE",
                   help=reference_help(command))
    p.add_argument("--duration", type=positive_number(), default=None, metavar="S",
                   help="seconds of tracking after the 4 s takeoff (default: a replayed log's "
                        "own length, the part replayed; 16 for a built-in, a looped replay or "
                        "a live target); a lost live target may end it sooner")
    if command == "run":
        p.add_argument("--takeoff-altitude", type=positive_number(), default=None, metavar="M",
                       help="height of the reference's start above home (the NED origin, or "
                            "the vehicle if it starts below it), m (default: the reference's "
                            "own; 1.5 for a replay or live target that starts on the ground); "
                            "not with --anchor log or N,E,D")
    p.add_argument("--log-dir", type=Path, default=Path("runs"), metavar="DIR",
                   help="folder for flight-<time>.tlog and the control log "
                        "flight-<time>-control.csv (default runs/)")
    p.add_argument("--json", action="store_true",
                   help="print the summary as one JSON object (null for a metric that does "
                        "not exist)")
    replay_arguments(p, command)
