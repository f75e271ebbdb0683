"""Path candidates: the Delaunay triangulation of the cones and the crossings of its edges.

A path through the track is a walk from triangle to triangle; each step leaves a triangle
through one of its edges, whose midpoint is a point of the path. This module tabulates every
such directed crossing (triangle ``t``, local edge ``k``: the edge opposite the triangle's
``k``-th vertex) with what the search needs: the edge's midpoint and length, which cone lies on
the left and which on the right of the direction of travel, and the triangle beyond.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay, QhullError

from fsai.planning.config import PathConfig


@dataclass
class Crossings:
    """The directed edge crossings of a triangulation, indexed by ``j = 3 * t + k``.

    Attributes
    ----------
    points
        (n, 2) cone positions (m).
    classes
        (n,) cone classes.
    edge_id
        (3T,) an id shared by the two crossings of one edge.
    mid
        (3T, 2) edge midpoints (m).
    length
        (3T,) edge lengths (m).
    left, right
        (3T,) the cones on the left and right of the direction of travel when leaving the
        triangle through the edge (swap them when entering it).
    crossable
        (3T,) whether the edge's length is in the configured window.
    next_tri
        (3T,) the triangle beyond the edge, -1 on the convex hull.
    next_k
        (3T,) the local index of the same edge in ``next_tri``, -1 on the hull.
    """

    points: np.ndarray
    classes: np.ndarray
    edge_id: np.ndarray
    mid: np.ndarray
    length: np.ndarray
    left: np.ndarray
    right: np.ndarray
    crossable: np.ndarray
    next_tri: np.ndarray
    next_k: np.ndarray
    opposite: np.ndarray  # (3T,) the triangle's vertex opposite the edge (behind when leaving)

    @property
    def n_triangles(self) -> int:
        return len(self.next_tri) // 3


def triangulate(points: np.ndarray, classes: np.ndarray, config: PathConfig) -> Crossings | None:
    """Triangulate the cones and tabulate the crossings of the edges.

    Parameters
    ----------
    points
        (n, 2) finite cone positions (m).
    classes
        (n,) cone classes.
    config
        The edge length window.

    Returns
    -------
    Crossings or None
        None with fewer than 3 cones or when they are all on one line.
    """
    if len(points) < 3:
        return None
    try:
        tri = Delaunay(points)
    except (QhullError, ValueError):
        return None
    simp = tri.simplices
    nb = tri.neighbors
    n_t = len(simp)
    if n_t == 0:
        return None
    k = np.tile(np.arange(3), n_t)
    t = np.repeat(np.arange(n_t), 3)
    a = simp[t, (k + 1) % 3]
    b = simp[t, (k + 2) % 3]
    w = simp[t, k]
    pa, pb, pw = points[a], points[b], points[w]
    ab = pb - pa
    # Leaving the triangle, its opposite vertex w is behind: w on the left of a->b means that
    # a->b points to the left of travel, so b is the left cone.
    behind_left = ab[:, 0] * (pw[:, 1] - pa[:, 1]) - ab[:, 1] * (pw[:, 0] - pa[:, 0]) > 0
    left = np.where(behind_left, b, a)
    right = np.where(behind_left, a, b)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    _, edge_id = np.unique(lo * len(points) + hi, return_inverse=True)
    length = np.hypot(ab[:, 0], ab[:, 1])
    crossable = (length >= config.min_edge_length_m) & (length <= config.max_edge_length_m)
    next_tri = nb[t, k]
    next_k = np.full(3 * n_t, -1)
    inner = next_tri >= 0
    next_k[inner] = np.argmax(nb[next_tri[inner]] == t[inner, None], axis=1)
    return Crossings(
        points=points,
        classes=classes,
        edge_id=edge_id.ravel(),
        mid=0.5 * (pa + pb),
        length=length,
        left=left,
        right=right,
        crossable=crossable,
        next_tri=next_tri,
        next_k=next_k,
        opposite=w,
    )
