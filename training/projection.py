"""Spherical projection of a point list into a range image (the paper's / reference loader's).

row = floor((1 - (pitch + |fov_down|) / fov) * H), col = floor(0.5 * (1 - atan2(y, x) / pi) * W),
both clamped into the image; points are drawn farthest first so the nearest point of a pixel
wins. Empty pixels are 0 in every output channel (the network's convention), not -1.
"""

from __future__ import annotations

from typing import Dict, Optional, Sequence

import numpy as np


def project(points: np.ndarray, height: int = 64, width: int = 2048,
            fov_up_deg: float = 3.0, fov_down_deg: float = -25.0,
            ring_elevations_deg: Optional[Sequence[float]] = None,
            ring_origin_height_m: float = 0.0) -> Dict[str, np.ndarray]:
    """points: [N, >=3] (x, y, z, ...) in metres. Returns float32 [H, W] 'range', 'x', 'y', 'z',
    bool 'mask', and int64 [N] 'row', 'col' (pixel of each input point; -1 for dropped points);
    with a fourth column (intensity) also float32 [H, W] 'intensity' of the point that won
    each pixel (0 where empty).

    With `ring_elevations_deg` (the sensor's rings, descending, at most `height` of them) the
    rows are the rings instead of a uniform field of view: a point goes to the ring nearest to
    its elevation seen from `ring_origin_height_m` above the origin, as the C++
    `SphericalProjector` does with a ring table (`eval --rings`); rows below the last ring stay
    empty.

    Points with non-finite coordinates or zero range are dropped. Equal ranges keep the input
    order (stable sort), so the result is deterministic.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise ValueError(f"points must be [N, >=3], got {pts.shape}")
    if height <= 0 or width <= 0:
        raise ValueError(f"image size must be positive, got {height}x{width}")
    fov_up = fov_up_deg / 180.0 * np.pi
    fov_down = fov_down_deg / 180.0 * np.pi
    fov = abs(fov_down) + abs(fov_up)
    if fov <= 0:
        raise ValueError("field of view must be non-zero")
    xyz = pts[:, :3]
    depth = np.linalg.norm(xyz, 2, axis=1)
    ok = np.isfinite(xyz).all(axis=1) & (depth > 0)

    row_all = np.full(len(pts), -1, dtype=np.int64)
    col_all = np.full(len(pts), -1, dtype=np.int64)
    idx = np.nonzero(ok)[0]
    d = depth[idx]
    yaw = -np.arctan2(xyz[idx, 1], xyz[idx, 0])
    pitch = np.arcsin(np.clip(xyz[idx, 2] / d, -1.0, 1.0))
    col = np.floor(0.5 * (yaw / np.pi + 1.0) * width)
    if ring_elevations_deg is not None:
        rings = np.asarray(ring_elevations_deg, dtype=np.float64)
        if rings.size < 1 or rings.size > height or np.any(np.diff(rings) >= 0):
            raise ValueError(f"ring table: {rings.size} elevations for {height} rows, "
                             "expected 1..rows, strictly descending")
        elevation = np.arctan2(xyz[idx, 2] - ring_origin_height_m, np.hypot(xyz[idx, 0], xyz[idx, 1]))
        # float32 boundaries and comparison, as the C++ projector computes them
        boundaries = (0.5 * (rings[:-1] + rings[1:]) / 180.0 * np.pi).astype(np.float32)
        row = np.count_nonzero(boundaries[None, :] >= elevation.astype(np.float32)[:, None], axis=1)
    else:
        row = np.floor((1.0 - (pitch + abs(fov_down)) / fov) * height)
    col = np.clip(col, 0, width - 1).astype(np.int64)
    row = np.clip(row, 0, height - 1).astype(np.int64)
    row_all[idx] = row
    col_all[idx] = col

    order = np.argsort(-d, kind="stable")
    out = {k: np.zeros((height, width), dtype=np.float32) for k in ("range", "x", "y", "z")}
    r_o, c_o, i_o = row[order], col[order], idx[order]
    # Drawing farthest first means the last point of each pixel wins; numpy does not promise
    # an order for repeated fancy-index writes, so pick that last point explicitly.
    pix = (r_o * width + c_o)[::-1]
    _, first_in_reversed = np.unique(pix, return_index=True)
    keep = len(pix) - 1 - first_in_reversed
    r_o, c_o, i_o = r_o[keep], c_o[keep], i_o[keep]
    out["range"][r_o, c_o] = depth[i_o]
    out["x"][r_o, c_o] = xyz[i_o, 0]
    out["y"][r_o, c_o] = xyz[i_o, 1]
    out["z"][r_o, c_o] = xyz[i_o, 2]
    if pts.shape[1] >= 4:
        out["intensity"] = np.zeros((height, width), dtype=np.float32)
        out["intensity"][r_o, c_o] = pts[i_o, 3]
    out["mask"] = out["range"] > 0
    out["row"] = row_all
    out["col"] = col_all
    return out


def load_snowykitti_scan(path: str) -> np.ndarray:
    """Reads a SnowyKITTI .bin (float32 x, y, z, intensity rows); drops the all -1 empty slots."""
    scan = np.fromfile(path, dtype="<f4")
    if scan.size % 4:
        raise ValueError(f"{path}: size is not a multiple of 16 bytes")
    scan = scan.reshape(-1, 4)
    empty = np.all(scan == -1.0, axis=1)
    return scan[~empty]
