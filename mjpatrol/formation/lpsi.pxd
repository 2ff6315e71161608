# C types for lpsi.py where it is compiled (mjpatrol/_speedups.py; the .py is the source of
# truth and runs as is without a compiler): the track's running sums as C numbers, and
# its add as a C call from VisualController.step.
cimport cython

cdef double _PI, _TWO_PI  # module constants as C numbers


cdef class _Track:
    cdef public double window, limit, t0, st, stt, sx, stx, sy, sty
    cdef public Py_ssize_t n
    cdef public object q

    @cython.locals(u=cython.double, v=cython.double, ox=cython.double, oy=cython.double,
                   limit=cython.double, n=cython.Py_ssize_t, st=cython.double,
                   stt=cython.double, sx=cython.double, stx=cython.double, sy=cython.double,
                   sty=cython.double)
    cpdef add(self, double t, double x, double y)


cdef class VisualController:
    cdef public object slot, p, limits, theta_l, _t_heading, rel_pose, hint, _consts
    cdef public _Track track, heads
    cdef public double _unwrapped, w_l, v_l, error_estimate, l_d, psi_d
    cdef public Py_ssize_t frames, heading_updates
