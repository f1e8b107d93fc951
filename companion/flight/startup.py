"""The steps of a flight before control (:class:`companion.flight.sequence.Flight`): connect and
lock onto the autopilot, choose the output, ask for the streams, then stream holding
setpoints, arm if asked and switch to OFFBOARD / GUIDED. Each refusal says what to check."""

from __future__ import annotations

import time

from companion.control import so3
from companion.flight.diagnose import no_heartbeat, serial_too_slow
from companion.flight.types import FlightRefused, Phase
from companion.link import autopilot_modes as modes
from companion.link.mavlink2 import mav
from companion.link.quality import check_round_trip

HEARTBEAT_TIMEOUT_S = 10.0
SAFE_STREAM_S = 1.2  # setpoints streamed before asking for OFFBOARD (vehicle time)
COMMAND_TRIES = 5
# arming and the mode switch are confirmed by heartbeat, which comes at 1 Hz: at 40 % loss
# two in a row go missing often
ARM_CONFIRM_S = 5.0
SAID_WAIT_S = 0.5  # a refusal waits this long for the autopilot's STATUSTEXT reason


def connect(flight) -> None:
    o = flight.options
    if not flight._pump(HEARTBEAT_TIMEOUT_S, lambda: flight.link.autopilot is not None):
        raise FlightRefused(no_heartbeat(flight.link, o.target_system, HEARTBEAT_TIMEOUT_S))
    for _ in range(COMMAND_TRIES):  # the message itself can be lost after its ack
        flight._command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        if flight._pump(1.0, lambda: flight.ap.version != (0, 0, 0)):
            break
    else:
        raise FlightRefused(f"no AUTOPILOT_VERSION after {COMMAND_TRIES} requests: the "
                            "output cannot be chosen without the autopilot's version; "
                            "check the link's loss")
    flight._say(f"autopilot: {flight.ap.kind} {'.'.join(map(str, flight.ap.version))}")
    choose_output(flight)
    why = serial_too_slow(flight.link, o.rate_hz)
    if why:
        raise FlightRefused(why)
    interval = 1e6 / o.rate_hz
    for msg_id, us in ((mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, interval),
                       (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, interval),
                       (mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 200000)):
        if flight._command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, us) != 0:
            raise FlightRefused(f"the autopilot refused message {msg_id} at "
                                f"{1e6 / us:g} Hz: check its MAVLink stream settings")
    if not flight._pump(3.0, lambda: flight.tracker.has_state):
        counters = flight.tracker.counters
        detail = f"; refused samples: {counters.summary()}" if counters.rejected else ""
        raise FlightRefused("no valid attitude and position from the autopilot within 3 s:"
                            f" check its estimator (local position) and the streams{detail}")


def choose_output(flight) -> None:
    """The output (companion/flight/output_choice.py), then the parameters it depends on
    (companion/flight/autopilot_setup.py), and the stream checks that follow it."""
    from companion.flight.autopilot_setup import check_parameters
    from companion.flight.output_choice import choose_output as choose
    from companion.flight.stream_health import limits_for

    ap = flight.ap
    flight.output, why = choose(ap.kind, ap.version, flight.output)
    flight._say(why)
    check_parameters(flight, flight.options.configure_autopilot)
    flight.thrust_scale.prepare(flight)  # the hover thrust's start value (its parameter)
    limits = limits_for(flight.output, flight.options.rate_hz)
    flight.attitude_health.limits = flight.position_health.limits = limits


def take_control(flight) -> None:
    o = flight.options
    flight.phase = Phase.STREAM
    t0 = flight.tracker.att_t_s
    now = time.monotonic()
    flight.attitude_health.restart(now)
    flight.position_health.restart(now)
    flight._pump(10.0, lambda: flight.tracker.att_t_s - t0 >= SAFE_STREAM_S)
    flight._pump(2.0, lambda: len(flight.round_trip.history_s) >= 10)  # enough to judge by
    why = check_round_trip(flight.round_trip, flight.output,
                           o.limits.max_round_trip_s(flight.output), before_control=True)
    if why:
        raise FlightRefused(why)
    for health in (flight.attitude_health, flight.position_health):
        why = health.check(time.monotonic())
        if why:
            raise FlightRefused(f"the state stream is not good enough for {flight.output} "
                                f"output: {why}: check the link's loss and load")
    flight._say(f"link: {flight.round_trip.summary()}")
    if not flight.ap.armed:
        if not o.arm:
            raise FlightRefused("the vehicle is disarmed: pass --arm to let the companion "
                                "arm it, or arm it from the ground station first")
        flight.phase = Phase.ARM
        flight.arm_sent = True  # from here on every exit on the ground disarms
        flight.autopilot_warnings.clear()
        result = flight._command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if result != mav.MAV_RESULT_ACCEPTED:
            raise FlightRefused(f"arming refused (result {result}){_said(flight)}: check the "
                                "autopilot's pre-arm messages (landed, estimator, mode)")
        if not flight._pump(ARM_CONFIRM_S, lambda: flight.ap.armed):
            raise FlightRefused("arming was acknowledged but no heartbeat shows the "
                                f"vehicle armed within {ARM_CONFIRM_S:g} s: check the link's "
                                "loss and the autopilot's messages")
    flight.phase = Phase.MODE
    name = modes.control_mode_name(flight.ap.kind)
    flight.autopilot_warnings.clear()
    result = flight._set_mode(modes.control_mode(flight.ap.kind))
    if result != mav.MAV_RESULT_ACCEPTED or not flight._pump(ARM_CONFIRM_S,
                                                             flight._in_control_mode):
        raise FlightRefused(f"{name} refused (result {result}){_said(flight)}: check that "
                            "setpoints reach the autopilot and its offboard settings (PX4: "
                            "COM_OF_LOSS_T, COM_RC_IN_MODE; ArduPilot: a position estimate for "
                            "GUIDED)")
    if not flight.ap.armed:  # e.g. disarmed by the autopilot while commands were retried
        raise FlightRefused(f"the vehicle is disarmed in {name}: the autopilot disarmed it "
                            "(pre-flight auto-disarm?); check its messages and the link's "
                            "loss, then start again")
    flight.in_control = True
    st = flight.tracker.state()
    yaw = so3.rotation_to_euler(st.R_body_to_ned)[2]
    flight.plan, flight.reference = flight.reference_factory(st.pos_ned_m, yaw)
    flight.t_control_start = st.t_s


def _said(flight) -> str:
    """The autopilot's latest warnings (STATUSTEXT) since the command, for a refusal: its
    reason comes just after the COMMAND_ACK, so wait for it briefly."""
    flight._pump(SAID_WAIT_S, lambda: bool(flight.autopilot_warnings))
    texts = list(flight.autopilot_warnings)
    return f"; the autopilot said: {' / '.join(texts)}" if texts else ""
