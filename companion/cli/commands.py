"""The ``companion`` subcommands: each turns parsed arguments into library calls and prints
through :mod:`companion.cli.output`; returns the exit status."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from companion.cli.output import (
    print_figures,
    print_flight,
    print_json,
    print_status,
    print_summary,
)
from companion.cli.values import parse_vec3
from companion.config.files import ConfigError
from companion.records.files import MB
from companion.tools.plotting import PlotUnavailable


def reader_options(args) -> dict:
    reader = {}
    if args.columns:
        from companion.reference.read_csv import parse_column_mapping

        reader["columns"] = parse_column_mapping(args.columns)
    for name in ("topic", "instance", "message", "system", "component"):
        if getattr(args, name) is not None:
            reader[name] = getattr(args, name)
    return reader


def load_reference_arg(args):
    from companion.reference.replay import ReplayOptions
    from companion.reference.sources import is_log, load_reference

    live = args.reference.startswith("live:")
    if not live and not is_log(args.reference):
        return load_reference(args.reference, seed=getattr(args, "seed", None))
    start = None
    anchor = getattr(args, "anchor", "vehicle")  # demo has no --anchor
    if anchor not in ("vehicle", "log"):
        try:
            start = parse_vec3(anchor)
        except argparse.ArgumentTypeError as exc:
            raise ValueError(f"--anchor {anchor!r}: expected vehicle, log or N,E,D in metres "
                             f"({exc})") from None
    replay = ReplayOptions(window_s=args.window, speed=args.speed_factor,
                           standoff_frd_m=args.standoff, altitude_m=args.altitude,
                           start_ned_m=start, loop=args.loop)
    if live:
        from companion.reference.live_target import LiveTarget
        from companion.reference.sources import parse_live

        url, system = parse_live(args.reference)
        key = None
        if getattr(args, "signing_key", None) is not None:  # the live link is signed too
            from companion.link.signing import load_key

            key = load_key(args.signing_key)
        return LiveTarget(url, system, replay, signing_key=key,
                          require_signing=getattr(args, "require_signing", False))
    return load_reference(args.reference, replay=replay, max_gap_s=args.max_gap,
                          segment=args.segment, **reader_options(args))


def name_the_end(summary: dict, end_reason: str | None) -> None:
    """A flight that ran its reference to the end says which end (the log's, or --duration's
    cut of it), instead of the flight's generic "reference ended"."""
    if end_reason and summary.get("end") == "completed" and \
            str(summary.get("end_reason", "")).startswith("reference ended"):
        summary["end_reason"] = end_reason


def load_common(vehicle_name: str, gains_name: str | None):
    from companion.config.gains import default_gains_name, load_gains
    from companion.vehicle import load_vehicle

    vehicle = load_vehicle(vehicle_name)
    gains = load_gains(gains_name or default_gains_name(vehicle.name))
    return vehicle, gains


def prepare(args, command: str):
    """(vehicle, trajectory, Prepared) for sim, run or demo: the reference, its gains
    (``--gains auto``, the default for replays and live targets) and, for a flight, the plan's
    checks (companion/tools/preflight.py); what they say goes to stderr. Raises PlanRefused."""
    from companion.reference import builtin_trajectory_names
    from companion.tools import preflight
    from companion.vehicle import load_vehicle

    vehicle = load_vehicle(args.vehicle)
    trajectory = load_reference_arg(args)
    if args.gains in (None, "auto") and args.reference.startswith("live:"):
        print(f"companion {command}: gains auto: watching the live target for "
              f"{preflight.auto_gains.LIVE_WATCH_S:g} s", file=sys.stderr)
    if command == "sim":
        prepared = preflight.choose_gains(
            vehicle, trajectory, args.gains, rate_hz=args.reference_rate or args.control_rate,
            noise_m=args.reference_noise_m, jitter_fraction=args.reference_jitter,
            seed=args.seed)
    else:
        anchor = getattr(args, "anchor", "vehicle")
        prepared = preflight.prepare_flight(
            vehicle, trajectory, args.gains, rate_hz=getattr(args, "rate", 250.0),
            takeoff_altitude_m=getattr(args, "takeoff_altitude", None),
            anchor=anchor == "vehicle", match_heading=getattr(args, "match_heading", False),
            below_home=getattr(args, "below_home", "clip"),
            check_feasible=command == "run" and args.reference not in builtin_trajectory_names(),
            force=getattr(args, "force", False))
    for line in [*prepared.gains_lines, *prepared.notes]:
        print(f"companion {command}: {line}", file=sys.stderr)
    return vehicle, trajectory, prepared


