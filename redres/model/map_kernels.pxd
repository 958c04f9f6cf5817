# The helper of map_kernels.pyx that closure_kernels calls.

cdef bint solve_in_place(double[:, ::1] work, double[:, ::1] right) noexcept nogil
