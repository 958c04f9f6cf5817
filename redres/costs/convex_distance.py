r"""Exact distances [m] between convex collision shapes, refining coal's GJK to round-off.

coal's GJK stops with a duality gap of up to a few micrometres near flat faces (two convex
hulls, a hull and a box, a sphere and a hull's face), whatever its ``gjk_tolerance`` and
``gjk_max_iterations``: its witness points then jump from vertex to vertex of the faces
between nearby configurations, and so does the distance, by that gap. A finite difference of
it over a 1e-6 rad step is noise (docs/arms.md, "Why coal's distance is refined"). Each shape
that is a polytope swept by a sphere (the convex hull of a mesh, a box, a sphere, a capsule) is
given here by its vertices and its radius, and the distance between two of them,

.. math:: d = \min_{a \in \mathrm{conv} A,\ b \in \mathrm{conv} B} \lVert b - a \rVert - r_A - r_B,

is refined from coal's normal n: the vertices of A within :data:`_BAND` of A's support plane
along n and those of B within it along -n, then the nearest points of their hulls (Wolfe's
least-norm point of their Minkowski difference, exact to round-off in finitely many steps).
The result is certified by the separating planes of its own direction u,
min_b u.b - max_a u.a <= d_true <= |b - a|; the band widens until both bounds meet within
:data:`_GAP`, and the whole vertex sets are used if they never do.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

_BAND = 1e-5
"""[m]: vertices this close to a support plane along coal's normal enter the first nearest-point problem."""

_GAP = 1e-13
"""[m]: the largest gap left between the certified lower and upper bounds of a distance."""

_ROUND_OFF = 1e-13
"""Relative round-off under which Wolfe's algorithm treats a weight or a gain as zero."""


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


def _affine_minimum(points: np.ndarray) -> np.ndarray:
    """Weights (summing to 1) of the point of least norm on the affine hull of ``points`` (s, 3)."""
    if len(points) == 1:
        return np.ones(1)
    edges = (points[1:] - points[0]).T  # (3, s - 1): the hull's points are p0 + edges @ t
    normal = edges.T @ edges
    right = -edges.T @ points[0]
    try:
        steps = np.linalg.solve(normal, right)
    except np.linalg.LinAlgError:  # affinely dependent points: any least-norm point will do
        steps = np.linalg.lstsq(normal, right, rcond=None)[0]
    return np.concatenate([[1.0 - steps.sum()], steps])


def min_norm_point(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The point of least norm of the hull of ``points`` (m, 3) [m], and its weights on them (m,).

    Wolfe's algorithm (1976): a corral of points whose affine minimum lies inside their hull,
    grown by the point most opposed to the current one until none is (optimality to round-off),
    shrunk along the segment to the affine minimum when that leaves the hull.
    """
    scale = max(float(np.max(np.abs(points))), 1e-300)
    corral = [int(np.argmin(np.einsum("ij,ij->i", points, points)))]
    weights = np.array([1.0])
    for _ in range(4 * len(points) + 20):
        point = weights @ points[corral]
        entering = int(np.argmin(points @ point))
        if point @ point - points[entering] @ point <= _ROUND_OFF * scale * scale or entering in corral:
            break
        corral.append(entering)
        weights = np.concatenate([weights, [0.0]])
        while True:
            affine = _affine_minimum(points[corral])
            if np.all(affine > _ROUND_OFF):
                weights = affine
                break
            leaving = affine <= _ROUND_OFF
            step = np.min(weights[leaving] / (weights[leaving] - affine[leaving]))
            weights = weights + step * (affine - weights)
            keep = weights > _ROUND_OFF
            corral = [index for index, kept in zip(corral, keep) if kept]
            weights = weights[keep] / weights[keep].sum()
    full = np.zeros(len(points))
    full[corral] = weights
    return full @ points, full


def nearest_points(first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest points [m] of the hulls of two point sets (k, 3) and (l, 3).

    The least-norm point of their Minkowski difference {b - a}, split back onto the two sets.
    """
    differences = (second[None, :, :] - first[:, None, :]).reshape(-1, 3)
    _, weights = min_norm_point(differences)
    weights = weights.reshape(len(first), len(second))
    return weights.sum(axis=1) @ first, weights.sum(axis=0) @ second


def polytope_distance(first: np.ndarray, second: np.ndarray,
                      normal: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """The distance [m] between the hulls of two point sets (k, 3), (l, 3) in one frame, and its witness points.

    ``normal`` is a guess of the direction from the first to the second (coal's). The distance
    is within :data:`_GAP` of the exact one (certified by the separating planes).
    """
    band, direction = _BAND, np.asarray(normal, dtype=float)
    while True:
        along_first, along_second = first @ direction, second @ direction
        near_first = first[along_first >= along_first.max() - band]
        near_second = second[along_second <= along_second.min() + band]
        a, b = nearest_points(near_first, near_second)
        distance = float(np.linalg.norm(b - a))
        if distance <= _GAP:  # the hulls touch or intersect
            return distance, a, b
        direction = (b - a) / distance
        lower = (second @ direction).min() - (first @ direction).max()
        if distance - lower <= _GAP or (len(near_first) == len(first) and len(near_second) == len(second)):
            return distance, a, b
        band *= 100.0