def cmd_reference_inspect(args) -> int:
    from companion.tools.reference_inspect import format_inspection, inspect_source

    result, plots = inspect_source(args.source, args.vehicle, args.plot, segment=args.segment,
                                   **reader_options(args))
    if args.json:
        print_json({**result, "plots": [str(p) for p in plots]})
    else:
        print(format_inspection(result))
        for path in plots:
            print(path)
    return 0


def cmd_keygen(args) -> int:
    from companion.link.signing import generate_key

    print(f"wrote a new signing key to {generate_key(args.file)} (mode 600)")
    return 0


def cmd_provision(args) -> int:
    import time

    from companion.link.connection import CompanionLink
    from companion.link.signing import clock_timestamp, load_key, setup_link_signing

    key = load_key(args.key)
    where = f"system {args.target_system} on {args.connect}"
    confirm_s = 5.0  # autopilots send HEARTBEAT at 1 Hz

    def autopilot_heartbeat(msgs) -> bool:  # docs/design.md, "Messages": component 1's
        return any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == args.target_system
                   and m.get_srcComponent() == 1 for m in msgs)

    link = CompanionLink(args.connect, args.baud, args.target_system)
    try:
        deadline = time.monotonic() + 10
        while not autopilot_heartbeat(link.receive(0.2)):
            if time.monotonic() >= deadline:
                print(f"companion signing provision: no heartbeat from {where} within 10 s: "
                      "check the link", file=sys.stderr)
                return 3
        stamp = clock_timestamp()  # 10 us since 2015: the vehicle's new signing timestamp
        link.send(link.mav.setup_signing_encode(args.target_system, 1, key, stamp))
        print(f"sent SETUP_SIGNING to {where}; checking that it now signs with the key")
        # an autopilot may ignore SETUP_SIGNING (no signing support, or already signing with
        # another key, when it refuses an unsigned one): from now on take only frames signed
        # with the new key, and require the vehicle's HEARTBEAT among them
        guard = setup_link_signing(link.conn, key, accept_unsigned=False,
                                   initial_timestamp=stamp)
        signing = link.conn.mav.signing
        deadline = time.monotonic() + confirm_s
        while time.monotonic() < deadline:
            if autopilot_heartbeat(link.receive(0.2)):
                print(f"provisioned: {where} signs with the key of {args.key}")
                return 0
        unsigned = signing.reject_count - guard.refused_total
        seen = ("its frames are signed, but not with this key" if guard.refused["signature"]
                else "its frames still come unsigned" if unsigned > 0
                else "frames signed with this key but stamped outside the accepted window "
                     "(check both clocks)" if guard.refused_total
                else "no frame came at all")
        print(f"companion signing provision: failed: {where} did not sign with the key of "
              f"{args.key} within {confirm_s:g} s of SETUP_SIGNING ({seen}). Check that the "
              "autopilot supports MAVLink 2 signing and takes SETUP_SIGNING on this link, that "
              "it was not signing with another key already (it then ignores an unsigned "
              "SETUP_SIGNING: clear that key, e.g. over USB), and that the link carries "
              "MAVLink 2; then provision again", file=sys.stderr)
        return 3
    finally:
        link.close()


