r"""Exact distances [m] between convex collision shapes, refining coal's GJK to round-off.

coal's GJK stops with a duality gap of up to a few micrometres near flat faces (two convex
hulls, a hull and a box, a sphere and a hull's face), whatever its ``gjk_tolerance`` and
``gjk_max_iterations``: its witness points then jump from vertex to vertex of the faces
between nearby configurations, and so does the distance, by that gap. A finite difference of
it over a 1e-6 rad step is noise (docs/arms.md, "Why coal's distance is refined"). On hulls of
thousands of vertices (the xArm 7's) its distance can be centimetres over. Each shape that is a
polytope swept by a sphere (the convex hull of a mesh, a box, a sphere, a capsule) is given
here by its vertices and its radius, and the distance between two of them,

.. math:: d = \min_{a \in \mathrm{conv} A,\ b \in \mathrm{conv} B} \lVert b - a \rVert - r_A - r_B,

is computed anew from coal's normal n: Wolfe's least-norm point of the Minkowski difference
{b - a} (exact to round-off in finitely many steps), whose points are met through the exact
support (the furthest vertex over all of them, not a hill climb). It is certified by the
separating plane of its own direction u, min over {b - a} of u.(b - a) <= d_true <= |b - a|:
it stops when both bounds meet within :data:`_GAP`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

_GAP = 1e-13
"""[m]: the largest gap left between the certified lower and upper bounds of a distance."""

_ROUND_OFF = 1e-13
"""Round-off under which Wolfe's algorithm treats a barycentric weight as zero."""

_ITERATIONS = 200
"""Wolfe's major cycles at most (a few are the rule: coal's normal is a close start)."""


def swept_polytope(geometry: object) -> tuple[np.ndarray, float] | None:
    """The vertices (k, 3) [m] in the shape's frame and the swept radius [m], or None for a shape that is not one."""
    hppfcl = pin.hppfcl
    swept = geometry.getSweptSphereRadius() if hasattr(geometry, "getSweptSphereRadius") else 0.0
    if isinstance(geometry, hppfcl.ConvexBase):
        return np.array(geometry.points(), dtype=float).reshape(-1, 3), swept
    if isinstance(geometry, hppfcl.Box):
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        return corners * np.asarray(geometry.halfSide), swept
    if isinstance(geometry, hppfcl.Sphere):
        return np.zeros((1, 3)), geometry.radius + swept
    if isinstance(geometry, hppfcl.Capsule):
        return np.array([[0.0, 0.0, -geometry.halfLength], [0.0, 0.0, geometry.halfLength]]), geometry.radius + swept
    return None


def _dot(a: list[float], b: list[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _affine_minimum(points: list[list[float]]) -> list[float]:
    """Weights (summing to 1) of the point of least norm on the affine hull of a few ``points`` (3-lists).

    The normal equations of p0 + sum t_i (p_i - p0) by Gauss elimination in plain floats (a
    corral holds at most four points: numpy's per-call cost would dominate); least squares if
    the points are affinely dependent.
    """
    if len(points) == 1:
        return [1.0]
    origin = points[0]
    edges = [[p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]] for p in points[1:]]
    n = len(edges)
    system = [[_dot(a, b) for b in edges] + [-_dot(a, origin)] for a in edges]
    size = max(system[i][i] for i in range(n))
    rows = [row[:] for row in system]
    for column in range(n):
        pivot = max(range(column, n), key=lambda r: abs(rows[r][column]))
        if abs(rows[pivot][column]) <= 1e-12 * size:  # affinely dependent: any least-norm point will do
            matrix = np.array(system)
            steps = np.linalg.lstsq(matrix[:, :n], matrix[:, n], rcond=None)[0].tolist()
            return [1.0 - sum(steps)] + steps
        rows[column], rows[pivot] = rows[pivot], rows[column]
        for r in range(column + 1, n):
            factor = rows[r][column] / rows[column][column]
            rows[r] = [x - factor * y for x, y in zip(rows[r], rows[column])]
    steps = [0.0] * n
    for r in range(n - 1, -1, -1):
        steps[r] = (rows[r][n] - sum(rows[r][c] * steps[c] for c in range(r + 1, n))) / rows[r][r]
    return [1.0 - sum(steps)] + steps


def polytope_distance(first: np.ndarray, second: np.ndarray,
                      normal: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """The distance [m] between the hulls of two point sets (k, 3), (l, 3) in one frame, and its witness points.

    Wolfe's least-norm point of their Minkowski difference D = {b - a}, its points met through
    the exact support of D (the vertex of each set furthest along a direction, over all
    vertices), started from ``normal``, a guess of the direction from the first to the second
    (coal's). Stops when the separating plane of the current point certifies the distance
    within :data:`_GAP` (or when no point of D improves it: round-off).
    """
    def support(x: list[float]) -> tuple[tuple[int, int], list[float]]:
        """The point of D least along x, and its vertices' indices."""
        direction = np.asarray(x)
        i, j = int(np.argmax(first @ direction)), int(np.argmin(second @ direction))
        return (i, j), (second[j] - first[i]).tolist()

    key, vertex = support(list(np.asarray(normal, dtype=float)))
    corral, vertices, weights = [key], [vertex], [1.0]
    for _ in range(_ITERATIONS):
        point = [sum(w * v[axis] for w, v in zip(weights, vertices)) for axis in range(3)]
        squared = _dot(point, point)
        if squared <= _GAP * _GAP:  # the hulls touch or intersect
            break
        key, vertex = support(point)
        if squared - _dot(vertex, point) <= _GAP * squared ** 0.5 or key in corral:
            break
        corral.append(key)
        vertices.append(vertex)
        weights.append(0.0)
        while True:
            affine = _affine_minimum(vertices)
            if min(affine) > _ROUND_OFF:
                weights = affine
                break
            step = min(w / (w - a) for w, a in zip(weights, affine) if a <= _ROUND_OFF and w > a)
            weights = [w + step * (a - w) for w, a in zip(weights, affine)]
            kept = [n for n, w in enumerate(weights) if w > _ROUND_OFF]
            total = sum(weights[n] for n in kept)
            corral, vertices = [corral[n] for n in kept], [vertices[n] for n in kept]
            weights = [weights[n] / total for n in kept]
    a = sum(w * first[i] for w, (i, _) in zip(weights, corral))
    b = sum(w * second[j] for w, (_, j) in zip(weights, corral))
    return float(np.linalg.norm(b - a)), a, b
