"""Rigid-body multirotor physics, eqs. (dyn1)-(dyn4), driven by per-rotor thrusts.

    x' = v                                   (dyn1)   NED position, m
    m v' = m g e3 - f R e3 + F               (dyn2)   F: drag and external forces, NED
    R' = R hat(Omega)                        (dyn3)   R: body FRD -> NED
    J Omega' = -Omega x J Omega + M          (dyn4)   M: rotor and external moments, body FRD

with ``(f, M_rotors) = Gamma T`` for the rotor thrusts ``T`` (``VehicleModel.mixing_matrix``).
:func:`rigid_body_derivatives` states these once as a pure function; the stepper below is a
fast, inlined integrator of the same equations (tests check it against that function).

Integrator: a symmetric, second-order splitting (Strang) in which ``R`` is only ever multiplied
by exact rotations, so it stays on SO(3) to round-off:

1. translation, velocity Verlet: ``v += h/2 a_n``, ``x += h v``; the closing half kick
   ``v += h/2 a_{n+1}`` is implicit in ``v`` through the (linear) drag and solved exactly,
   i.e. the trapezoidal rule on the velocity;
2. rotation, in the principal axes of ``J`` with body angular momentum ``Pi = J Omega``:
   a torque kick ``Pi += h/2 M_n``, then the torque-free body split into rotations about its
   principal axes (Dullweber, Leimkuhler and McLachlan, 1997), each an exact rotation of
   ``R`` and ``Pi``:  axis 1 (h/2), axis 2 (h/2), axis 3 (h), axis 2 (h/2), axis 1 (h/2);
   then ``Pi += h/2 M_{n+1}``.

Torque-free, this conserves the world angular momentum ``R J Omega`` to round-off and the
kinetic energy to ``O(h^2)`` without drift (the scheme is symplectic).

Motors: each rotor's *speed* follows its command through a first-order lag with the vehicle's
``motor_time_constant_s``, discretized exactly (``exp(-h / tau)``), and its thrust goes as the
speed squared (``T = T_max s^2`` with the normalized speed ``s = sqrt(T / T_max)``). Between
two commands, with ``d = exp(-(t - t_cmd) / tau)``, ``s = s_c + (s_0 - s_c) d`` and so

    T(d) = T_c + 2 T_max s_c (s_0 - s_c) d + T_max (s_0 - s_c)^2 d^2,

a quadratic in ``d`` for every rotor. All rotors share ``tau``, so the wrench ``Gamma T`` is
the same quadratic in ``d`` with three wrench coefficients, and a step costs the same for any
rotor count. (A lag on thrust instead would keep the total thrust through a swap of two rotor
pairs, as a yaw-saturated manoeuvre makes; on rotor speed the total dips mid-swap, as real
motors do, because the mean of ``s^2`` over the pairs exceeds the square of the mean.)
Commands are held between calls (zero-order hold).

Ground contact is not modelled yet. Extension points: :meth:`set_external_wrench` (a force in
NED and a moment in FRD held like the rotor commands), and :meth:`_integrate`, which a
subclass may override (e.g. integrate one step, then resolve contact).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from companion.control import linalg3 as la
from companion.control.constants import GRAVITY_M_S2
from companion.control.linalg3 import IDENTITY, ZERO3, Mat3, Vec3
from companion.control.so3 import hat, orthonormality_error
from companion.control.types import VehicleState
from companion.vehicle import VehicleModel

WindInput = Vec3 | Callable[[float], Vec3]


@dataclass(frozen=True, slots=True)
class RigidBodyState:
    """The simulated body. ``rotor_thrusts_N`` empty means all rotors at zero thrust."""

    pos_ned_m: Vec3 = ZERO3
    vel_ned_m_s: Vec3 = ZERO3
    R_body_to_ned: Mat3 = IDENTITY  # noqa: N815 - rotation named by its frames
    omega_frd_rad_s: Vec3 = ZERO3
    rotor_thrusts_N: tuple[float, ...] = ()


def rigid_body_derivatives(
    mass_kg: float,
    inertia_kg_m2: Mat3,
    inertia_inv: Mat3,
    vel_ned_m_s: Vec3,
    R_body_to_ned: Mat3,  # noqa: N803
    omega_frd_rad_s: Vec3,
    thrust_N: float,
    moment_Nm: Vec3,
    force_ned_N: Vec3 = ZERO3,
) -> tuple[Vec3, Vec3, Mat3, Vec3]:
    """``(x', v', R', Omega')`` of eqs. (dyn1)-(dyn4). Pure: no state, no side effects.

    ``force_ned_N`` is any force besides gravity and thrust (drag, contact), in NED.
    """
    r = R_body_to_ned
    w = omega_frd_rad_s
    s = thrust_N / mass_kg
    v_dot = (
        force_ned_N[0] / mass_kg - s * r[2],
        force_ned_N[1] / mass_kg - s * r[5],
        GRAVITY_M_S2 + force_ned_N[2] / mass_kg - s * r[8],
    )
    r_dot = la.mat_mul(r, hat(w))
    gyro = la.cross(w, la.mat_vec(inertia_kg_m2, w))
    w_dot = la.mat_vec(inertia_inv, (moment_Nm[0] - gyro[0], moment_Nm[1] - gyro[1],
                                  moment_Nm[2] - gyro[2]))
    return vel_ned_m_s, v_dot, r_dot, w_dot


class MultirotorPhysics:
    """Integrates one multirotor at a fixed physics rate.

    Parameters
    ----------
    vehicle : the vehicle model (mass, inertia, rotors, motor time constant, drag).
    physics_rate_hz : rate of :meth:`advance` (Hz); one step is ``1 / physics_rate_hz`` s.
    motor_lag : first-order rotor-speed lag on (``vehicle.motor_time_constant_s``; thrust as
        speed squared) or off (rotor thrust equals its command).
    drag : apply the vehicle's linear drag ``-c (v - wind)`` (N).
    wind_ned_m_s : wind velocity in NED (m/s), a constant vector or a function of time (s).
    initial_state : the state at ``t = 0`` (default: at rest at the origin, level, motors off).
    """

    def __init__(
        self,
        vehicle: VehicleModel,
        *,
        physics_rate_hz: float = 1000.0,
        motor_lag: bool = True,
        drag: bool = True,
        wind_ned_m_s: WindInput = ZERO3,
        initial_state: RigidBodyState | None = None,
    ):
        if not (math.isfinite(physics_rate_hz) and physics_rate_hz > 0.0):
            raise ValueError(f"physics_rate_hz must be > 0, got {physics_rate_hz!r}")
        self.vehicle = vehicle
        self.physics_rate_hz = float(physics_rate_hz)
        self.dt_s = 1.0 / self.physics_rate_hz
        self._n = vehicle.rotor_count
        self._max_thrust = tuple(r.max_thrust_N for r in vehicle.rotors)
        self._inv_mass = 1.0 / vehicle.mass_kg
        self._drag_k = vehicle.drag_coefficient_N_per_m_s / vehicle.mass_kg if drag else 0.0
        tau = vehicle.motor_time_constant_s
        self._tau = tau if (motor_lag and tau > 0.0) else 0.0
        self._decay_per_step = self._decay_factor(self.dt_s)
        # Principal frame P of J: R_p = R Q, Pi = diag(moments) Omega_p, Omega = Q Omega_p.
        moments, q = vehicle.principal_inertia
        self._moments = moments
        self._inv_moments = (1.0 / moments[0], 1.0 / moments[1], 1.0 / moments[2])
        self._q = q
        self._q_is_identity = q == IDENTITY
        self._thrust_dir_p = (q[6], q[7], q[8])  # Q^T e3: body z axis in the principal frame
        if callable(wind_ned_m_s):
            self._wind_fn: Callable[[float], Vec3] | None = wind_ned_m_s
        else:
            self._wind_fn = None
            self._wind = tuple(float(c) for c in wind_ned_m_s)
        self._ext_acc: Vec3 = ZERO3  # external force / m, NED
        self._ext_moment_p: Vec3 = ZERO3  # external moment, principal frame
        self._pending_s = 0.0
        self._t = 0.0
        self.set_state(initial_state or RigidBodyState())

    # --- state ----------------------------------------------------------------------------

    def set_state(self, state: RigidBodyState) -> None:
        """Put the body in ``state``; its rotor thrusts (saturated to [0, max]) become the
        commands too (motors at steady state). ``R_body_to_ned`` must be a rotation (to 1e-9)."""
        err = orthonormality_error(state.R_body_to_ned)
        if not err < 1e-9:
            raise ValueError(f"R_body_to_ned is not a rotation (|R^T R - I| = {err:g})")
        self._x = tuple(float(c) for c in state.pos_ned_m)
        self._v = tuple(float(c) for c in state.vel_ned_m_s)
        r_p = la.mat_mul(state.R_body_to_ned, self._q)
        w_p = la.mat_t_vec(self._q, state.omega_frd_rad_s)
        self._rp = tuple(float(c) for c in r_p)
        self._pi = tuple(float(m * w) for m, w in zip(self._moments, w_p, strict=True))
        if self._wind_fn is not None:
            self._wind = tuple(float(c) for c in self._wind_fn(self._t))
        thrusts = state.rotor_thrusts_N or (0.0,) * self._n
        self._set_motors(self._saturate(thrusts), steady=True)

    @property
    def time_s(self) -> float:
        """Simulated time since construction (s)."""
        return self._t

    @property
    def state(self) -> RigidBodyState:
        return RigidBodyState(
            self._x, self._v, self.R_body_to_ned, self.omega_frd_rad_s, self.rotor_thrusts_N
        )

    def vehicle_state(self) -> VehicleState:
        """The state as the controllers see it, stamped with the simulated time."""
        return VehicleState(self._t, self._x, self._v, self.R_body_to_ned, self.omega_frd_rad_s)

    @property
    def pos_ned_m(self) -> Vec3:
        return self._x

    @property
    def vel_ned_m_s(self) -> Vec3:
        return self._v

    @property
    def R_body_to_ned(self) -> Mat3:  # noqa: N802 - rotation named by its frames
        return self._rp if self._q_is_identity else la.mat_mul(self._rp, la.transpose(self._q))

    @property
    def omega_frd_rad_s(self) -> Vec3:
        i0, i1, i2 = self._inv_moments
        p0, p1, p2 = self._pi
        w_p = (p0 * i0, p1 * i1, p2 * i2)
        return w_p if self._q_is_identity else la.mat_vec(self._q, w_p)

    @property
    def rotor_thrusts_N(self) -> tuple[float, ...]:
        """Actual rotor thrusts now (N): the commands once the motor lag has settled."""
        d = self._decay
        return tuple(c + d * (a + b * d) for c, a, b in zip(self._cmd, self._lin, self._quad,
                                                           strict=True))

    @property
    def rotor_commands_N(self) -> tuple[float, ...]:
        """Commanded rotor thrusts (N), after saturation."""
        return self._cmd

    def rotor_wrench(self) -> tuple[float, Vec3]:
        """``(f (N), M (N m, body FRD))`` the rotors produce now."""
        return self.vehicle.wrench_from_thrusts(self.rotor_thrusts_N)

    def acceleration_ned_m_s2(self) -> Vec3:
        """Acceleration ``v'`` (m/s^2, NED) at the current state and inputs."""
        f, _ = self.rotor_wrench()
        r = self.R_body_to_ned
        s = f * self._inv_mass
        k = self._drag_k
        ax, ay, az = self._ext_acc
        (v0, v1, v2), (w0, w1, w2) = self._v, self._wind
        return (
            ax - s * r[2] - k * (v0 - w0),
            ay - s * r[5] - k * (v1 - w1),
            GRAVITY_M_S2 + az - s * r[8] - k * (v2 - w2),
        )

    def specific_force_frd_m_s2(self) -> Vec3:
        """What an ideal accelerometer reads now: ``R^T (v' - g e3)`` (m/s^2, body FRD);
        ``(0, 0, -g)`` in hover."""
        a = self.acceleration_ned_m_s2()
        return la.mat_t_vec(self.R_body_to_ned, (a[0], a[1], a[2] - GRAVITY_M_S2))

    # --- inputs ---------------------------------------------------------------------------

    def set_rotor_commands(self, thrusts_N: Sequence[float]) -> tuple[float, ...]:
        """Command each rotor's thrust (N); each is saturated to ``[0, max_thrust_N]``.

        Returns the saturated commands. With motor lag the thrusts approach them with the
        motor time constant; without, they take effect for the next step at once.
        """
        cmd = self._saturate(thrusts_N)
        self._set_motors(cmd, steady=self._tau == 0.0)
        return cmd

    def set_wrench(self, thrust_N: float, moment_Nm: Vec3) -> tuple[float, Vec3]:
        """Command a total thrust (N) and body moment (N m) through the allocation ``Gamma^-1``.

        Beyond the rotors' limits the wrench is given up by the vehicle model's own policy
        (``VehicleModel.rotor_thrusts_prioritized``: thrust clipped, roll and pitch scaled
        together, yaw gets the room left): the in-process simulator's vehicle takes ``(f, M)``
        with no autopilot in between. The SITL's autopilots saturate through their mixer
        (:class:`sitl_model.mixer.Mixer`: normalized controls, collective shift), as PX4 does
        with the companion's actuator output; docs/design.md, "Normalization and saturation",
        says why there are two. Returns the realized ``(f, M)`` of the resulting commands (the
        steady-state wrench, once the motor lag has settled).
        """
        cmd = self.set_rotor_commands(
            self.vehicle.rotor_thrusts_prioritized(thrust_N, moment_Nm))
        return self.vehicle.wrench_from_thrusts(cmd)

    def set_external_wrench(self, force_ned_N: Vec3 = ZERO3, moment_frd_Nm: Vec3 = ZERO3) -> None:
        """A force (N, NED, at the centre of mass) and moment (N m, body FRD) added to the
        rotors' until changed (e.g. contact, payload, a gust)."""
        self._ext_acc = la.scale(self._inv_mass, tuple(float(c) for c in force_ned_N))
        self._ext_moment_p = la.mat_t_vec(self._q, tuple(float(c) for c in moment_frd_Nm))

    def _saturate(self, thrusts_N: Sequence[float]) -> tuple[float, ...]:
        if len(thrusts_N) != self._n:
            raise ValueError(f"expected {self._n} rotor thrusts, got {len(thrusts_N)}")
        values = [float(t) for t in thrusts_N]
        if not all(map(math.isfinite, values)):
            i = next(i for i, t in enumerate(values) if not math.isfinite(t))
            raise ValueError(f"rotor {i + 1} thrust command is not finite: {values[i]!r}")
        return tuple([t if 0.0 <= t <= top else (0.0 if t < 0.0 else top)
                      for t, top in zip(values, self._max_thrust, strict=True)])

    def _set_motors(self, cmd: tuple[float, ...], *, steady: bool) -> None:
        """New commands; ``steady``: the thrusts jump to them (no lag, or a state reset)."""
        n = self._n
        if steady:
            lin = quad = (0.0,) * n
        else:  # speed lag: thrust = cmd + lin d + quad d^2 (module docstring)
            lin_l, quad_l = [], []
            for c, t0, top in zip(cmd, self.rotor_thrusts_N, self._max_thrust, strict=True):
                s_c, s_0 = math.sqrt(c / top), math.sqrt(max(t0, 0.0) / top)
                ds = s_0 - s_c
                lin_l.append(2.0 * top * s_c * ds)
                quad_l.append(top * ds * ds)
            lin, quad = tuple(lin_l), tuple(quad_l)
        self._cmd, self._lin, self._quad = cmd, lin, quad
        self._decay = 1.0  # d of the module docstring; decay *= exp(-h/tau) each step
        self._w_cmd = self._principal_wrench(cmd)
        if steady:
            self._w_lin = self._w_quad = (0.0, 0.0, 0.0, 0.0)
        else:
            self._w_lin = self._principal_wrench(lin)
            self._w_quad = self._principal_wrench(quad)

    def _total_thrust(self, decay: float) -> float:
        """Total rotor thrust (N) at lag factor ``decay`` (the ``d`` of the module docstring)."""
        return self._w_cmd[0] + decay * (self._w_lin[0] + self._w_quad[0] * decay)

    def _max_total_thrust(self, decay_lo: float, decay_hi: float) -> float:
        """The largest total thrust (N) for lag factors in ``[decay_lo, decay_hi]``: at one of
        the ends, since the total is convex in ``d`` (its ``d^2`` coefficient is a sum of
        ``T_max (s_0 - s_c)^2 >= 0``)."""
        return max(self._total_thrust(decay_lo), self._total_thrust(decay_hi))

    def _principal_wrench(self, thrusts: tuple[float, ...]) -> tuple[float, float, float, float]:
        """``(f, M_p)``: total thrust and the rotor moment in the principal frame."""
        f, m = self.vehicle.wrench_from_thrusts(thrusts)
        return (f, *la.mat_t_vec(self._q, m))

    def _decay_factor(self, h: float) -> float:
        return math.exp(-h / self._tau) if self._tau > 0.0 else 0.0

    # --- time -----------------------------------------------------------------------------

    def step(self, dt: float | None = None) -> None:
        """Advance one step of ``dt`` s (default: one physics period)."""
        h = self.dt_s if dt is None else float(dt)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"dt must be > 0, got {dt!r}")
        self._integrate(1, h)

    def advance(self, duration_s: float) -> int:
        """Advance by ``duration_s`` in whole physics periods; returns the steps taken.

        The remainder that does not fill a period is carried to the next call, so the
        simulated time tracks the sum of all durations to within one period.
        """
        if not (math.isfinite(duration_s) and duration_s >= 0.0):
            raise ValueError(f"duration_s must be >= 0, got {duration_s!r}")
        pending = self._pending_s + duration_s
        n = int(pending * self.physics_rate_hz + 1e-9)  # floor, forgiving float round-off
        self._pending_s = max(pending - n * self.dt_s, 0.0)
        self._integrate(n, self.dt_s)
        return n

    def _integrate(self, n: int, h: float) -> None:
        """``n`` steps of ``h`` s (the scheme of the module docstring)."""
        if n <= 0:
            return
        lag = self._decay_per_step if h == self.dt_s else self._decay_factor(h)
        (self._x, self._v, self._rp, self._pi, self._wind, self._decay) = strang_steps(
            n, h, lag, self._inv_mass, self._drag_k, self._thrust_dir_p, self._inv_moments,
            self._w_cmd, self._w_lin, self._w_quad, self._ext_acc, self._ext_moment_p,
            self._wind_fn, self._wind, self._x, self._v, self._rp, self._pi, self._decay,
            self._t)
        self._t += n * h


