"""The Kumar-Roy-Sujit controller: reference samples in, thrust and moment out.

One step (all pure; no I/O):

1. reference estimates from the samples: g_xd, g_vd, g1 (eqs. pos6-pos12), or, as an
   extension, a Kalman filter's velocity and acceleration feeding the same projection;
2. position loop: e_x, eta = tanh(e_f), f_d (eqs. pos1-pos5);
3. R_c from f_d and the heading (eq. Rc);
4. the auxiliary SO(3) filter R_d, Omega_d, Omega_d' (eqs. att3-att4, signs corrected);
5. thrust (eq. pos4, or the lee / kar laws) and moment (eq. att8).

Extension beyond the paper (``estimator: kalman`` in the gains file, named "paper-ext"): a
constant-jerk Kalman filter on the reference samples replaces eqs. (pos6)-(pos10). Its position
and heading, predicted to the control time, stand in for the raw sample (so e_x and R_c do not
step at each new sample of a slow reference), its velocity feeds the velocity form of the
position loop, and its acceleration, led by gamma21 times its jerk (a first-order filter of
a + gamma21 a' follows a linearly changing a without lag), is the input of the same projection
filter (pos11), so |g1| stays within h2 sqrt(1 + eps0) and the thrust bounded and positive.
With the tunable stiffness of ``position.py`` this is the form shipped for noisy, low-rate
targets.

Extension beyond the paper (``disturbance: {bandwidth_per_s: L}`` in the gains file, also
named "paper-ext"): the disturbance observer of :mod:`companion.control.disturbance` (wind,
drag, a wrong mass), whose estimate ``d_hat`` is subtracted from the projection filter's
input (eq. pos11), so ``g1`` and with it Lemma 1's thrust bounds stay exactly the paper's.

Filter states are advanced over the step from the previous call with the previous inputs
held (zero-order hold), then evaluated with the new inputs, so any step length, regular or
not, is handled the same way. Time comes from ``state.t_s`` (the vehicle's clock).
"""

from __future__ import annotations

import math

from companion.control.attitude import (
    HEADING_TURN_RATE_RAD_S,
    AttitudeReferenceFilter,
    TimeStepError,
    body_rate_setpoint,
    desired_attitude,
    moment_law,
)
from companion.control.disturbance import DisturbanceObserver
from companion.control.filters import PaperDerivativeFilters, ProjectionFilter
from companion.control.gains import Estimator, PaperGains
from companion.control.linalg3 import Mat3
from companion.control.position import PositionFeedback, PositionLoop
from companion.control.thrust import thrust_axis_cosine, thrust_magnitude
from companion.control.types import Command, Diagnostics, ReferenceSample, VehicleState

MAX_STEP_S = 0.5  # a longer gap between steps is a dead link, not a control step


