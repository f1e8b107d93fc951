# C types for the compiled build of physics.py (setup.py): the integrator's loop in unboxed
# doubles. Interpreted, physics.py runs as written and this file is not read.
import cython

@cython.locals(hh=cython.double, den=cython.double, c=cython.double, sn=cython.double,
               th=cython.double, f=cython.double, s=cython.double,
               q0=cython.double, q1=cython.double, q2=cython.double,
               i0=cython.double, i1=cython.double, i2=cython.double,
               c0=cython.double, c1=cython.double, c2=cython.double,
               fc=cython.double, mc0=cython.double, mc1=cython.double, mc2=cython.double,
               fd=cython.double, md0=cython.double, md1=cython.double, md2=cython.double,
               fq=cython.double, mq0=cython.double, mq1=cython.double, mq2=cython.double,
               ea0=cython.double, ea1=cython.double, ea2=cython.double,
               em0=cython.double, em1=cython.double, em2=cython.double,
               w0=cython.double, w1=cython.double, w2=cython.double,
               x0=cython.double, x1=cython.double, x2=cython.double,
               v0=cython.double, v1=cython.double, v2=cython.double,
               a0=cython.double, a1=cython.double, a2=cython.double,
               b0=cython.double, b1=cython.double, b2=cython.double,
               m0=cython.double, m1=cython.double, m2=cython.double,
               p0=cython.double, p1=cython.double, p2=cython.double,
               r0=cython.double, r1=cython.double, r2=cython.double, r3=cython.double,
               r4=cython.double, r5=cython.double, r6=cython.double, r7=cython.double,
               r8=cython.double)
cpdef tuple strang_steps(Py_ssize_t n, double h, double lag, double inv_m, double k,
                         thrust_dir_p, inv_moments, w_cmd, w_lin, w_quad, ext_acc,
                         ext_moment_p, wind_fn, wind, x, v, rp, pi, double decay, double t)
