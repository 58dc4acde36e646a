"""Exact 2D ray casting and line of sight, compiled with numba (docs/design.md#sensing).

Every ray is intersected analytically with rotated rectangles (slab test in the box's own
frame) and with circles (the quadratic's near root). Spatial culling keeps, for each ray
origin, only the shapes whose exact distance to it is within the maximum range, so a ray
tests a handful of shapes instead of the whole map. Single-threaded, ``cache=True``.

Convention shared with Bullet's ``rayTest``: a shape that contains the ray origin is
ignored (the ray leaves it unreported). The rollouts rely on it to pass every robot's disc
as ``extra_circles`` without the scanning robot seeing itself.

The ``fast`` lidar (:mod:`giwt.sensing.lidar.fast`), the goal observation
(:mod:`giwt.sensing.goals`) and the teammate links (:mod:`giwt.sensing.neighbours`) all
cast through these kernels.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Columns of a prepared box row: centre, rotation and half extents.
_CX, _CY, _COS, _SIN, _HX, _HY = range(6)


def prepare_boxes(boxes: np.ndarray) -> np.ndarray:
    """Boxes (N, 5) [cx, cy, sx, sy, yaw] -> (N, 6) [cx, cy, cos yaw, sin yaw, sx/2, sy/2]."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 5)
    out = np.empty((boxes.shape[0], 6), dtype=np.float64)
    out[:, 0:2] = boxes[:, 0:2]
    out[:, 2] = np.cos(boxes[:, 4])
    out[:, 3] = np.sin(boxes[:, 4])
    out[:, 4:6] = 0.5 * boxes[:, 2:4]
    return out


@njit(cache=True)
def cull_shapes(x, y, boxes, circles, max_range, bl, cl):  # pragma: no cover - compiled
    """Shapes within ``max_range`` of (x, y) and not containing it, in ray-ready form.

    Fills bl[:m] with [lx, ly, cos, sin, hx, hy] (origin in the box frame) and cl[:k] with
    [ox, oy, |o|^2 - r^2] (origin relative to the centre); returns (m, k).
    """
    r2 = max_range * max_range
    m = 0
    for j in range(boxes.shape[0]):
        c = boxes[j, 2]
        s = boxes[j, 3]
        dx = x - boxes[j, 0]
        dy = y - boxes[j, 1]
        lx = c * dx + s * dy
        ly = -s * dx + c * dy
        hx = boxes[j, 4]
        hy = boxes[j, 5]
        ex = abs(lx) - hx
        ey = abs(ly) - hy
        if ex < 0.0 and ey < 0.0:
            continue  # origin inside: ignored, as Bullet does
        ex = max(ex, 0.0)
        ey = max(ey, 0.0)
        if ex * ex + ey * ey <= r2:
            bl[m, 0] = lx
            bl[m, 1] = ly
            bl[m, 2] = c
            bl[m, 3] = s
            bl[m, 4] = hx
            bl[m, 5] = hy
            m += 1
    k = 0
    for j in range(circles.shape[0]):
        ox = x - circles[j, 0]
        oy = y - circles[j, 1]
        r = circles[j, 2]
        d2 = ox * ox + oy * oy
        if d2 < r * r:
            continue  # origin inside: ignored
        d = math.sqrt(d2) - r
        if d <= max_range:
            cl[k, 0] = ox
            cl[k, 1] = oy
            cl[k, 2] = d2 - r * r
            k += 1
    return m, k


