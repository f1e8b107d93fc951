"""``sitl-vehicle``: the built-in SITL vehicle on the command line (parsing and printing only)."""

from __future__ import annotations

import argparse
import logging
import signal
import sys

from companion.config.arguments import StrictParser
from companion.config.files import ConfigError


def build_parser() -> argparse.ArgumentParser:
    from companion.config.arguments import add_realism_arguments
    from sitl_model.links import DEFAULT_LINKS

    parser = StrictParser(
        prog="sitl-vehicle",
        description="A simulated multirotor that speaks MAVLink 2 like a PX4 or ArduPilot "
                    "autopilot: it starts on the ground, disarmed, in Hold (PX4) or LOITER "
                    "(ArduPilot), and needs no RC. 'sitl-vehicle bench [--json]' runs the "
                    "benchmarks instead.")
    parser.add_argument("--vehicle", default="f450",
                        help="built-in vehicle name or vehicle YAML file (default f450)")
    parser.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                        help="which autopilot to emulate (default px4)")
    parser.add_argument("--autopilot-version", default=None, metavar="X.Y.Z",
                        help="the release whose behaviour is emulated, reported in "
                             "AUTOPILOT_VERSION (default: px4 1.13.3, ardupilot 4.5.7; "
                             "px4 1.13 to 1.16, ardupilot 4.3 to 4.6; docs/conformance.md)")
    parser.add_argument("--rate-bandwidth-scale", type=float, default=1.0, metavar="K",
                        help="scale the emulated rate loop's gains by K (0.5 halves its "
                             "bandwidth: a slower inner loop than the autopilot's defaults)")
    parser.add_argument("--check-setpoint-stamps", action="store_true",
                        help="refuse setpoints stamped out of order or over 1 s ahead of the "
                             "vehicle clock (stricter than PX4 and ArduPilot, which ignore the "
                             "stamps)")
    parser.add_argument("--actuator-delay-ms", type=float, default=0.0, metavar="MS",
                        help="motor commands reach the motors this late (ESC and bus delay)")
    parser.add_argument("--listen", action="append", metavar="URL", default=None,
                        help="a link, repeatable: udpout:HOST:PORT (send to a listener, as PX4 "
                             "SITL does), udpin:HOST:PORT, tcpin:HOST:PORT, or a serial device "
                             f"path (default: {' and '.join(DEFAULT_LINKS)})")
    parser.add_argument("--baud", type=int, default=921600, help="serial baud rate")
    parser.add_argument("--clock", choices=("lockstep", "realtime"), default="realtime",
                        help="lockstep: physics waits for each setpoint (fast, reproducible); "
                             "realtime: wall-clock paced (default)")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="realtime only: run N times faster than real time")
    parser.add_argument("--loop-rate", type=float, default=500.0, metavar="HZ",
                        help="autopilot loop and fastest telemetry rate (default 500)")
    parser.add_argument("--physics-rate", type=float, default=1000.0, metavar="HZ",
                        help="physics integration rate (default 1000)")
    parser.add_argument("--lockstep-timeout-ms", type=float, default=100.0,
                        help="lockstep: wall time to wait for a setpoint before holding the "
                             "last one (default 100)")
    add_realism_arguments(parser)  # shared with companion sim (companion/config/arguments.py)
    parser.add_argument("--no-motor-lag", action="store_true", help="motors respond at once")
    parser.add_argument("--seed", type=int, default=0, metavar="N",
                        help="seed of the sensor noise and the gusts (default 0)")
    parser.add_argument("--system-id", type=int, default=1, metavar="N",
                        help="MAVLink system id (default 1; give each vehicle its own)")
    parser.add_argument("--params", default=None, metavar="FILE",
                        help="YAML file of autopilot parameters (NAME: value)")
    parser.add_argument("--signing-key", default=None, metavar="FILE",
                        help="sign every frame and refuse unsigned or badly signed ones "
                             "(key file: companion signing keygen FILE)")
    parser.add_argument("--ulog", default=None, metavar="FILE",
                        help="record the flight as a ULog (vehicle_local_position and "
                             "vehicle_attitude at 50 Hz), written when the vehicle stops")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="stop after S seconds of simulated time (default: run until "
                             "Ctrl-C or SIGTERM)")
    parser.add_argument("-v", "--verbose", action="store_true", help="log status text")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["bench"]:
        return _bench_main(argv[1:])
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="sitl-vehicle: %(message)s")
    try:
        vehicle_sim = _build(args)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"sitl-vehicle: error: {exc}", file=sys.stderr)
        return 2

    def stop(signum, frame):
        vehicle_sim.stop()

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    ap = vehicle_sim.autopilot
    print(f"sitl-vehicle: {vehicle_sim.vehicle.name} as {ap.profile.value} "
          f"{'.'.join(map(str, ap.version))}, {args.clock} clock, links: "
          f"{', '.join(link.url for link in vehicle_sim.links.links)}", flush=True)
    try:
        vehicle_sim.run(args.duration if args.duration is not None else float("inf"))
    finally:
        vehicle_sim.links.close()
        written = vehicle_sim.write_ulog()
    print(f"sitl-vehicle: stopped at t = {vehicle_sim.t_s:.3f} s"
          + (f", flight recorded in {written}" if written else ""), flush=True)
    return 0


