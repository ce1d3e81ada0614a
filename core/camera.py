"""The pinhole camera, exactly as DESIGN.md fixes it ("Camera"), and its primary rays.

Forward ``f = normalize(look_at - position)``, right ``r = normalize(f × up)``, true up
``w = r × f``. Pixel (i, j), column i from the left and row j from the top, looks along
``normalize(f + a·(2(i + x)/W - 1)·tan(fov/2)·r + (1 - 2(j + y)/H)·tan(fov/2)·w)`` with
``a = W/H`` and the sample offset (x, y) = (0.5, 0.5) for one sample per pixel. With
``samples > 1`` the offsets are a fixed stratified pattern (:func:`sample_offsets`), the same
for every pixel, so an outside tool can rebuild every ray.

Examples
--------
>>> from paratrace.core.scene import Camera
>>> o, d = primary_rays(Camera((0, -5, 0), (0, 0, 0), (0, 0, 1), 40), 3, 3)
>>> d.shape, [round(float(x), 12) for x in d[1, 1, 0]]
((3, 3, 1, 3), [0.0, 1.0, 0.0])
"""

from __future__ import annotations

import math

import numpy as np


def frame(camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(f, r, w)``: forward, right and true up unit vectors."""
    pos = np.asarray(camera.position, dtype=np.float64)
    f = np.asarray(camera.look_at, dtype=np.float64) - pos
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(camera.up, dtype=np.float64))
    r /= np.linalg.norm(r)
    w = np.cross(r, f)
    return f, r, w


def sample_offsets(samples: int) -> np.ndarray:
    """``(samples, 2)`` sub-pixel offsets in [0, 1)²: the centre for 1; an n×n grid of cell
    centres when samples = n²; else the R2 low-discrepancy sequence (Roberts 2018)."""
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    if samples == 1:
        return np.array([[0.5, 0.5]])
    n = math.isqrt(samples)
    if n * n == samples:
        g = (np.arange(n) + 0.5) / n
        x, y = np.meshgrid(g, g)
        return np.stack([x.ravel(), y.ravel()], axis=1)
    phi = 1.324717957244746            # the plastic number
    k = np.arange(1, samples + 1)
    return np.stack([(0.5 + k / phi) % 1.0, (0.5 + k / phi**2) % 1.0], axis=1)


def primary_rays(camera, width: int, height: int, samples: int = 1):
    """Origin ``(3,)`` and unit directions ``(height, width, samples, 3)`` of every pixel."""
    f, r, w = frame(camera)
    t = math.tan(math.radians(camera.fov) / 2.0)
    a = width / height
    off = sample_offsets(samples)
    i = np.arange(width, dtype=np.float64)[None, :, None] + off[None, None, :, 0]
    j = np.arange(height, dtype=np.float64)[:, None, None] + off[None, None, :, 1]
    x = a * (2.0 * i / width - 1.0) * t
    y = (1.0 - 2.0 * j / height) * t
    x, y = np.broadcast_arrays(x, y)
    d = f + x[..., None] * r + y[..., None] * w
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return np.asarray(camera.position, dtype=np.float64), d


def framing_camera(lo, hi, fov: float = 40.0, view=(1.0, -2.0, 1.2)):
    """A camera that sees the box ``[lo, hi]`` whole, from direction ``view``, z up."""
    from .scene import Camera

    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-300)
    v = np.asarray(view, dtype=np.float64)
    v /= np.linalg.norm(v)
    dist = 1.1 * radius / math.sin(math.radians(fov) / 2.0)
    pos = centre + dist * v
    return Camera(tuple(pos.tolist()), tuple(centre.tolist()), (0.0, 0.0, 1.0), fov)