def strang_steps(n, h, lag, inv_m, k, thrust_dir_p, inv_moments, w_cmd, w_lin, w_quad,
                 ext_acc, ext_moment_p, wind_fn, wind, x, v, rp, pi, decay, t):
    """``n`` steps of ``h`` s of the module docstring's scheme, in plain floats.

    ``lag`` is ``exp(-h / tau)`` (0 without motor lag), ``inv_m`` 1/m (1/kg), ``k`` the drag
    per unit mass (1/s), ``thrust_dir_p`` the body z axis and ``inv_moments`` the inverse
    principal moments of inertia, in the principal frame; ``w_cmd``, ``w_lin``, ``w_quad`` the
    wrench ``(f, M_p)`` = cmd + lin d + quad d^2 with ``d = decay`` now; ``ext_acc`` (m/s^2,
    NED) and ``ext_moment_p`` (N m) the external wrench; ``wind_fn`` a function of time (s) or
    None for the constant ``wind`` (m/s, NED); the state ``x``, ``v`` (NED), ``rp`` (R in the
    principal frame), ``pi`` (body angular momentum, principal frame) at time ``t``.
    Returns ``(x, v, rp, pi, wind, decay)`` after the steps.

    A module function of floats only, so that a compiled build can type every local
    (``physics.pxd``); interpreted, it is the same code.
    """
    cos, sin = math.cos, math.sin
    hh = 0.5 * h
    den = 1.0 / (1.0 + hh * k)
    q0, q1, q2 = thrust_dir_p
    i0, i1, i2 = inv_moments
    c0, c1, c2 = hh * i0, hh * i1, h * i2  # rotation angle per unit Pi_i of each sub-step
    fc, mc0, mc1, mc2 = w_cmd
    fd, md0, md1, md2 = w_lin  # wrench = cmd + lin d + quad d^2
    fq, mq0, mq1, mq2 = w_quad
    ea0, ea1, ea2 = ext_acc
    em0, em1, em2 = ext_moment_p
    mc0 += em0
    mc1 += em1
    mc2 += em2
    ea2 += GRAVITY_M_S2
    w0, w1, w2 = wind
    x0, x1, x2 = x
    v0, v1, v2 = v
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = rp
    p0, p1, p2 = pi
    # wrench and acceleration at the start of the first step
    f = fc + decay * (fd + fq * decay)
    m0 = mc0 + decay * (md0 + mq0 * decay)
    m1 = mc1 + decay * (md1 + mq1 * decay)
    m2 = mc2 + decay * (md2 + mq2 * decay)
    s = f * inv_m
    a0 = ea0 - s * (r0 * q0 + r1 * q1 + r2 * q2) - k * (v0 - w0)
    a1 = ea1 - s * (r3 * q0 + r4 * q1 + r5 * q2) - k * (v1 - w1)
    a2 = ea2 - s * (r6 * q0 + r7 * q1 + r8 * q2) - k * (v2 - w2)
    for _ in range(n):
        # translation: half kick, drift
        v0 += hh * a0
        v1 += hh * a1
        v2 += hh * a2
        x0 += h * v0
        x1 += h * v1
        x2 += h * v2
        # rotation: half torque kick
        p0 += hh * m0
        p1 += hh * m1
        p2 += hh * m2
        # free body: R <- R exp(th e1^), Pi <- exp(-th e1^) Pi, axis 1, h/2
        th = c0 * p0
        c, sn = cos(th), sin(th)
        r1, r2 = c * r1 + sn * r2, c * r2 - sn * r1
        r4, r5 = c * r4 + sn * r5, c * r5 - sn * r4
        r7, r8 = c * r7 + sn * r8, c * r8 - sn * r7
        p1, p2 = c * p1 + sn * p2, c * p2 - sn * p1
        # axis 2, h/2
        th = c1 * p1
        c, sn = cos(th), sin(th)
        r0, r2 = c * r0 - sn * r2, c * r2 + sn * r0
        r3, r5 = c * r3 - sn * r5, c * r5 + sn * r3
        r6, r8 = c * r6 - sn * r8, c * r8 + sn * r6
        p0, p2 = c * p0 - sn * p2, c * p2 + sn * p0
        # axis 3, h
        th = c2 * p2
        c, sn = cos(th), sin(th)
        r0, r1 = c * r0 + sn * r1, c * r1 - sn * r0
        r3, r4 = c * r3 + sn * r4, c * r4 - sn * r3
        r6, r7 = c * r6 + sn * r7, c * r7 - sn * r6
        p0, p1 = c * p0 + sn * p1, c * p1 - sn * p0
        # axis 2, h/2
        th = c1 * p1
        c, sn = cos(th), sin(th)
        r0, r2 = c * r0 - sn * r2, c * r2 + sn * r0
        r3, r5 = c * r3 - sn * r5, c * r5 + sn * r3
        r6, r8 = c * r6 - sn * r8, c * r8 + sn * r6
        p0, p2 = c * p0 - sn * p2, c * p2 + sn * p0
        # axis 1, h/2
        th = c0 * p0
        c, sn = cos(th), sin(th)
        r1, r2 = c * r1 + sn * r2, c * r2 - sn * r1
        r4, r5 = c * r4 + sn * r5, c * r5 - sn * r4
        r7, r8 = c * r7 + sn * r8, c * r8 - sn * r7
        p1, p2 = c * p1 + sn * p2, c * p2 - sn * p1
        # motors (exact first-order speed lag), inputs at the end of the step
        decay *= lag
        t += h
        if wind_fn is not None:
            w0, w1, w2 = wind_fn(t)
        f = fc + decay * (fd + fq * decay)
        m0 = mc0 + decay * (md0 + mq0 * decay)
        m1 = mc1 + decay * (md1 + mq1 * decay)
        m2 = mc2 + decay * (md2 + mq2 * decay)
        # rotation: closing half torque kick
        p0 += hh * m0
        p1 += hh * m1
        p2 += hh * m2
        # translation: closing half kick, implicit in the linear drag
        s = f * inv_m
        b0 = ea0 - s * (r0 * q0 + r1 * q1 + r2 * q2) + k * w0
        b1 = ea1 - s * (r3 * q0 + r4 * q1 + r5 * q2) + k * w1
        b2 = ea2 - s * (r6 * q0 + r7 * q1 + r8 * q2) + k * w2
        v0 = (v0 + hh * b0) * den
        v1 = (v1 + hh * b1) * den
        v2 = (v2 + hh * b2) * den
        a0, a1, a2 = b0 - k * v0, b1 - k * v1, b2 - k * v2
    return ((x0, x1, x2), (v0, v1, v2), (r0, r1, r2, r3, r4, r5, r6, r7, r8), (p0, p1, p2),
            (w0, w1, w2), decay)