class PaperController:
    """The paper's controller (with its named extensions off by default)."""

    def __init__(self, mass_kg: float, inertia: Mat3, gains: PaperGains,
                 control_period_s: float | None = None, max_thrust_N: float | None = None):  # noqa: N803
        """``max_thrust_N``: the rotors' total thrust (N), for the disturbance observer's
        anti-windup (None: judged from the projection filter alone)."""
        self.gains = gains
        self.mass_kg = mass_kg
        self.inertia = inertia
        self.name = "paper" if gains.is_paper_form else "paper-ext"
        self.position = PositionLoop(mass_kg, gains.k_alpha, gains.alpha_x, gains.alpha_f,
                                     gains.stiffness_s2, gains.feedback)
        self._inv_length = 1.0 / gains.saturation_length_m
        self.attitude_filter = AttitudeReferenceFilter(gains.gamma3_s, gains.gamma4_s)
        if control_period_s is not None:
            self.attitude_filter.check_time_step(control_period_s)
        if gains.estimator is Estimator.PAPER:
            self.filters: PaperDerivativeFilters | None = PaperDerivativeFilters(
                gains.gamma1_s, gains.gamma2_s, gains.gamma21_s, gains.h2_m_s2, gains.eps0)
            self.projection = self.filters.projection
            self.kalman = None
        else:
            from companion.control.derivative_sources import KalmanDerivatives

            self.filters = None
            self.projection = ProjectionFilter(gains.h2_m_s2, gains.eps0)
            self.kalman = KalmanDerivatives.from_settings(gains.kalman)
        self.disturbance: DisturbanceObserver | None = None
        if gains.estimates_disturbance:
            self.disturbance = DisturbanceObserver(
                mass_kg, gains.disturbance_bandwidth_per_s, gains.disturbance_bound_m_s2,
                max_thrust_N)
        self.diagnostics: Diagnostics | None = None
        self._airborne = True  # flight state, not filter state: reset keeps it
        self.reset()

    @property
    def description(self) -> dict:
        """What this controller flies: estimator, stiffness, feedback, thrust law."""
        g = self.gains
        return {
            "controller": self.name,
            "estimator": "paper-filters" if g.estimator is Estimator.PAPER else "kalman",
            "position_stiffness_s2": g.stiffness_s2,
            "position_saturation_length_m": g.saturation_length_m,
            "position_feedback": g.feedback.value,
            "thrust_law": g.thrust_law.value,
            "disturbance_observer_per_s": g.disturbance_bandwidth_per_s,
        }

    @property
    def estimates(self) -> dict:
        """The extension's estimates at the last step, for summaries (empty when off)."""
        obs = self.disturbance
        if obs is None:
            return {}
        return {"disturbance_estimate_m_s2": list(obs.d_hat),
                "disturbance_max_m_s2": obs.max_norm_m_s2}

    @property
    def guard_counts(self) -> dict[str, int]:
        """How often each discrete safeguard acted (docs/paper-notes.md, "eq. (pos3): tanh(e_f)",
        "eq. (pos11): discrete projection", "eq. (Rc): the footnote singularity")."""
        counts = {"eta_clamp_count": self.position.eta_clamp_count,
                  "projection_clamp_count": self.projection.clamp_count,
                  "heading_held_count": self.heading_held_count}
        if self.disturbance is not None:
            counts["disturbance_freeze_count"] = self.disturbance.freeze_count
            counts["disturbance_held_count"] = self.disturbance.held_count
        return counts

    def set_airborne(self, airborne: bool) -> None:
        """Whether the vehicle flies (the flight tells it each step; the in-process simulator
        has no ground): on the ground the disturbance estimate is held, and a hand-over does
        not read the tilt as a push."""
        self._airborne = airborne

    def reset(self) -> None:
        self._t_prev: float | None = None
        self._r_c_prev: Mat3 | None = None
        self._acc_est_held = (0.0, 0.0, 0.0)
        self._minus_d_held: tuple[float, float, float] | None = None  # -d_hat, held over a step
        self._thrust_held_N = 0.0
        self._saturated = False
        if self.disturbance is not None:
            self.disturbance.reset()
        self.position.reset()
        if self.filters is not None:
            self.filters.reset()
        else:
            self.projection.reset()
            self.kalman.reset()
        self.attitude_filter.initialised = False
        self.heading_held_count = 0
        self._first_sample: ReferenceSample | None = None  # until the second one arrives
        self._warm_started = False

    def _warm_start(self, reference: ReferenceSample) -> None:
        """At the second sample, start the derivative filters moving with the reference
        (:meth:`PaperDerivativeFilters.start_moving`), so a reference already moving when
        control starts is not taken for a ramp switched on at t = 0."""
        first = self._first_sample
        span = reference.t_s - first.t_s
        if span <= 0.0:  # the first sample itself, or one with its time
            return
        self._first_sample = None
        p0, p1 = first.pos_ned_m, reference.pos_ned_m
        self.filters.start_moving(p1, ((p1[0] - p0[0]) / span, (p1[1] - p0[1]) / span,
                                       (p1[2] - p0[2]) / span))
        if self._minus_d_held is not None:  # g1 = x_d'' - d_hat with x_d'' = 0 on a ramp
            self.projection.start_at(self._minus_d_held)
        self._warm_started = True

    def step(self, state: VehicleState, reference: ReferenceSample) -> Command:
        t = state.t_s
        if self._t_prev is None:
            dt = 0.0
        else:
            dt = t - self._t_prev
            if not 0.0 <= dt <= MAX_STEP_S:
                raise TimeStepError(
                    f"control step of {dt:.6f} s (from t = {self._t_prev:.6f} to {t:.6f} s) "
                    f"is outside [0, {MAX_STEP_S}] s: time went backwards or the state stream "
                    "stopped; reset the controller")
        first = self._t_prev is None
        if first and not self._warm_started:
            self._first_sample = reference
        self._t_prev = t
        g = self.gains
        x_d = reference.pos_ned_m
        yaw_d = reference.yaw_rad

        # 0. extension: disturbance estimate (eqs. ext-d2, ext-d3), from the hand-over tilt
        obs = self.disturbance
        minus_d = None
        if obs is not None:
            if first and self._airborne:
                obs.start(state.R_body_to_ned)
            d = obs.update(dt, state.vel_ned_m_s, state.R_body_to_ned, self._thrust_held_N,
                           self._saturated, held=not self._airborne)
            minus_d = (-d[0], -d[1], -d[2])

        # 1. reference derivative estimates (eqs. pos6-pos12)
        if self.filters is not None:
            g1 = self.filters.update(dt, x_d, self._minus_d_held)  # eq. (pos11) input - d_hat
            if first and minus_d is not None:
                g1 = self.projection.start_at(minus_d)
            self._minus_d_held = minus_d
            if self._first_sample is not None and reference.is_new:
                self._warm_start(reference)
                g1 = self.filters.g1
            v_d_est = self.filters.g_xd
        else:  # extension: Kalman estimates feed the projection filter (eq. pos11)
            est = self.kalman.estimate(t, reference)
            # the filter's position and heading, predicted to now, replace the raw sample:
            # between samples a staircase x_d would jerk e_x (and R_c) at every new sample
            x_d, yaw_d = est.pos_ned_m, est.yaw_rad
            v_d_est = est.vel_ned_m_s
            if dt > 0.0:
                k = -math.expm1(-dt / g.gamma21_s)  # exact for the held estimate
                a, g1p = self._acc_est_held, self.projection.g1
                self.projection.apply_increment(k * (a[0] - g1p[0]), k * (a[1] - g1p[1]),
                                                k * (a[2] - g1p[2]))
            # lead the projection filter's input by its own lag: a first-order filter of
            # a + gamma21 a' follows a linearly changing a without lag
            a, j, lead = est.acc_ned_m_s2, est.jerk_ned_m_s3, g.gamma21_s
            md = minus_d or (0.0, 0.0, 0.0)  # extension: the projection's input is a - d_hat
            self._acc_est_held = (a[0] + lead * j[0] + md[0], a[1] + lead * j[1] + md[1],
                                  a[2] + lead * j[2] + md[2])
            if first and minus_d is not None:
                self.projection.start_at(minus_d)
            g1 = self.projection.g1

        # 2. position loop (eqs. pos1-pos5)
        x = state.pos_ned_m
        e_x = (x[0] - x_d[0], x[1] - x_d[1], x[2] - x_d[2])  # eq. (pos1)
        s = self._inv_length  # extension: tanh(e_x / l); the paper's l = 1 m
        th = (math.tanh(s * e_x[0]), math.tanh(s * e_x[1]), math.tanh(s * e_x[2]))
        e_v = None
        if g.feedback is PositionFeedback.VELOCITY:
            v = state.vel_ned_m_s
            e_v = (v[0] - v_d_est[0], v[1] - v_d_est[1], v[2] - v_d_est[2])
        eta = self.position.update(dt, e_x, th, e_v)  # eqs. (pos2)-(pos3)
        f_d = self.position.virtual_control(g1, th, eta)  # eq. (pos5)

        # 3. desired attitude (eq. Rc)
        r_c, held = desired_attitude(f_d, yaw_d, self._r_c_prev,
                                     HEADING_TURN_RATE_RAD_S * dt)
        self.heading_held_count += held

        # 4. auxiliary SO(3) filter (eqs. att3-att4), R_c interpolated over the past step
        att = self.attitude_filter
        if not att.initialised:
            att.reset(r_c)
        elif dt > 0.0:
            att.advance(dt, self._r_c_prev, r_c)
        self._r_c_prev = r_c
        r_d, omega_d = att.R_d, att.omega_d
        omega_d_dot, e_r_dc = att.acceleration(r_d, omega_d, r_c)

        # 5. thrust (eq. pos4) and moment (eq. att8)
        r = state.R_body_to_ned
        f_d_norm = math.sqrt(f_d[0] * f_d[0] + f_d[1] * f_d[1] + f_d[2] * f_d[2])
        cos_c = thrust_axis_cosine((r_c[2], r_c[5], r_c[8]), r)
        thrust = thrust_magnitude(g.thrust_law, f_d_norm, cos_c)
        moment, e_r, e_w = moment_law(r, state.omega_frd_rad_s, r_d, omega_d, omega_d_dot,
                                      self.inertia, g.k_R_N_m, g.k_Omega_N_m_s)
        if obs is not None:  # what the next step's observer update needs
            self._thrust_held_N = thrust
            self._saturated = self.projection.in_band
        rates = body_rate_setpoint(state.omega_frd_rad_s, e_w, e_r, g.k_R_N_m / g.k_Omega_N_m_s,
                                   g.rate_yaw_gain_per_s)  # eq. (att8), rate form
        self.diagnostics = Diagnostics(
            e_x, e_r, e_w, v_d_est, g1, f_d, r_c, cos_c,
            {"eta": eta, "e_R_dc": e_r_dc, "omega_d_dot": omega_d_dot,
             **({"d_hat": obs.d_hat} if obs is not None else {})})
        return Command(t, thrust, moment, r_d, omega_d, f_d, rates)
