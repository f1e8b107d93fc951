"""The control loop's two steps (:class:`companion.flight.sequence.Flight`): the tracking step
while in control, and the holding step while the hand-back's mode command is retried."""

from __future__ import annotations

import math

from companion.control.types import ReferenceSample
from companion.flight.types import End
from companion.flight.watchdogs import check_command, check_state, check_tracking


def hold_step(flight) -> None:
    """While the hand-back mode is asked for (a lossy link may take several tries), the
    controller keeps flying, holding the last reference point: the autopilot never flies
    a stale setpoint open loop meanwhile (on actuator output a 0.2 s burst that ended
    control flipped the vehicle before its Land arrived). Waits out stale samples; stops
    for a state the controller cannot hold (tilt, box, non-finite) or when the pilot
    takes over."""
    state = flight.tracker.state()
    why = check_state(flight.options.limits, state, flight.tracker.pos_t_s,
                      max(state.t_s, flight.tracker.pos_t_s), None)
    if why:
        if why.startswith(("stale", "state gap")):
            return  # wait for a fresh sample (a burst on the link), then hold again
        flight.hold_point = None  # beyond what the controller can hold: stop
        return
    pos, yaw = flight.hold_point
    try:
        cmd = flight.controller.step(state, ReferenceSample(state.t_s, pos, yaw, False))
    except ValueError:
        flight.hold_point = None
        return
    if check_command(cmd):
        flight.hold_point = None
        return
    flight.setpoints.command(flight.output, state.t_s, cmd)


def control_step(flight) -> None:
    """One control step at the newest attitude sample: the watchdogs, the reference's end,
    the controller, the setpoint, the tracking error and the records."""
    state = flight.tracker.state()
    t_ref = state.t_s - flight.t_control_start
    why = check_state(flight.options.limits, state, flight.tracker.pos_t_s,
                      max(state.t_s, flight.tracker.pos_t_s), flight._previous_step_t)
    flight._previous_step_t = state.t_s
    if why:
        flight._stop(End.WATCHDOG, f"watchdog: {why}")
        return
    if t_ref > flight.plan.takeoff_s + flight.options.duration_s:
        flight._stop(End.COMPLETED, "reference ended")
        return
    ended = getattr(flight.plan.trajectory, "ended", None)
    if ended is not None and ended(t_ref - flight.plan.takeoff_s):
        flight._stop(End.COMPLETED, f"reference ended ({flight.plan.trajectory.end_reason})")
        return
    sample = flight.reference.sample(t_ref)
    # the reference runs on plan time; the controller's clock is the vehicle's
    sample = ReferenceSample(sample.t_s + flight.t_control_start, sample.pos_ned_m,
                             sample.yaw_rad, sample.is_new)
    airborne = flight.thrust_scale.in_flight(flight, state)  # the thrust model holds
    flight.controller.set_airborne(airborne)
    try:
        cmd = flight.controller.step(state, sample)
    except ValueError as exc:
        flight._stop(End.WATCHDOG, f"controller refused the step: {exc}")
        return
    why = check_command(cmd)
    if why:
        flight._stop(End.WATCHDOG, f"watchdog: {why}")
        return
    flight.setpoints.command(flight.output, state.t_s, cmd)
    flight.thrust_scale.step(flight, state, airborne)
    flight._last_sample = sample
    flight.steps += 1
    flight.monitor.check_load(flight, state.t_s)
    truth = flight.plan.derivatives(t_ref)
    x, tp = state.pos_ned_m, truth.pos_ned_m
    flight.last_error_m = math.sqrt((x[0] - tp[0]) ** 2 + (x[1] - tp[1]) ** 2
                                  + (x[2] - tp[2]) ** 2)
    if flight._start_error_m is None:
        flight._start_error_m = flight.last_error_m
    why = check_tracking(flight.options.limits, flight.last_error_m, flight._start_error_m)
    if why:
        flight._stop(End.WATCHDOG, f"watchdog: {why}")
    if flight.on_step is not None:
        try:
            flight.on_step(state, sample, cmd, truth, t_ref)
        except Exception as exc:  # a record must never take the flight down
            flight.on_step = None
            flight._say(f"the flight's records failed ({exc}); the flight goes on "
                      "without them")
