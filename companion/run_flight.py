"""``companion run`` and ``companion demo``: build a flight from the command line's choices,
fly it, keep the records, and summarise it with the metric names of ``companion sim``."""

from __future__ import annotations

import logging
import math
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .control import so3
from .control_log import ControlLogWriter
from .flight import Flight, FlightOptions, FlightRefused
from .mavlink_link import CompanionLink
from .processes import stop_process
from .reference import SampledReference
from .reference.flight_plan import TakeoffThenTrajectory
from .reference.live_target import LiveTarget
from .reference.replay import ReplayTrajectory
from .reference.sources import LivePlanSource, PlanSource
from .sim import SETTLE_TIME_S, build_controller

log = logging.getLogger(__name__)


@dataclass
class RunResult:
    summary: dict
    tlog_path: Path
    control_log_path: Path


class _Metrics:
    def __init__(self, log_writer: ControlLogWriter, takeoff_s: float, controller):
        self.log = log_writer
        self.controller = controller
        self.takeoff_s = takeoff_s
        self.t, self.err, self.att, self.thrust = [], [], [], []
        self.max_ortho = 0.0

    def __call__(self, state, sample, cmd, truth, t_ref) -> None:
        tp, x = truth.pos_ned_m, state.pos_ned_m
        e = math.sqrt(sum((a - b) ** 2 for a, b in zip(x, tp, strict=True)))
        a = math.degrees(so3.rotation_angle(state.R_body_to_ned, cmd.R_d))
        self.t.append(t_ref - self.takeoff_s)
        self.err.append(e)
        self.att.append(a)
        self.thrust.append(cmd.thrust_N)
        if len(self.t) % 25 == 1:
            self.max_ortho = max(self.max_ortho, so3.orthonormality_error(cmd.R_d))
        self.log.write(state, sample, cmd, self.controller.diagnostics, truth, e, a)

    def summary(self, controller) -> dict:
        t, err = np.array(self.t), np.array(self.err)
        att, thrust = np.array(self.att), np.array(self.thrust)
        tracking = t >= 0.0
        late = t >= SETTLE_TIME_S

        def rms(v):
            return float(np.sqrt(np.mean(v**2))) if v.size else math.nan

        return {
            **getattr(controller, "description", {"controller": controller.name}),
            "rms_position_error_m": rms(err[late]),
            "max_position_error_m": float(err[late].max()) if late.any() else math.nan,
            "rms_position_error_all_m": rms(err[tracking]),
            "rms_attitude_error_deg": rms(att[tracking]),
            "min_thrust_cmd_N": float(thrust.min()) if thrust.size else math.nan,
            "max_thrust_cmd_N": float(thrust.max()) if thrust.size else math.nan,
            "max_rd_orthonormality_error": self.max_ortho,
            "control_steps": int(t.size),
            "sim_time_s": float(t[-1] - t[0]) if t.size else 0.0,
        }