@njit(cache=True)
def first_hit(dx, dy, bl, m, cl, k, max_range):  # pragma: no cover - compiled
    """Distance along the unit direction (dx, dy) to the first culled shape, inf if none
    within ``max_range``.
    """
    best = max_range
    hit = False
    for j in range(m):
        lx = bl[j, 0]
        ly = bl[j, 1]
        c = bl[j, 2]
        s = bl[j, 3]
        hx = bl[j, 4]
        hy = bl[j, 5]
        ddx = c * dx + s * dy
        ddy = -s * dx + c * dy
        tmin = 0.0
        tmax = best
        if ddx != 0.0:
            inv = 1.0 / ddx
            t1 = (-hx - lx) * inv
            t2 = (hx - lx) * inv
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > tmin:
                tmin = t1
            if t2 < tmax:
                tmax = t2
        elif abs(lx) > hx:
            continue
        if tmin > tmax:
            continue
        if ddy != 0.0:
            inv = 1.0 / ddy
            t1 = (-hy - ly) * inv
            t2 = (hy - ly) * inv
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > tmin:
                tmin = t1
            if t2 < tmax:
                tmax = t2
        elif abs(ly) > hy:
            continue
        if tmin <= tmax:
            best = tmin
            hit = True
    for j in range(k):
        ox = cl[j, 0]
        oy = cl[j, 1]
        b = ox * dx + oy * dy
        if b >= 0.0:
            continue  # moving away from the centre, origin outside
        disc = b * b - cl[j, 2]
        if disc < 0.0:
            continue
        t = -b - math.sqrt(disc)
        if t <= best:
            best = t
            hit = True
    if hit:
        return best
    return np.inf


@njit(cache=True)
def cast_one(x, y, angle, boxes, circles, max_range, bl, cl):  # pragma: no cover - compiled
    """Distance from (x, y) along ``angle`` to the first hit (+inf for none within
    max_range); ``bl`` and ``cl`` are the scratch rows of :func:`cull_shapes`.
    """
    m, k = cull_shapes(x, y, boxes, circles, max_range, bl, cl)
    return first_hit(math.cos(angle), math.sin(angle), bl, m, cl, k, max_range)


@njit(cache=True)
def _cast_kernel(origins, angles, boxes, circles, max_range, out):  # pragma: no cover
    """Fill out (N,) with one ray per origin along its angle."""
    bl = np.empty((boxes.shape[0], 6))
    cl = np.empty((circles.shape[0], 3))
    for i in range(origins.shape[0]):
        out[i] = cast_one(
            origins[i, 0], origins[i, 1], angles[i], boxes, circles, max_range, bl, cl
        )


@njit(cache=True)
def segment_blocked(  # pragma: no cover - compiled
    px: float,
    py: float,
    qx: float,
    qy: float,
    boxes: np.ndarray,
    circles: np.ndarray,
    bl: np.ndarray,
    cl: np.ndarray,
) -> bool:
    """Whether a shape cuts segment p -> q, tested from both ends (an end inside one blocks)."""
    dx = qx - px
    dy = qy - py
    length = math.sqrt(dx * dx + dy * dy)
    if length == 0.0:
        return False
    ux = dx / length
    uy = dy / length
    m, k = cull_shapes(px, py, boxes, circles, length, bl, cl)
    if first_hit(ux, uy, bl, m, cl, k, length) < length:
        return True
    m, k = cull_shapes(qx, qy, boxes, circles, length, bl, cl)
    return first_hit(-ux, -uy, bl, m, cl, k, length) < length


@njit(cache=True)
def _los_kernel(positions, boxes, circles, max_range, out):  # pragma: no cover - compiled
    """Fill the symmetric (N, N) bool line-of-sight matrix for pairs within max_range."""
    bl = np.empty((boxes.shape[0], 6))
    cl = np.empty((circles.shape[0], 3))
    n = positions.shape[0]
    r2 = max_range * max_range
    for i in range(n):
        out[i, i] = True
        for j in range(i + 1, n):
            dx = positions[j, 0] - positions[i, 0]
            dy = positions[j, 1] - positions[i, 1]
            if dx * dx + dy * dy > r2:
                continue
            ok = not segment_blocked(
                positions[i, 0],
                positions[i, 1],
                positions[j, 0],
                positions[j, 1],
                boxes,
                circles,
                bl,
                cl,
            )
            out[i, j] = ok
            out[j, i] = ok


