# The per-configuration pass of tree_kernels.pyx that closure_kernels' Newton calls.

cdef void configuration_states(const double[:] q, const Py_ssize_t[:] parents, const Py_ssize_t[:] idx_q,
                               const unsigned char[:] revolute, const unsigned char[:] unbounded,
                               const double[:, :, :] constants, const Py_ssize_t[:] frame_joint,
                               const double[:, :, :] frame_constants, const Py_ssize_t[:] column_joint,
                               const Py_ssize_t[:] pair_frame, const Py_ssize_t[:] pair_column,
                               const Py_ssize_t[:] fill_component, const Py_ssize_t[:] fill_pair,
                               const Py_ssize_t[:] fill_place, double[:, ::1] joint_rotations,
                               double[:, ::1] joint_origins, double[:, ::1] joint_axes, double[:, ::1] positions,
                               double[:, :, ::1] rotations, double[::1] jacobian, double[:, ::1] axes,
                               double[:, ::1] origins, const Py_ssize_t[:] multiple,
                               const Py_ssize_t[:] column_axis, const double[:] slide) noexcept nogil

cdef const unsigned char[:] flags(object mask)