def _bench_main(argv: list[str]) -> int:
    import json

    from sitl_model.bench import __doc__ as bench_doc
    from sitl_model.bench import bench

    parser = StrictParser(prog="sitl-vehicle bench",
                                     description=bench_doc.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--duration", type=float, default=30.0, help="lockstep flight (s)")
    args = parser.parse_args(argv)
    figures = bench(args.duration)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:<34} {value:.4g}")
    return 0


def _build(args):
    from companion.config.arguments import realism_options
    from companion.link.autopilot_modes import AutopilotKind
    from companion.vehicle import load_vehicle
    from sitl_model.links import DEFAULT_LINKS, LinkSet
    from sitl_model.realism_options import build_realism
    from sitl_model.sitl import Clock, SitlConfig, SitlVehicle
    from sitl_model.versions import parse_version

    version = parse_version(AutopilotKind(args.autopilot), args.autopilot_version)
    if not 0.0 <= args.actuator_delay_ms <= 100.0:
        raise ValueError(f"--actuator-delay-ms must be in [0, 100], got {args.actuator_delay_ms}")
    if not 0.05 <= args.rate_bandwidth_scale <= 4.0:
        raise ValueError("--rate-bandwidth-scale must be in [0.05, 4], got "
                         f"{args.rate_bandwidth_scale}")
    for name, value in (("--speed", args.speed), ("--loop-rate", args.loop_rate),
                        ("--physics-rate", args.physics_rate)):
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")
    vehicle = load_vehicle(args.vehicle)
    if args.no_motor_lag and args.motor_lag_ms is not None:
        raise ValueError(f"--no-motor-lag and --motor-lag-ms {args.motor_lag_ms:g} contradict "
                         "each other: give one (--motor-lag-ms 0 also means no lag)")
    realism = build_realism(vehicle, seed=args.seed, **realism_options(args))
    config = SitlConfig(profile=AutopilotKind(args.autopilot), clock=Clock(args.clock),
                        speed=args.speed,
                        loop_rate_hz=args.loop_rate, physics_rate_hz=args.physics_rate,
                        lockstep_timeout_s=args.lockstep_timeout_ms / 1000.0,
                        sensor_model=realism.sensor, wind=realism.wind,
                        motor_lag=not args.no_motor_lag,
                        latency_s=realism.latency_s, system_id=args.system_id,
                        ulog_path=args.ulog, autopilot_version=version,
                        rate_bandwidth_scale=args.rate_bandwidth_scale,
                        actuator_delay_s=args.actuator_delay_ms / 1000.0,
                        check_setpoint_stamps=args.check_setpoint_stamps)
    if not 1 <= args.system_id <= 254:
        raise ValueError(f"--system-id must be in 1..254, got {args.system_id}")
    key = None
    if args.signing_key:
        from companion.link.signing import load_key

        key = load_key(args.signing_key)
    links = LinkSet(args.listen or DEFAULT_LINKS, args.baud, args.system_id, key)
    sim = SitlVehicle(vehicle, links, config, realism.true_vehicle)
    if args.params:
        sim.autopilot.params.load_file(args.params)
    return sim


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
