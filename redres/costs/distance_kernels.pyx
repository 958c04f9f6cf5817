# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
r"""Compiled exact distances [m] between polytopes swept by spheres (:mod:`~redres.costs.convex_distance`),
batched over the pairs of one configuration; built with the package (Cython).

Each pair's distance is Wolfe's least-norm point of the Minkowski difference D = {b - a} of the
two vertex sets, its points met through the exact support of D (the vertex of each set furthest
along a direction, over all vertices), started from the direction between the shapes' centres. It
stops when the separating plane of the current point certifies the distance within ``_GAP``
(min over D of u.(b - a) <= d <= |b - a|), or when no point of D improves it (round-off).
"""

import numpy as np

from libc.math cimport INFINITY, fabs, sqrt

cdef double _GAP = 1e-13  # [m]: the largest gap left between the certified lower and upper bounds
cdef double _ROUND_OFF = 1e-13  # under which a barycentric weight is zero
cdef int _ITERATIONS = 200  # Wolfe's major cycles at most (a few are the rule)
cdef int _CORRAL = 16  # points of a corral at most (4 affinely independent ones in 3D; more only by round-off)


cdef inline double _dot(const double* a, const double* b) noexcept nogil:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


cdef int _affine_minimum(double[16][3] points, int size, double* weights) except -1:
    """Weights (summing to 1) of the point of least norm on the affine hull of ``points[:size]``.

    The normal equations of p0 + sum t_i (p_i - p0) by Gauss elimination with partial pivoting;
    least squares (numpy's, rare) if the points are affinely dependent.
    """
    cdef double edges[16][3]
    cdef double system[16][17]
    cdef double rows[16][17]
    cdef double steps[16]
    cdef int n = size - 1, i, j, r, c, column, pivot
    cdef double largest = 0.0, factor, total, swap
    if size == 1:
        weights[0] = 1.0
        return 0
    for i in range(n):
        for c in range(3):
            edges[i][c] = points[i + 1][c] - points[0][c]
    for i in range(n):
        for j in range(n):
            system[i][j] = _dot(edges[i], edges[j])
        system[i][n] = -_dot(edges[i], points[0])
        if i == 0 or system[i][i] > largest:
            largest = system[i][i]
    for i in range(n):
        for j in range(n + 1):
            rows[i][j] = system[i][j]
    for column in range(n):
        pivot = column
        for r in range(column + 1, n):
            if fabs(rows[r][column]) > fabs(rows[pivot][column]):
                pivot = r
        if fabs(rows[pivot][column]) <= 1e-12 * largest:  # affinely dependent: any least-norm point will do
            matrix = np.array([[system[i][j] for j in range(n + 1)] for i in range(n)])
            solution = np.linalg.lstsq(matrix[:, :n], matrix[:, n], rcond=None)[0]
            total = 0.0
            for i in range(n):
                weights[i + 1] = solution[i]
                total += weights[i + 1]
            weights[0] = 1.0 - total
            return 0
        if pivot != column:
            for j in range(n + 1):
                swap = rows[column][j]
                rows[column][j] = rows[pivot][j]
                rows[pivot][j] = swap
        for r in range(column + 1, n):
            factor = rows[r][column] / rows[column][column]
            for j in range(n + 1):
                rows[r][j] -= factor * rows[column][j]
    for r in range(n - 1, -1, -1):
        total = rows[r][n]
        for c in range(r + 1, n):
            total -= rows[r][c] * steps[c]
        steps[r] = total / rows[r][r]
    total = 0.0
    for i in range(n):
        weights[i + 1] = steps[i]
        total += steps[i]
    weights[0] = 1.0 - total
    return 0


cdef inline int _support(const double[:, ::1] vertices, Py_ssize_t start, Py_ssize_t stop, const double* placement,
                         const double* direction, double sign) noexcept nogil:
    """The index of the vertex (rows start:stop, in their shape's frame) furthest along sign * direction
    (a world direction; the shape's ``placement`` a homogeneous 4 x 4 matrix, row-major); the first of ties."""
    cdef double local[3]
    cdef double best = 0.0, value
    cdef Py_ssize_t v, found = start
    cdef int c
    for c in range(3):
        local[c] = sign * (placement[c] * direction[0] + placement[4 + c] * direction[1]
                           + placement[8 + c] * direction[2])
    for v in range(start, stop):
        value = local[0] * vertices[v, 0] + local[1] * vertices[v, 1] + local[2] * vertices[v, 2]
        if v == start or value > best:
            best = value
            found = v
    return found


cdef inline void _world(const double* local, const double* placement, double* out) noexcept nogil:
    """A point ``local`` of a shape's frame in the world, by the shape's ``placement`` (4 x 4, row-major)."""
    cdef int c
    for c in range(3):
        out[c] = placement[4 * c] * local[0] + placement[4 * c + 1] * local[1] + placement[4 * c + 2] * local[2] \
            + placement[4 * c + 3]