def cmd_run(args) -> int:
    from companion.flight import FlightOptions, FlightRefused
    from companion.flight.run import run_flight
    from companion.link.output import Output
    from companion.reference.flight_plan import PlanRefused
    from companion.reference.replay import flight_length

    try:
        vehicle, trajectory, prepared = prepare(args, "run")
    except PlanRefused as exc:  # before anything connects, let alone arms
        print(f"companion run: refused: {exc}", file=sys.stderr)
        return 3
    gains = prepared.gains
    duration, end_reason = flight_length(trajectory, args.duration, 16.0)
    options = FlightOptions(output=Output(args.output), duration_s=duration, arm=args.arm,
                            configure_autopilot=args.configure_autopilot,
                            land_at_end=args.land_at_end, rate_hz=args.rate,
                            target_system=args.target_system,
                            takeoff_altitude_m=args.takeoff_altitude,
                            anchor_to_vehicle=args.anchor == "vehicle",
                            match_heading=args.match_heading,
                            hover_thrust_estimate=args.hover_thrust_estimate == "on")
    if args.max_round_trip_ms is not None:
        if args.max_round_trip_ms > 1000.0:
            raise ValueError(f"--max-round-trip-ms must be in (0, 1000] ms, got "
                             f"{args.max_round_trip_ms:g}")
        limit_s = args.max_round_trip_ms / 1000.0
        options.limits = dataclasses.replace(options.limits, max_round_trip_actuator_s=limit_s,
                                             max_round_trip_attitude_s=limit_s,
                                             max_round_trip_rates_s=limit_s)
    key = timestamps = None
    if args.signing_key is not None:
        from companion.link.signing import TimestampStore, load_key

        key = load_key(args.signing_key)
        timestamps = TimestampStore.beside(args.signing_key)
        timestamps.load()  # a damaged file is refused here, before anything is opened
    try:
        result = run_flight(args.connect, args.baud, vehicle, gains, trajectory, options,
                            args.log_dir, signing_key=key, signing_timestamps=timestamps,
                            require_signing=args.require_signing, on_status=print_status,
                            log_max_bytes=int(args.log_max_mb * MB))
    except FlightRefused as exc:
        print(f"companion run: refused: {exc}", file=sys.stderr)
        return 3
    except (KeyboardInterrupt, ConfigError, ValueError, OSError):
        raise  # main() prints these in one line
    except Exception as exc:  # the flight has handed the vehicle back before this
        print(f"companion run: error: {exc!r}; the vehicle was handed back (see the log)",
              file=sys.stderr)
        return 5
    name_the_end(result.summary, end_reason)
    result.summary.update(prepared.summary())
    print_flight(result.summary, args.json)
    status = result.summary["exit_status"]
    if status:
        print(f"companion run: ended early: {result.summary['end_reason']}", file=sys.stderr)
    return status


def cmd_demo(args) -> int:
    from companion.flight import FlightRefused
    from companion.link.output import Output
    from companion.reference.replay import flight_length
    from companion.tools.demo import run_demo

    vehicle, trajectory, prepared = prepare(args, "demo")
    gains = prepared.gains
    duration, end_reason = flight_length(trajectory, args.duration, 16.0)
    try:
        result = run_demo(vehicle, gains, trajectory, args.log_dir, args.autopilot,
                          duration, Output(args.output), signing_key_file=args.signing_key,
                          on_status=print_status, autopilot_version=args.autopilot_version)
    except FlightRefused as exc:
        print(f"companion demo: refused: {exc}", file=sys.stderr)
        return 3
    from companion.tools.plotting import plot_flight

    try:
        out = result.control_log_path.with_name(result.control_log_path.stem + "_plots")
        result.summary["plots"] = [str(p) for p in plot_flight(result.control_log_path, out)]
    except PlotUnavailable as exc:
        result.summary["plots"] = f"none: {exc}"
    name_the_end(result.summary, end_reason)
    result.summary.update(prepared.summary())
    print_flight(result.summary, args.json)
    return result.summary["exit_status"]


def cmd_sim(args) -> int:
    from companion.config.arguments import realism_options
    from companion.control.controller import ControllerKind
    from companion.control.thrust import ThrustLaw
    from companion.reference.replay import flight_length
    from companion.tools.sim import SimConfig, run_simulation

    if args.reference.startswith("live:"):
        raise ValueError(f"--reference {args.reference}: a live target is followed over MAVLink "
                         "by companion run (or demo); companion sim flies built-in trajectories, "
                         "trajectory files and pose logs")
    vehicle, trajectory, prepared = prepare(args, "sim")
    gains = prepared.gains
    duration, end_reason = flight_length(trajectory, args.duration, 30.0)
    config = SimConfig(
        controller=ControllerKind(args.controller),
        thrust_law=ThrustLaw(args.thrust_law) if args.thrust_law else None,
        duration_s=duration, control_rate_hz=args.control_rate,
        physics_rate_hz=args.physics_rate, reference_rate_hz=args.reference_rate,
        reference_noise_m=args.reference_noise_m, reference_jitter=args.reference_jitter,
        motor_lag=args.motor_lag, initial_attitude_error_deg=args.initial_attitude_error_deg,
        initial_position_offset_m=args.initial_position_offset, seed=args.seed,
        log_path=args.log, **realism_options(args))
    result = run_simulation(vehicle, gains, trajectory, config)
    metrics = {"vehicle": vehicle.name, "gains": gains.source, "reference": trajectory.name,
               **({"end_reason": result.metrics.get("failure", end_reason)} if end_reason
                  else {}), **result.metrics}
    metrics.update(prepared.summary())
    if args.log:
        metrics["log"] = str(args.log)
    if args.json:
        print_json(metrics)
    else:
        print_summary(metrics)
    return 1 if metrics["diverged"] else 0


