"""Local-map rasteriser: a scan drawn as a two-channel image in a chosen frame.

See docs/design.md#sensing.

The image is ``size`` x ``size`` pixels of ``resolution`` metres, centred on the scanning
robot (pixel [size // 2, size // 2]). Its axes are those of the frame rotated by
``frame_yaw``, the deciding robot's goal direction: the column index grows along +x_frame
(toward the goal) and the row index along +y_frame (to its left). Pixel (r, c) covers the
frame point x = (c - size // 2) res, y = (r - size // 2) res at its centre. The scan is
rasterised directly in that frame, so no image rotation (and no resampling) is needed.

Channel 0 (occupied) marks the pixels of the end points of beams that hit (a finite range
<= r_fov). Channel 1 (observed free) marks the pixels crossed by a beam before its hit, or
up to r_fov for a beam with no return; each beam is sampled at steps of at most res / 2,
and a pixel holding a hit point is occupied, not free. NaN ranges (invalid readings in
REP 117) are skipped. Values are 0 or 1, uint8.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _pixel(px, py, res, half):  # pragma: no cover - compiled
    return int(math.floor(py / res + 0.5)) + half, int(math.floor(px / res + 0.5)) + half


@njit(cache=True)
def _raster(ranges, rot, r_fov, res, out):  # pragma: no cover - compiled
    """Draw one scan into out (2, size, size); beam k at frame angle rot - pi + 2 pi k / B."""
    nb = ranges.shape[0]
    size = out.shape[1]
    half = size // 2
    inc = 2.0 * math.pi / nb
    step_max = 0.5 * res
    for k in range(nb):
        r = ranges[k]
        if math.isnan(r):
            continue
        phi = rot - math.pi + inc * k
        c = math.cos(phi)
        s = math.sin(phi)
        hit = r <= r_fov
        end = r if hit else r_fov
        if end < 0.0:
            continue
        n = int(math.ceil(end / step_max))
        step = end / n if n > 0 else 0.0
        last = n if hit else n + 1  # a no-return beam is free up to r_fov inclusive
        for j in range(last):
            t = j * step
            row, col = _pixel(t * c, t * s, res, half)
            if 0 <= row < size and 0 <= col < size:
                out[1, row, col] = 1
        if hit:
            row, col = _pixel(end * c, end * s, res, half)
            if 0 <= row < size and 0 <= col < size:
                out[0, row, col] = 1
    for row in range(size):
        for col in range(size):
            if out[0, row, col]:
                out[1, row, col] = 0


@njit(cache=True)
def _raster_many(ranges, rots, r_fov, res, out):  # pragma: no cover - compiled
    for i in range(ranges.shape[0]):
        _raster(ranges[i], rots[i], r_fov, res, out[i])


def _map_params(r_fov, size, resolution):
    if int(size) != size or size < 1:
        raise ValueError(f"local map size={size!r}: must be a positive integer")
    if not resolution > 0:
        raise ValueError(f"local map resolution={resolution!r}: must be > 0 [m]")
    if not r_fov > 0:
        raise ValueError(f"local map r_fov={r_fov!r}: must be > 0 [m]")
    return float(r_fov), int(size), float(resolution)


def local_map(
    ranges: np.ndarray, yaw: float, frame_yaw: float, r_fov: float, size: int, resolution: float
) -> np.ndarray:
    """Rasterise one scan into the (occupied, free) local map (see the module docstring).

    Args:
        ranges: (beams,) scan [m], +inf for no return.
        yaw: heading at which the scan was taken [rad] (beam k at yaw - pi + 2 pi k / beams).
        frame_yaw: direction of the image's +x axis [rad] (the deciding robot's goal).
        r_fov: sensing range [m]; longer finite ranges count as no return.
        size: pixels per side (odd, so that the robot sits on the centre pixel).
        resolution: pixel size [m].

    Returns:
        (2, size, size) uint8 in {0, 1}: channel 0 occupied, channel 1 observed free.
    """
    r_fov, size, resolution = _map_params(r_fov, size, resolution)
    ranges = np.ascontiguousarray(np.asarray(ranges, dtype=np.float64).reshape(-1))
    out = np.zeros((2, size, size), dtype=np.uint8)
    _raster(ranges, float(yaw) - float(frame_yaw), r_fov, resolution, out)
    return out


def local_maps(
    ranges: np.ndarray, yaws: np.ndarray, frame_yaw, r_fov: float, size: int, resolution: float
) -> np.ndarray:
    """Batched :func:`local_map`: every scan in the same frame orientation (docs/design.md#sensing).

    Args:
        ranges: (N, beams) scans [m].
        yaws: (N,) headings at which they were taken [rad].
        frame_yaw: the frame direction [rad], a scalar shared by all maps (the deciding
            robot's goal direction) or one per map (N,).
        r_fov: sensing range [m].
        size: pixels per side.
        resolution: pixel size [m].

    Returns:
        (N, 2, size, size) uint8.
    """
    r_fov, size, resolution = _map_params(r_fov, size, resolution)
    ranges = np.ascontiguousarray(np.asarray(ranges, dtype=np.float64))
    if ranges.ndim != 2:
        raise ValueError(f"ranges must have shape (N, beams), got {ranges.shape}")
    n = ranges.shape[0]
    yaws = np.broadcast_to(np.asarray(yaws, dtype=np.float64), (n,))
    rots = np.ascontiguousarray(yaws - np.broadcast_to(np.asarray(frame_yaw, np.float64), (n,)))
    out = np.zeros((n, 2, size, size), dtype=np.uint8)
    _raster_many(ranges, rots, r_fov, resolution, out)
    return out
