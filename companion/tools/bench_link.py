"""``companion bench link``: the companion's loop against the SITL in real time (figures only).

For each control rate it starts ``sitl-vehicle`` (realtime clock, loop at that rate) in a
child process, flies a hover with the paper's controller over UDP loopback, and measures:
the sustained loop rate, overruns (attitude samples that arrived but were not answered
before the next one arrived: the companion's ``skipped_samples`` during control) and the
cycles short of the wall time (answered cycles fewer than the wall time at the rate asks: the
overruns plus any tick the vehicle never sent), the latency from a state message's arrival
to the command's send (median, p99), and the CPU time per cycle split into decode, control
and encode.
"""

from __future__ import annotations

import statistics
import time

from companion.control.controller import ControllerKind, build_controller
from companion.flight import Flight, FlightOptions
from companion.link.connection import CompanionLink
from companion.reference import load_trajectory
from companion.reference.sources import flight_reference
from companion.tools.processes import free_udp_port, stop_process
from companion.tools.simulator import start_sitl_process


class _TimedLink(CompanionLink):
    """Times decoding (recv_msg calls that return a message) and encoding plus sending."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.decode_s, self.send_s = [], []
        recv_msg = self.conn.recv_msg

        def timed_recv_msg():
            t0 = time.perf_counter()
            msg = recv_msg()
            if msg is not None:
                t1 = time.perf_counter()
                self.decode_s.append(t1 - t0)
                msg._arrival = t1
            return msg

        self.conn.recv_msg = timed_recv_msg

    def send(self, msg):
        t0 = time.perf_counter()
        super().send(msg)
        self.send_s.append(time.perf_counter() - t0)


class _CycleTimes:
    """The flight's timing hook (companion.flight.sequence.FlightTiming): per control step,
    the attitude message's arrival and the step's start and end (perf_counter seconds)."""

    def __init__(self):
        self.cycles: list[tuple[float, float, float]] = []
        self.skipped: list[int] = []  # the flight's skipped_samples after each step
        self.flight = None

    def control_cycle(self, msg, started_s: float, ended_s: float) -> None:
        self.cycles.append((getattr(msg, "_arrival", started_s), started_s, ended_s))
        self.skipped.append(self.flight.skipped_samples if self.flight is not None else 0)


def _measure(rate_hz: float, seconds: float) -> dict:
    from companion.config.gains import load_gains
    from companion.vehicle import load_vehicle

    port = free_udp_port()
    child = start_sitl_process(f"udpout:127.0.0.1:{port}", "--clock", "realtime",
                               "--loop-rate", str(rate_hz))
    vehicle, gains = load_vehicle("f450"), load_gains("default")
    hover = load_trajectory("hover")
    controller = build_controller(ControllerKind.PAPER, vehicle.mass_kg, vehicle.inertia_kg_m2,
                                  gains, 1.0 / rate_hz)
    link = _TimedLink(f"udpin:127.0.0.1:{port}")
    step_times = []
    original_step = controller.step

    def timed_step(state, sample):
        t0 = time.perf_counter()
        cmd = original_step(state, sample)
        step_times.append(time.perf_counter() - t0)
        return cmd

    controller.step = timed_step

    def factory(pos, yaw):
        return flight_reference(hover, pos, yaw, 3.0)

    options = FlightOptions(duration_s=seconds, arm=True, land_at_end=False, rate_hz=rate_hz)
    timing = _CycleTimes()
    flight = Flight(link, vehicle, controller, factory, options, timing=timing)
    timing.flight = flight
    try:
        flight.run()
    finally:
        link.close()
        stop_process(child)
    first = int(rate_hz)  # after the first second of control
    cycles = timing.cycles[first:]
    skipped = timing.skipped[-1] - timing.skipped[first]
    latency = sorted((t1 - arrival) * 1e6 for arrival, _, t1 in cycles)
    total = sorted((t1 - t0) * 1e6 for _, t0, t1 in cycles)
    control = sorted(t * 1e6 for t in step_times[int(rate_hz):])
    wall = cycles[-1][2] - cycles[0][2]
    expected = wall * rate_hz
    key = f"{int(rate_hz)}hz"
    return {
        f"loop_rate_{key}": (len(cycles) - 1) / wall,
        f"overruns_{key}": skipped,
        f"cycles_short_{key}": max(0, round(expected - (len(cycles) - 1))),
        f"latency_us_median_{key}": statistics.median(latency),
        f"latency_us_p99_{key}": latency[int(0.99 * len(latency))],
        f"decode_us_median_{key}": statistics.median(link.decode_s) * 1e6,  # per message
        f"control_us_median_{key}": statistics.median(control),
        f"encode_send_us_median_{key}": statistics.median(link.send_s) * 1e6,
        f"cycle_us_median_{key}": statistics.median(total),
    }


def bench_link(seconds: float = 6.0, rates_hz: tuple[float, ...] = (250.0, 500.0)) -> dict:
    figures: dict[str, float] = {}
    for rate in rates_hz:
        figures.update(_measure(rate, seconds))
    return figures
