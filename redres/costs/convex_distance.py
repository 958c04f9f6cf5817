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

is computed from the direction between the shapes' centres: Wolfe's least-norm point of the Minkowski difference
{b - a} (exact to round-off in finitely many steps), whose points are met through the exact
support (the furthest vertex over all of them, not a hill climb). It is certified by the
separating plane of its own direction u, min over {b - a} of u.(b - a) <= d_true <= |b - a|:
it stops when both bounds meet within 1e-13 m, or as soon as the lower bound of some direction
is over the distance of interest. The iterations run compiled, all the pairs at N configurations in
one call (:mod:`.distance_kernels`); coal is not called for these pairs.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .distance_kernels import swept_distances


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


class SweptPolytopes:
    """The swept polytopes of a list of geometries, packed for :func:`.distance_kernels.swept_distances`.

    Args:
        geometries: coal's shapes; those that are not swept polytopes are None in :attr:`shapes`.
    """

    def __init__(self, geometries: list[object]):
        self.shapes = [swept_polytope(geometry) for geometry in geometries]
        """Per geometry: its vertices (k, 3) [m] in its own frame and its swept radius [m], or None."""
        packed = [shape if shape is not None else (np.empty((0, 3)), 0.0) for shape in self.shapes]
        self._vertices = np.ascontiguousarray(np.vstack([vertices for vertices, _ in packed]), dtype=float)
        self._offsets = np.cumsum([0] + [len(vertices) for vertices, _ in packed]).astype(np.int_)
        self._radii = np.array([radius for _, radius in packed], dtype=float)
        self._centers = np.array([vertices.mean(axis=0) if len(vertices) else np.zeros(3) for vertices, _ in packed])

    def distances(self, placements: np.ndarray, pairs: np.ndarray,
                  reach: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The distances [m] (0 at contact, infinity from ``reach`` [m] on) of ``pairs`` (m, 2) of geometries
        (swept polytopes) at N configurations, their placements in the world ``placements`` (N, G, 4, 4)
        (homogeneous), and their witness points (N, m, 3) [m]; distances (N, m)."""
        shape = (len(placements), len(pairs))
        distances, firsts, seconds = np.empty(shape), np.empty(shape + (3,)), np.empty(shape + (3,))
        swept_distances(self._vertices, self._offsets, self._centers, np.ascontiguousarray(placements, dtype=float),
                        self._radii, pairs, reach, distances, firsts, seconds)
        return distances, firsts, seconds