def _prepare(geometry) -> tuple[np.ndarray, np.ndarray]:
    boxes, circles = geometry
    circles = np.ascontiguousarray(np.asarray(circles, dtype=np.float64).reshape(-1, 3))
    return prepare_boxes(boxes), circles


class StaticGeometry(tuple):
    """A static scene's (boxes (B, 5), circles (C, 3)), read-only, with the kernels' form
    computed once: a rollout casts against the same obstacles every tick.

    It is the plain geometry tuple to every caller (``boxes, circles = geometry``);
    :func:`prepared_geometry` returns the stored form instead of redoing it.
    """

    def __new__(cls, boxes: np.ndarray, circles: np.ndarray) -> StaticGeometry:
        """Freeze ``(boxes, circles)`` as read-only arrays and attach their kernel form."""
        boxes = np.array(boxes, dtype=np.float64).reshape(-1, 5)
        circles = np.array(circles, dtype=np.float64).reshape(-1, 3)
        for a in (boxes, circles):
            a.setflags(write=False)
        self = super().__new__(cls, (boxes, circles))
        self.prepared = _prepare(self)
        for a in self.prepared:
            a.setflags(write=False)
        return self


def prepared_geometry(geometry) -> tuple[np.ndarray, np.ndarray]:
    """(boxes, circles) -> (prepared boxes (B, 6), contiguous circles (C, 3)) for the kernels
    (computed once for a :class:`StaticGeometry`).
    """
    if isinstance(geometry, StaticGeometry):
        return geometry.prepared
    return _prepare(geometry)


def cast_rays(
    geometry, origins: np.ndarray, angles: np.ndarray, max_range: float = np.inf
) -> np.ndarray:
    """Exact 2D ray casting, one ray per origin.

    Args:
        geometry: (boxes (B, 5) [cx, cy, sx, sy, yaw], circles (C, 3) [cx, cy, r]), as
            returned by ``Scene.geometry(wall_thickness=...)``.
        origins: (N, 2) ray origins [m].
        angles: (N,) world ray angles [rad].
        max_range: returns farther than this [m] count as no hit.

    Returns:
        (N,) float64 distances [m] to the first hit, +inf for no hit.
    """
    boxes, circles = prepared_geometry(geometry)
    origins = np.ascontiguousarray(np.asarray(origins, dtype=np.float64).reshape(-1, 2))
    angles = np.ascontiguousarray(np.asarray(angles, dtype=np.float64).reshape(-1))
    if angles.shape[0] != origins.shape[0]:
        raise ValueError(f"origins {origins.shape} and angles {angles.shape} differ in length")
    out = np.empty(origins.shape[0], dtype=np.float64)
    _cast_kernel(origins, angles, boxes, circles, float(max_range), out)
    return out


def line_of_sight(geometry, p, q) -> bool:
    """True when the segment p -> q [m] is not cut by any obstacle or wall.

    Symmetric: an end point inside an obstacle is not in sight of anything else.
    """
    boxes, circles = prepared_geometry(geometry)
    bl = np.empty((boxes.shape[0], 6))
    cl = np.empty((circles.shape[0], 3))
    return not segment_blocked(
        float(p[0]), float(p[1]), float(q[0]), float(q[1]), boxes, circles, bl, cl
    )


def los_matrix(geometry, positions: np.ndarray, max_range: float | None = None) -> np.ndarray:
    """Pairwise line of sight.

    Args:
        geometry: the scene geometry tuple (boxes, circles).
        positions: (N, 2) points [m].
        max_range: pairs farther apart than this [m] are not tested and read False
            (None tests every pair).

    Returns:
        (N, N) bool, symmetric, diagonal True.
    """
    boxes, circles = prepared_geometry(geometry)
    positions = np.ascontiguousarray(np.asarray(positions, dtype=np.float64).reshape(-1, 2))
    out = np.zeros((positions.shape[0], positions.shape[0]), dtype=np.bool_)
    _los_kernel(positions, boxes, circles, np.inf if max_range is None else float(max_range), out)
    return out
