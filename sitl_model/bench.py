"""``sitl-vehicle bench``: the lockstep cycle against a raw UDP round trip, realtime tick jitter.

A benchmark, not a test: it prints figures. The lockstep figure flies a 30 s hover-and-circle
with the SITL in a child process over UDP loopback at 250 Hz, answered by
``LockstepClient`` (the SITL's own controllers): one lockstep cycle is one vehicle tick, an
ATTITUDE_QUATERNION out and a setpoint back. The raw figure measures the same thing with
nothing in it: two processes ping-ponging one small datagram each way on loopback, each side
waiting in ``select`` on a non-blocking socket as the SITL and pymavlink do, timed the same
way (wall time over the cycles, divided by their number). It is measured before and after
the flight (the machine's state changes the wake-up cost of a process, which dominates it),
and the ratio is the cycle over the mean of the two. The cycle is also split into the
client's own work (from the decoded attitude sample to the call that sends its answer) and
the rest (the vehicle's tick, encoding, decoding and both crossings of the link). The jitter
figure runs the vehicle in real time for a few seconds and measures when each tick started
against when it was due.
"""

from __future__ import annotations

import select
import socket
import statistics
import subprocess
import sys
import time

# datagram sizes of the lockstep pair: ATTITUDE_QUATERNION (MAVLink 2, zero-trimmed payload)
# out, SET_ACTUATOR_CONTROL_TARGET back
_PING_BYTES, _PONG_BYTES = 44, 50
_STOP = b"stop"


def _echo(port: int) -> None:
    """The raw round trip's far end: answer every datagram with one of _PONG_BYTES, until
    _STOP (``python -m sitl_model.bench --echo PORT``)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setblocking(False)
        s.connect(("127.0.0.1", port))
        s.send(b"ready")
        reply = bytes(_PONG_BYTES)
        while True:
            if not select.select([s], [], [], 10.0)[0]:
                return  # the measuring process is gone
            try:
                data = s.recv(2048)
            except BlockingIOError:
                continue
            if data == _STOP:
                return
            s.send(reply)


def udp_round_trip(cycles: int = 3000, warmup: int = 300) -> float:
    """Wall time (us) of one raw UDP round trip between two processes on loopback: the mean
    over ``cycles`` ping-pongs after ``warmup`` (module docstring)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        child = subprocess.Popen([sys.executable, "-m", "sitl_model.bench", "--echo",
                                  str(s.getsockname()[1])])
        try:
            s.settimeout(10.0)
            _, peer = s.recvfrom(2048)  # "ready"
            s.connect(peer)
            s.setblocking(False)
            ping = bytes(_PING_BYTES)
            wall0 = 0.0
            for i in range(warmup + cycles):
                if i == warmup:
                    wall0 = time.perf_counter()
                s.send(ping)
                while True:
                    ready, _, _ = select.select([s], [], [], 5.0)
                    if not ready:
                        raise TimeoutError("the UDP echo process stopped answering")
                    try:
                        s.recv(2048)
                        break
                    except BlockingIOError:
                        continue
            wall = time.perf_counter() - wall0
            s.send(_STOP)
        finally:
            try:
                child.wait(5)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait(5)
    return wall / cycles * 1e6


def lockstep_factor(duration_s: float = 30.0, rate_hz: float = 250.0) -> dict:
    from companion.vehicle import load_vehicle
    from sitl_model.links import LinkSet  # noqa: F401  (fail early if pymavlink is missing)
    from sitl_model.lockstep_client import FlightPlan, LockstepClient

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    vehicle = load_vehicle("f450")
    client = LockstepClient(f"udpin:127.0.0.1:{port}", vehicle, rate_hz)
    child = subprocess.Popen(
        [sys.executable, "-m", "sitl_model.cli", "--clock", "lockstep", "--loop-rate",
         str(rate_hz), "--listen", f"udpout:127.0.0.1:{port}", "--lockstep-timeout-ms", "1000"],
        stdout=subprocess.DEVNULL)
    try:
        hover = min(8.0, duration_s / 3.0)
        record = client.fly(FlightPlan(hover_s=hover, circle_s=duration_s - hover))
    finally:
        child.terminate()
        child.wait(10)
        client.close()
    cycle_us = record.wall_s / record.answers * 1e6
    client_us = statistics.fmean(record.answer_s) * 1e6
    return {"lockstep_realtime_factor": record.sim_s / record.wall_s,
            "lockstep_sim_s": record.sim_s, "lockstep_wall_s": record.wall_s,
            "lockstep_rate_hz": rate_hz,
            "lockstep_cycle_us": cycle_us,
            "lockstep_client_us": client_us,  # the client's own work per cycle
            "lockstep_vehicle_and_link_us": cycle_us - client_us}


def lockstep_against_udp(duration_s: float = 30.0, rate_hz: float = 250.0,
                         udp_cycles: int = 3000) -> dict:
    """The lockstep figures with the raw UDP round trip measured just before and after, and
    the cycle's ratio to their mean."""
    before = udp_round_trip(udp_cycles)
    figures = lockstep_factor(duration_s, rate_hz)
    after = udp_round_trip(udp_cycles)
    raw = 0.5 * (before + after)
    return {**figures, "udp_round_trip_us": raw, "udp_round_trip_us_before": before,
            "udp_round_trip_us_after": after,
            "lockstep_cycle_over_udp_round_trip": figures["lockstep_cycle_us"] / raw}


def realtime_jitter(seconds: float = 3.0, loop_rate_hz: float = 500.0) -> dict:
    """Wall-clock interval between tick starts in realtime mode, against the nominal period."""
    from companion.vehicle import load_vehicle
    from sitl_model.links import LinkSet
    from sitl_model.sitl import Clock, SitlConfig, SitlVehicle

    sim = SitlVehicle(load_vehicle("f450"), LinkSet([]),
                      SitlConfig(clock=Clock.REALTIME, loop_rate_hz=loop_rate_hz))
    starts = []
    original_step = sim.step

    def timed_step():
        starts.append(time.perf_counter())
        original_step()

    sim.step = timed_step
    sim.run(seconds)
    period = sim.tick_s
    intervals = (b - a for a, b in zip(starts[:-1], starts[1:], strict=True))
    errors_us = sorted(abs(dt - period) * 1e6 for dt in intervals)
    return {"realtime_loop_rate_hz": loop_rate_hz,
            "realtime_tick_jitter_us_median": statistics.median(errors_us),
            "realtime_tick_jitter_us_p99": errors_us[int(0.99 * len(errors_us))],
            "realtime_tick_jitter_us_max": errors_us[-1],
            "realtime_pace_error": (starts[-1] - starts[0]) / ((len(starts) - 1) * period) - 1}


def bench(duration_s: float = 30.0) -> dict:
    """Every figure of ``sitl-vehicle bench``."""
    return {**lockstep_against_udp(duration_s), **realtime_jitter()}


if __name__ == "__main__":  # the raw round trip's echo process
    if sys.argv[1:2] != ["--echo"] or len(sys.argv) != 3:
        sys.exit("usage: python -m sitl_model.bench --echo PORT")
    _echo(int(sys.argv[2]))
