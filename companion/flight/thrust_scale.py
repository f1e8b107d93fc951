"""The thrust scale of the attitude and rates outputs in flight: SET_ATTITUDE_TARGET's
normalized thrust from the controller's thrust (N), through the hover-thrust estimate
(:mod:`companion.vehicle.hover_thrust`; docs/design.md, "Hover thrust estimate").

- Start value: the vehicle file's ``u_file = m g / F_max``, replaced by the autopilot's own
  hover parameter when it reports one (PX4 ``MPC_THR_HOVER``, ArduCopter
  ``MOT_THST_HOVER``; one PARAM_REQUEST_READ, :data:`PARAM_TRIES` of
  :data:`PARAM_TIMEOUT_S`). No answer, or a value outside [0.1, 0.9], keeps the file's value
  and says so. A value equal to the autopilot's default, or far from the file's, is named
  in the events: a parameter nobody set is no better than the file.
- ``--hover-thrust-estimate on`` (the default): ``u = f / F_max * u_h / u_file``, with
  ``u_h`` the estimate, from the first control step; the holding setpoints before control
  use the start value. ``off``: the file's map ``u = f / F_max``, as before; the estimate
  still runs and is reported (observed, not applied), to show what it would correct.
- Actuator output is not touched: SET_ACTUATOR_CONTROL_TARGET is mixed per rotor from the
  thrust in N by the vehicle model.
- Learning only in the air: the autopilot says IN_AIR (EXTENDED_SYS_STATE), and a vehicle
  that started on the ground has climbed :data:`MIN_HEIGHT_M` above where control began
  (ground effect and contact bias the model).
- Reaching a bound is warned about once (events, stderr): the vehicle is far from what the
  file and the parameter say.
"""

from __future__ import annotations

import logging
import math

from companion.flight.autopilot_setup import decode_param, read_param
from companion.link.autopilot_modes import AutopilotKind
from companion.link.mavlink2 import mav
from companion.link.output import Output
from companion.vehicle.hover_thrust import HOVER_MAX, HOVER_MIN, HoverThrustEstimator
from companion.vehicle.hover_thrust import HoverThrustSettings as Settings
from companion.vehicle.normalization import actuator_scales, file_hover_thrust

log = logging.getLogger(__name__)

# the autopilots' hover parameter and its default (PX4 mc_pos_control_params, ArduCopter
# AP_MotorsMulticopter AP_MOTORS_THST_HOVER_DEFAULT)
HOVER_PARAMS = {AutopilotKind.PX4: ("MPC_THR_HOVER", 0.5),
                AutopilotKind.ARDUPILOT: ("MOT_THST_HOVER", 0.35)}
PARAM_TRIES, PARAM_TIMEOUT_S = 2, 0.5
MIN_HEIGHT_M = 0.5
FAR_FROM_FILE = 0.25  # a parameter this far (relative) from the file's value is named


def choose_start(kind: AutopilotKind, file_hover: float, vehicle_name: str,
                 value: float | None) -> tuple[float, str, str | None]:
    """``(start value, its source, a note for the events or None)`` from the file's hover
    ``file_hover`` and the autopilot's hover parameter ``value`` (None: not reported)."""
    file_text = f"vehicle file {vehicle_name} (m g / F_max)"
    if kind not in HOVER_PARAMS:
        return file_hover, file_text, None
    name, default = HOVER_PARAMS[kind]
    if value is None:
        return (file_hover, f"{file_text}; {name} not reported",
                f"{kind.value} did not report {name}: the vehicle file's {file_hover:.3f} is "
                "the start value")
    if not (math.isfinite(value) and HOVER_MIN <= value <= HOVER_MAX):
        return (file_hover, f"{file_text}; {name} = {value:g} refused",
                f"{name} = {value:g} is outside [{HOVER_MIN:g}, {HOVER_MAX:g}]: the vehicle "
                f"file's {file_hover:.3f} is the start value")
    notes = []
    if abs(value - default) < 1e-6:
        notes.append(f"{kind.value}'s default: perhaps never set for this vehicle")
    off = value / file_hover - 1.0
    if abs(off) > FAR_FROM_FILE:
        notes.append(f"{100 * off:+.0f} % from the vehicle file's {file_hover:.3f}: check the "
                     "file's mass_kg and max_thrust_N, and the payload")
    note = f"{name} = {value:.3f} ({'; '.join(notes)})" if notes else None
    return float(value), f"{name} ({kind.value})", note


