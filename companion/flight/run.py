"""``companion run``: build a flight from the command line's choices, fly it, keep the records,
and summarise it with the metric names of ``companion sim`` (:mod:`companion.records.tracking`)."""

from __future__ import annotations

import logging
import math
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from companion.control.controller import Controller, build_controller
from companion.flight import End, Flight, FlightOptions
from companion.link.connection import CompanionLink
from companion.records.control_log import ControlLogWriter
from companion.records.files import open_flight_logs
from companion.records.tlog import TlogWriter
from companion.records.tracking import TrackingMetrics
from companion.reference.sources import flight_reference
from companion.vehicle.allocation import ActuatorAllocation

log = logging.getLogger(__name__)


@dataclass
class RunResult:
    summary: dict
    tlog_path: Path
    control_log_path: Path


class _FlightRecord:
    """Per control step: the tracking metrics and the control log row."""

    def __init__(self, log_writer: ControlLogWriter, metrics: TrackingMetrics,
                 takeoff_s: float, controller: Controller):
        self.log = log_writer
        self.metrics = metrics
        self.controller = controller
        self.takeoff_s = takeoff_s
        self.thrust_scale = None  # the flight's (hover_thrust_est column)

    def __call__(self, state, sample, cmd, truth, t_ref) -> None:
        e, a = self.metrics.add(t_ref - self.takeoff_s, state, cmd, truth)
        hover = self.thrust_scale.value if self.thrust_scale is not None else math.nan
        self.log.write(state, sample, cmd, self.controller.diagnostics, truth, e, a,
                       hover_thrust_est=hover)


def run_flight(url: str, baud: int, vehicle, gains, trajectory, options: FlightOptions,
               log_dir: Path, controller_name: str = "paper",
               on_status=None, signing_key: bytes | None = None, signing_timestamps=None,
               require_signing: bool = False, log_max_bytes: int | None = None) -> RunResult:
    controller = build_controller(controller_name, vehicle.mass_kg, vehicle.inertia_kg_m2,
                                  gains, 1.0 / options.rate_hz,
                                  exact_derivatives=trajectory.derivatives,
                                  max_thrust_N=vehicle.max_total_thrust_N)
    # unique names, created exclusively (a planted symlink is never followed); a log that
    # fails or reaches its cap stops logging, never the flight
    logs = open_flight_logs(log_dir)
    tlog_path, control_path = logs.tlog, logs.control_log
    log_errors: list[str] = []
    flight_holder: list[Flight] = []

    def log_failed(text: str) -> None:  # in the summary's log_errors and its events
        log_errors.append(text)
        if flight_holder:
            flight_holder[0]._say(f"warning: {text}; the flight goes on")
    link = CompanionLink(url, baud, options.target_system, None, signing_key,
                         require_signing, signing_timestamps)
    try:
        link.tlog = TlogWriter(tlog_path, max_bytes=log_max_bytes, on_error=log_failed)
        writer = ControlLogWriter(control_path, vehicle=vehicle, max_bytes=log_max_bytes,
                                  on_error=log_failed)
    except BaseException:
        link.close()
        raise
    # O(1) metrics: memory stays flat over a long flight
    metrics = TrackingMetrics(ActuatorAllocation(vehicle), 1.0 / options.rate_hz,
                              keep_series=False)
    record = _FlightRecord(writer, metrics, options.takeoff_s, controller)

    def reference_factory(pos, yaw):
        return flight_reference(trajectory, pos, yaw, options.takeoff_s,
                                options.takeoff_altitude_m, options.anchor_to_vehicle,
                                options.match_heading)

    flight = Flight(link, vehicle, controller, reference_factory, options, record, on_status)
    record.thrust_scale = flight.thrust_scale
    flight_holder.append(flight)
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def interrupt(signum, frame):  # every exit hands back: the flight sees it in its loop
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
    # skipped_samples: attitude samples that arrived in one read together with a newer one;
    # control answers only the newest (the older ones still update the state), so a busy
    # computer or a bursty link shows here first
    figures = metrics.summary()
    summary = {"autopilot": flight.ap.kind, "autopilot_version": ".".join(
        map(str, flight.ap.version)), "output": flight.output, "end": flight.end,
        "end_reason": reason, "exit_status": flight.end.exit_status,
        "final_mode": flight.final_mode, "taken_over_to": flight.taken_over_mode,
        **controller.description, **figures, **controller.guard_counts,
        **controller.estimates,
        "wall_time_s": time.perf_counter() - wall0,
        "diverged": flight.end is End.WATCHDOG or figures["left_error_bound"],
        "skipped_samples": flight.skipped_samples,
        "lowest_loop_rate_hz": flight.monitor.lowest_rate_hz,
        "state_samples_refused": dict(flight.tracker.counters.rejected),
        "foreign_frames": flight.link.foreign_claims,
        **(flight.round_trip_stats or flight.round_trip.stats_ms()),
        **flight.thrust_scale.summary(),
        "tlog": str(tlog_path), "control_log": str(control_path), "log_errors": log_errors,
        "events": flight.events}
    return RunResult(summary, tlog_path, control_path)


__all__ = ["RunResult", "run_flight"]
