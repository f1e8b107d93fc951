# C types for the compiled build of so3.py (setup.py): locals of the hottest functions as
# unboxed doubles. Interpreted, so3.py runs as written and this file is not read.
import cython

@cython.locals(t=cython.double)
cpdef tuple _rodrigues(double t2)

@cython.locals(x=cython.double, y=cython.double, z=cython.double, a=cython.double,
               b=cython.double, bxy=cython.double, bxz=cython.double, byz=cython.double,
               e0=cython.double, e1=cython.double, e2=cython.double, e3=cython.double,
               e4=cython.double, e5=cython.double, e6=cython.double, e7=cython.double,
               e8=cython.double, r0=cython.double, r1=cython.double, r2=cython.double,
               r3=cython.double, r4=cython.double, r5=cython.double, r6=cython.double,
               r7=cython.double, r8=cython.double)
cpdef tuple mul_exp(r, w)

@cython.locals(q0=cython.double, q1=cython.double, q2=cython.double, q3=cython.double,
               q4=cython.double, q5=cython.double, q6=cython.double, q7=cython.double,
               q8=cython.double, tr=cython.double, k=cython.double, ex=cython.double,
               ey=cython.double, ez=cython.double, wx=cython.double, wy=cython.double,
               wz=cython.double)
cpdef tuple attitude_error_and_E_times(r2, r1, w)

@cython.locals(m00=cython.double, m01=cython.double, m02=cython.double, m10=cython.double,
               m11=cython.double, m12=cython.double, m20=cython.double, m21=cython.double,
               m22=cython.double, tr=cython.double, s=cython.double, w=cython.double,
               x=cython.double, y=cython.double, z=cython.double, n=cython.double)
cpdef tuple rotation_to_quaternion(r)

@cython.locals(w=cython.double, x=cython.double, y=cython.double, z=cython.double,
               s=cython.double, k=cython.double)
cpdef tuple log(r)

@cython.locals(a0=cython.double, a1=cython.double, a2=cython.double, a3=cython.double,
               a4=cython.double, a5=cython.double, a6=cython.double, a7=cython.double,
               a8=cython.double, b0=cython.double, b1=cython.double, b2=cython.double,
               b3=cython.double, b4=cython.double, b5=cython.double, b6=cython.double,
               b7=cython.double, b8=cython.double, c=cython.double)
cpdef double rotation_angle(r1, r2)