class ThrustScale:
    """The thrust map of one flight and its hover-thrust estimate (module docstring)."""

    def __init__(self, vehicle, enabled: bool = True, settings: Settings | None = None):
        self.vehicle = vehicle
        self.enabled = enabled
        self.settings = settings or Settings(thrust_lag_s=vehicle.motor_time_constant_s)
        scales = actuator_scales(vehicle)
        self.max_collective_thrust_N = scales.max_collective_thrust_N
        self.file_hover = file_hover_thrust(vehicle, scales)
        self.start_hover = self.file_hover
        self.source = f"vehicle file {vehicle.name} (m g / F_max)"
        self.estimator: HoverThrustEstimator | None = None
        self.status = "not used (no control yet)"
        self.correction = 1.0  # u_h / u_file while applied; exactly 1.0 at the file's value
        self.last_u = 0.0  # the normalized thrust last sent (clipped)
        self.last_u_raw = 0.0  # before clipping
        self._warned = False
        self._start_down_m: float | None = None
        self._started_airborne = False

    # --- before control ---------------------------------------------------------------------

    def prepare(self, flight) -> None:
        """After the output is chosen: the start value (the autopilot's hover parameter or
        the file's), the estimator, and the map and holding thrust the setpoints use."""
        if flight.output is Output.ACTUATOR:
            self.status = ("not used (actuator output: mixed per rotor from the thrust in N "
                           "by the vehicle model)")
            return
        self.start_hover, self.source = self._start_value(flight)
        # the map flown, on or off (off: correction 1.0, the file's map to the last bit), so
        # the estimator learns from the thrust that was really sent
        flight.setpoints.thrust_to_normalized = self.to_normalized
        try:
            self.estimator = HoverThrustEstimator(self.start_hover, self.settings)
        except ValueError as exc:
            self.status = f"not used ({exc})"
            flight._say(f"hover thrust estimate not used: {exc}")
            return
        if self.enabled:
            self.status = "on"
            flight.setpoints.hover_thrust = self.start_hover
            self.correction = self.start_hover / self.file_hover
        else:
            self.status = "off (observed, not applied)"
        flight._say(f"hover thrust: start {self.start_hover:.3f} from {self.source}; estimate "
                    f"{self.status}")

    def _start_value(self, flight) -> tuple[float, str]:
        kind = flight.ap.kind
        value = None
        if kind in HOVER_PARAMS:
            msg = read_param(flight, HOVER_PARAMS[kind][0], PARAM_TRIES, PARAM_TIMEOUT_S)
            value = decode_param(kind, msg) if msg is not None else None
        start, source, note = choose_start(kind, self.file_hover, self.vehicle.name, value)
        if note:
            flight._say(f"hover thrust: {note}")
        return start, source

    # --- in control -------------------------------------------------------------------------

    def to_normalized(self, thrust_N: float) -> float:
        """SET_ATTITUDE_TARGET thrust in [0, 1] for ``f`` (N): ``f / F_max`` times the
        estimate's correction (1.0 while off), installed in the setpoint sender."""
        if not math.isfinite(thrust_N):
            raise ValueError(f"thrust is not finite: {thrust_N!r}")
        raw = thrust_N / self.max_collective_thrust_N * self.correction
        self.last_u_raw = raw
        self.last_u = min(max(raw, 0.0), 1.0)
        return self.last_u

    def step(self, flight, state, airborne: bool) -> None:
        """After the control step's setpoint went out: learn from it and the state;
        ``airborne``: :meth:`in_flight` of this step."""
        est = self.estimator
        if est is None:
            return
        u, raw = self.last_u, self.last_u_raw
        est.update(state.t_s, u, state.R_body_to_ned[8], state.vel_ned_m_s[2],
                   airborne=airborne, saturated=not 0.0 <= raw <= 1.0)
        if self.enabled:
            self.correction = est.hover_norm / self.file_hover
        if est.at_bound and not self._warned:
            self._warned = True
            side = "upper" if est.hover_norm >= est.upper else "lower"
            text = (f"warning: the hover thrust estimate reached its {side} bound "
                    f"{est.hover_norm:.3f} (start {self.start_hover:.3f} from {self.source}, "
                    f"bounds {est.lower:.3f}..{est.upper:.3f}): the vehicle needs a thrust "
                    "far from what its file and parameter say; check the payload, the "
                    "battery and the vehicle file")
            flight._say(text)
            log.warning("companion: %s", text)

    def in_flight(self, flight, state) -> bool:
        """The autopilot says IN_AIR, and a vehicle that started on the ground is
        :data:`MIN_HEIGHT_M` above where control began: where the thrust model holds (the
        hover estimate learns, the controller's disturbance estimate runs)."""
        in_air = flight.ap.landed_state == mav.MAV_LANDED_STATE_IN_AIR
        down = state.pos_ned_m[2]
        if self._start_down_m is None:
            self._start_down_m, self._started_airborne = down, in_air
        return in_air and (self._started_airborne or self._start_down_m - down >= MIN_HEIGHT_M)

    @property
    def value(self) -> float:
        """The hover thrust estimate now (NaN when there is none): the control log's
        ``hover_thrust_est``."""
        return self.estimator.hover_norm if self.estimator is not None else math.nan

    def summary(self) -> dict:
        est = self.estimator
        nan = math.nan
        return {
            "hover_thrust_estimate": self.status,
            "hover_thrust_start": self.start_hover if est is not None else nan,
            "hover_thrust_source": self.source if est is not None else None,
            "hover_thrust_file": self.file_hover,
            "hover_thrust_final": est.hover_norm if est is not None else nan,
            "hover_thrust_min": est.min_hover if est is not None else nan,
            "hover_thrust_max": est.max_hover if est is not None else nan,
            "hover_thrust_updates": est.updates if est is not None else 0,
            "hover_thrust_gated_share": (est.gated_steps / est.steps
                                         if est is not None and est.steps else nan),
            "hover_thrust_rejected": est.rejected if est is not None else 0,
            "hover_thrust_bound_hits": est.bound_hits if est is not None else 0,
        }


__all__ = ["HOVER_PARAMS", "ThrustScale", "choose_start"]