def run_flight(url: str, baud: int, vehicle, gains, trajectory, options: FlightOptions,
               log_dir: Path, controller_name: str = "paper",
               on_status=None, signing_key: bytes | None = None, signing_timestamps=None,
               require_signing: bool = False) -> RunResult:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    log_dir.mkdir(parents=True, exist_ok=True)
    tlog_path = log_dir / f"flight-{stamp}.tlog"
    control_path = log_dir / f"flight-{stamp}-control.csv"
    controller = build_controller(controller_name, vehicle, gains, trajectory, None,
                                  1.0 / options.rate_hz)
    link = CompanionLink(url, baud, options.target_system, tlog_path, signing_key,
                         require_signing, signing_timestamps)
    writer = ControlLogWriter(control_path)
    metrics = _Metrics(writer, options.takeoff_s, controller)

    def reference_factory(pos, yaw):
        if isinstance(trajectory, LiveTarget):
            plan = TakeoffThenTrajectory(trajectory, pos, yaw, options.takeoff_s,
                                         options.takeoff_altitude_m,
                                         anchor=options.anchor_to_vehicle)
            return plan, LivePlanSource(plan, trajectory)
        if isinstance(trajectory, ReplayTrajectory):
            replay = trajectory.with_options(heading_rad=yaw) if options.match_heading \
                else trajectory
            plan = TakeoffThenTrajectory(replay, pos, yaw, options.takeoff_s,
                                         options.takeoff_altitude_m,
                                         anchor=options.anchor_to_vehicle)
            return plan, PlanSource(plan, replay)
        plan = TakeoffThenTrajectory(trajectory, pos, yaw, options.takeoff_s,
                                     options.takeoff_altitude_m)
        return plan, SampledReference(plan, None, start_time_s=0.0)

    flight = Flight(link, vehicle, controller, reference_factory, options, metrics, on_status)
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def interrupt(signum, frame):
        flight.interrupted = True

    for sig in previous:
        signal.signal(sig, interrupt)
    wall0 = time.perf_counter()
    try:
        reason = flight.run()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        writer.close()
        link.close()
    summary = {"autopilot": flight.ap.kind, "autopilot_version": ".".join(
        map(str, flight.ap.version)), "output": flight.output, "end_reason": reason,
        **metrics.summary(controller), "wall_time_s": time.perf_counter() - wall0,
        "diverged": reason.startswith("watchdog"), "skipped_samples": flight.skipped_samples,
        **(flight.round_trip_stats or flight.round_trip.stats_ms()),
        "tlog": str(tlog_path),
        "control_log": str(control_path), "events": flight.events}
    return RunResult(summary, tlog_path, control_path)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_demo(vehicle, gains, trajectory, log_dir: Path, autopilot: str = "px4",
             duration_s: float = 16.0, output: str = "auto",
             sitl_ulog: Path | None = None, signing_key_file: Path | None = None,
             on_status=None) -> RunResult:
    """Fly the trajectory on a built-in SITL started in a child process (lockstep);
    ``sitl_ulog``: the SITL also records the flight as a ULog there."""
    port = free_udp_port()
    extra = ["--ulog", str(sitl_ulog)] if sitl_ulog else []
    key = timestamps = None
    if signing_key_file is not None:
        from .signing import TimestampStore, load_key

        key = load_key(signing_key_file)
        timestamps = TimestampStore.beside(signing_key_file)
        timestamps.load()
        extra += ["--signing-key", str(signing_key_file)]
    child = subprocess.Popen(
        [sys.executable, "-m", "sitl_model.cli", "--autopilot", autopilot, "--clock",
         "lockstep", "--loop-rate", "250", "--listen", f"udpout:127.0.0.1:{port}",
         "--vehicle", vehicle.source, *extra],
        stdout=subprocess.DEVNULL)  # its stderr is the user's: errors stay visible
    try:
        if autopilot == "ardupilot":
            _set_ardupilot_thrust_mode(port, key)
        options = FlightOptions(output=output, duration_s=duration_s, arm=True,
                                land_at_end=True)
        return run_flight(f"udpin:127.0.0.1:{port}", 921600, vehicle, gains, trajectory,
                          options, log_dir, signing_key=key, signing_timestamps=timestamps,
                          require_signing=key is not None, on_status=on_status)
    finally:
        stop_process(child)


def _set_ardupilot_thrust_mode(port: int, key: bytes | None = None) -> None:
    """The demo's ArduPilot needs GUID_OPTIONS bit 3, as a real one would be configured."""
    link = CompanionLink(f"udpin:127.0.0.1:{port}", signing_key=key)
    try:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            msgs = link.receive(0.2)
            if any(m.get_type() == "HEARTBEAT" for m in msgs):
                link.send(link.mav.param_set_encode(1, 1, b"GUID_OPTIONS", 8.0,
                                                    6))  # MAV_PARAM_TYPE_INT32
                return
        raise FlightRefused("the demo SITL did not start within 10 s")
    finally:
        link.close()


__all__ = ["RunResult", "run_demo", "run_flight"]