def cmd_gains_check(args) -> int:
    from companion.tools.gains_check import check_gains, format_report, report_json

    h2 = args.h2
    if args.gains == "auto" or args.reference is not None:
        from companion.reference.sources import load_reference
        from companion.tools import preflight
        from companion.vehicle import load_vehicle

        if args.reference is None:
            raise ValueError("--gains auto: name the reference its gains are chosen for "
                             "(--reference)")
        vehicle = load_vehicle(args.vehicle)
        prepared = preflight.choose_gains(vehicle, load_reference(args.reference),
                                          args.gains, rate_hz=250.0)
        gains = prepared.gains
        for line in prepared.gains_lines + prepared.notes:
            print(f"companion gains check: {line}", file=sys.stderr)
        measured = ((prepared.inspection or {}).get("bounds", {}).get("h2") or {}).get("value")
        if measured is not None:  # the gains' h2 (the projection's bound) against the path's
            covers = "covers" if gains.paper.h2_m_s2 >= measured else "does NOT cover"
            print(f"companion gains check: the reference's measured h2 is {measured:.3g} m/s^2: "
                  f"the gains' h2 = {gains.paper.h2_m_s2:g} m/s^2 {covers} it", file=sys.stderr)
    else:
        vehicle, gains = load_common(args.vehicle, args.gains)
    report = check_gains(vehicle, gains.paper, h2_m_s2=h2)
    if args.json:
        print(report_json(report))  # strict JSON: NaN and infinities as null
    else:
        print(format_report(report, vehicle.name, gains.source))
    return 0


def cmd_bench_control(args) -> int:
    from companion.tools.bench import bench_control

    return print_figures(bench_control(args.steps), args.json)


def vehicle_limits(vehicle_name: str) -> dict:
    """Thrust and moment limits of a vehicle for the commands figure (one definition:
    :func:`companion.records.control_log.vehicle_limits`, also what a log's sidecar holds)."""
    from companion.records.control_log import vehicle_limits
    from companion.vehicle import load_vehicle

    return vehicle_limits(load_vehicle(vehicle_name))


def cmd_plot(args) -> int:
    from companion.tools.plotting import plot_flight

    # --vehicle overrides; without it plot_flight reads the log's sidecar (if any)
    limits = vehicle_limits(args.vehicle) if args.vehicle else None
    out = args.out if args.out is not None else args.log.parent / f"{args.log.stem}_plots"
    for path in plot_flight(args.log, out, limits=limits):
        print(path)
    return 0


def cmd_bench_sim(args) -> int:
    from companion.tools.bench_sim import bench_sim

    return print_figures(bench_sim(args.duration, args.rounds), args.json)


def cmd_bench_link(args) -> int:
    from companion.tools.bench_link import bench_link

    return print_figures(bench_link(args.seconds, args.rates), args.json)


def cmd_campaign(args) -> int:
    from companion.campaign.run import CampaignOptions, run_campaign
    from companion.campaign.spec import parse_set_option
    from companion.campaign.summary import format_summary

    overrides = dict(parse_set_option(text) for text in args.overrides)
    options = CampaignOptions(out=args.out, workers=args.workers, scheduler=args.scheduler,
                              fresh=args.fresh, plots=not args.no_plots, worst=args.worst,
                              report=args.report, parquet=False if args.csv else None,
                              overrides=overrides, dry_run=args.dry_run, stream=sys.stderr)
    result = run_campaign(args.file, options)
    if args.dry_run:
        print(result.notes[0])
        return 0
    for note in result.notes:
        print(f"companion campaign: {note}", file=sys.stderr)
    if args.json:
        print_json({**result.summary, "out": str(result.out_dir),
                    "table": str(result.table) if result.table else None,
                    "flown": result.flown, "resumed": result.resumed,
                    "plots": [str(p) for p in result.plots], "report": result.report})
        return 0
    print(format_summary(result.summary))
    print(f"table: {result.table}; summary: {result.out_dir / 'summary.json'}; "
          f"{len(result.plots)} figure(s) and logs in {result.out_dir}")
    if result.report:
        print(f"wrote the tables {', '.join(result.report)} into {args.report}")
    return 0


def cmd_bench_campaign(args) -> int:
    from companion.campaign.bench import bench_campaign

    return print_figures(bench_campaign(args.draws, args.duration, args.repeat), args.json)