cdef int _pair_distance(const double[:, ::1] vertices, const long[::1] offsets, const double[:, ::1] centers,
                        const double[:, :, ::1] placements, const double[::1] radii, long first, long second,
                        double reach, double* distance, double* a, double* b) except -1:
    """One pair's distance [m] (0 at contact, infinity once certified over ``reach``) and witness points [m]
    on the swept shapes, started from the direction between the shapes' ``centers``."""
    cdef double corral_points[16][3]
    cdef Py_ssize_t keys[16][2]
    cdef double weights[16]
    cdef double affine[16]
    cdef double point[3]
    cdef double vertex[3]
    cdef double world_a[3]
    cdef double world_b[3]
    cdef double normal[3]
    cdef const double* placement_a = &placements[first, 0, 0]
    cdef const double* placement_b = &placements[second, 0, 0]
    cdef int size, n, iteration, kept, c
    cdef Py_ssize_t i, j
    cdef double squared, step, ratio, total, smallest, span, swept = radii[first] + radii[second]
    cdef bint known
    _world(&centers[first, 0], placement_a, world_a)
    _world(&centers[second, 0], placement_b, world_b)
    for c in range(3):
        normal[c] = world_b[c] - world_a[c]
    i = _support(vertices, offsets[first], offsets[first + 1], placement_a, normal, 1.0)
    j = _support(vertices, offsets[second], offsets[second + 1], placement_b, normal, -1.0)
    _world(&vertices[i, 0], placement_a, world_a)
    _world(&vertices[j, 0], placement_b, world_b)
    for c in range(3):
        corral_points[0][c] = world_b[c] - world_a[c]
    keys[0][0], keys[0][1] = i, j
    weights[0] = 1.0
    size = 1
    for iteration in range(_ITERATIONS):
        for c in range(3):
            point[c] = 0.0
            for n in range(size):
                point[c] += weights[n] * corral_points[n][c]
        squared = _dot(point, point)
        if squared <= _GAP * _GAP:  # the hulls touch or intersect
            break
        i = _support(vertices, offsets[first], offsets[first + 1], placement_a, point, 1.0)
        j = _support(vertices, offsets[second], offsets[second + 1], placement_b, point, -1.0)
        _world(&vertices[i, 0], placement_a, world_a)
        _world(&vertices[j, 0], placement_b, world_b)
        for c in range(3):
            vertex[c] = world_b[c] - world_a[c]
        known = False
        for n in range(size):
            if keys[n][0] == i and keys[n][1] == j:
                known = True
        if _dot(vertex, point) >= (reach + swept) * sqrt(squared):  # its separating plane: beyond reach
            distance[0] = INFINITY
            return 0
        if squared - _dot(vertex, point) <= _GAP * sqrt(squared) or known or size == _CORRAL:
            break
        keys[size][0], keys[size][1] = i, j
        for c in range(3):
            corral_points[size][c] = vertex[c]
        weights[size] = 0.0
        size += 1
        while True:
            _affine_minimum(corral_points, size, affine)
            smallest = affine[0]
            for n in range(1, size):
                smallest = min(smallest, affine[n])
            if smallest > _ROUND_OFF:
                for n in range(size):
                    weights[n] = affine[n]
                break
            step = -1.0
            for n in range(size):
                if affine[n] <= _ROUND_OFF and weights[n] > affine[n]:
                    ratio = weights[n] / (weights[n] - affine[n])
                    if step < 0.0 or ratio < step:
                        step = ratio
            step = max(step, 0.0)
            total = 0.0
            kept = 0
            for n in range(size):
                weights[n] = weights[n] + step * (affine[n] - weights[n])
                if weights[n] > _ROUND_OFF:
                    total += weights[n]
                    keys[kept][0], keys[kept][1] = keys[n][0], keys[n][1]
                    weights[kept] = weights[n]
                    for c in range(3):
                        corral_points[kept][c] = corral_points[n][c]
                    kept += 1
            size = kept
            for n in range(size):
                weights[n] /= total
    for c in range(3):
        a[c] = 0.0
        b[c] = 0.0
    for n in range(size):
        _world(&vertices[keys[n][0], 0], placement_a, world_a)
        _world(&vertices[keys[n][1], 0], placement_b, world_b)
        for c in range(3):
            a[c] += weights[n] * world_a[c]
            b[c] += weights[n] * world_b[c]
    for c in range(3):
        vertex[c] = b[c] - a[c]
    span = sqrt(_dot(vertex, vertex))
    if span <= swept + _GAP:  # in contact, to round-off
        distance[0] = 0.0
        return 0
    for c in range(3):
        a[c] += radii[first] * vertex[c] / span
        b[c] -= radii[second] * vertex[c] / span
    distance[0] = span - swept if span - swept < reach else INFINITY
    return 0


def swept_distances(const double[:, ::1] vertices, const long[::1] offsets, const double[:, ::1] centers,
                    const double[:, :, :, ::1] placements, const double[::1] radii, const long[:, ::1] pairs,
                    double reach, double[:, ::1] distances, double[:, :, ::1] firsts,
                    double[:, :, ::1] seconds) -> None:
    """The distances [m] (0 at contact) and witness points [m] of swept polytopes, at N configurations.

    Shape s has the vertices ``vertices[offsets[s]:offsets[s + 1]]`` and a point ``centers[s]`` inside
    their hull (its own frame) and the swept radius ``radii[s]``; at configuration n its placement in the
    world is ``placements[n, s]`` (homogeneous 4 x 4). Pair k is the shapes ``pairs[k]``. Writes
    ``distances[n, k]`` (infinity where the distance is ``reach`` or more: the separating plane of some
    direction certifies it) and, where under ``reach``, the witness points ``firsts[n, k]``,
    ``seconds[n, k]`` (world).
    """
    cdef Py_ssize_t n, k
    for n in range(placements.shape[0]):
        for k in range(pairs.shape[0]):
            _pair_distance(vertices, offsets, centers, placements[n], radii, pairs[k, 0], pairs[k, 1], reach,
                           &distances[n, k], &firsts[n, k, 0], &seconds[n, k, 0])
