# C types for the compiled build of attitude.py (setup.py): locals of the hottest functions as
# unboxed doubles. Interpreted, attitude.py runs as written and this file is not read.
import cython

# so3's typed functions are called at C level from here
from companion.control cimport so3

@cython.locals(p0=cython.double, p1=cython.double, p2=cython.double, p3=cython.double,
               p4=cython.double, p5=cython.double, p6=cython.double, p7=cython.double,
               p8=cython.double, k=cython.double, o0=cython.double, o1=cython.double,
               o2=cython.double, d0=cython.double, d1=cython.double, d2=cython.double,
               w0=cython.double, w1=cython.double, w2=cython.double, u0=cython.double,
               u1=cython.double, u2=cython.double, j0=cython.double, j1=cython.double,
               j2=cython.double, j3=cython.double, j4=cython.double, j5=cython.double,
               j6=cython.double, j7=cython.double, j8=cython.double, h0=cython.double,
               h1=cython.double, h2=cython.double, g0=cython.double, g1=cython.double,
               g2=cython.double, v0=cython.double, v1=cython.double, v2=cython.double)
cpdef tuple moment_law(r, omega, r_d, omega_d, omega_d_dot, inertia, double k_r, double k_omega)

@cython.locals(fx=cython.double, fy=cython.double, fz=cython.double, n=cython.double,
               z0=cython.double, z1=cython.double, z2=cython.double, hx=cython.double,
               hy=cython.double, c0=cython.double, c1=cython.double, c2=cython.double,
               s=cython.double, px=cython.double, py=cython.double, pz=cython.double,
               q0=cython.double, q1=cython.double, q2=cython.double, sp=cython.double,
               u0=cython.double, u1=cython.double, u2=cython.double, y0=cython.double,
               y1=cython.double, y2=cython.double, cos_t=cython.double, v0=cython.double,
               v1=cython.double, v2=cython.double, sin_t=cython.double, turn=cython.double,
               ct=cython.double, st=cython.double, x0=cython.double, x1=cython.double,
               x2=cython.double)
cpdef tuple desired_attitude(f_d, double yaw_rad, previous, double max_turn_rad=*)

@cython.locals(fx=cython.double, fy=cython.double, fz=cython.double, size=cython.double,
               s=cython.double)
cpdef tuple body_rate_setpoint(omega, e_omega, e_r, double k_att_per_s, double k_yaw_per_s,
                               double max_feedback_rad_s=*)

@cython.locals(wx=cython.double, wy=cython.double, wz=cython.double, ex=cython.double,
               ey=cython.double, ez=cython.double)
cpdef tuple filter_acceleration(r_d, omega_d, r_c, double inv_g3, double inv_g4)

@cython.locals(wx=cython.double, wy=cython.double, wz=cython.double, ax=cython.double,
               ay=cython.double, az=cython.double, s=cython.double, i=cython.Py_ssize_t)
cpdef tuple filter_steps(Py_ssize_t n, double h, r_d, omega_d, r_c_from, w_c, double inv_g3,
                         double inv_g4)
