"""The pinhole camera, exactly as docs/formats.rst fixes it ("Camera"), and its primary rays.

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
    look = np.asarray(camera.look_at, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        f = look - pos
        n = np.linalg.norm(f)
    if not math.isfinite(n):
        # a camera 1e300 away (the framing camera of a surface 1e300 long): the squares of
        # look_at - position overflow, so it is scaled first (elsewhere f is exactly as
        # docs/formats.rst writes it)
        f = 0.5 * look - 0.5 * pos
        f /= np.max(np.abs(f))
        n = np.linalg.norm(f)
    f /= n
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


def world_to_camera(camera) -> np.ndarray:
    """The OpenEXR ``worldToCamera`` matrix (4×4, row vectors: ``[x y z 1] · M``) of the
    camera: camera space has its origin at the pinhole, x along the right vector r, y along
    the true up w and z along the viewing direction f (left-handed, as OpenEXR's standard
    attribute says).

    Examples
    --------
    >>> from types import SimpleNamespace as C
    >>> m = world_to_camera(C(position=(0, -5, 0), look_at=(0, 0, 0), up=(0, 0, 1), fov=40))
    >>> (np.array([1.0, 0.0, 2.0, 1.0]) @ m).round(12).tolist()
    [1.0, 2.0, 5.0, 1.0]
    """
    f, r, w = frame(camera)
    pos = np.asarray(camera.position, dtype=np.float64)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = r, w, f
    m[3, :3] = -(pos @ m[:3, :3])
    return m


def world_to_ndc(camera, width: int, height: int) -> np.ndarray:
    """The OpenEXR ``worldToNDC`` matrix (4×4, row vectors) of the camera and image size:
    ``[x y z 1] · M = (X, Y, Z, W)``, and ``(X/W, Y/W)`` are the point's normalised device
    coordinates, (0, 0) the image's upper left corner and (1, 1) its lower right, so that
    the primary ray of pixel (i, j) (docs/formats.rst "Camera") lands at
    ``((i + 0.5)/width, (j + 0.5)/height)``."""
    t = math.tan(math.radians(camera.fov) / 2.0)
    a = width / height
    project = np.array([[0.5 / (a * t), 0.0, 0.0, 0.0],
                        [0.0, -0.5 / t, 0.0, 0.0],
                        [0.5, 0.5, 1.0, 1.0],
                        [0.0, 0.0, 0.0, 0.0]])
    return world_to_camera(camera) @ project


#: The camera's position and the framed box are kept within this magnitude, so that every
#: primary ray (and the reference's interval arithmetic on it) stays finite.
FRAMING_LIMIT = 1e300
#: :func:`framing_box` keeps the part of the surface within this many median radii of its
#: median point (the "finite part"); no sample surface reaches beyond 5 of them.
FRAMING_RADII = 6.0


def diagonal(lo, hi) -> float:
    """``|hi - lo|`` without overflow: the length of the box's diagonal, computed scaled
    (``inf`` only when the length itself exceeds the largest double).

    Examples
    --------
    >>> diagonal((-1e300, 0, 0), (1e300, 0, 0))
    2e+300
    """
    half = 0.5 * np.asarray(hi, dtype=np.float64) - 0.5 * np.asarray(lo, dtype=np.float64)
    return 2.0 * _norm(half)


def row_norms(x) -> np.ndarray:
    """The Euclidean length of every row of ``x`` (n, 3) without overflow: as
    ``np.linalg.norm`` where its squares stay finite, else computed scaled (a normal
    ``s_u × s_v`` of 1e300 on a domain of ±1e300; ``inf`` only when the length itself
    exceeds the largest double).

    Examples
    --------
    >>> row_norms([[3.0, 4.0, 0.0], [3e300, 4e300, 0.0]]).tolist()
    [5.0, 5e+300]
    """
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        n = np.linalg.norm(x, axis=-1)
    redo = ~np.isfinite(n) & np.all(np.isfinite(x), axis=-1)
    if redo.any():
        m = np.max(np.abs(x[redo]), axis=-1)
        with np.errstate(over="ignore"):
            n[redo] = m * np.linalg.norm(x[redo] / m[..., None], axis=-1)
    return n


def _norm(x) -> float:
    """The Euclidean norm of a vector, scaled so that no square overflows."""
    x = np.asarray(x, dtype=np.float64)
    m = float(np.max(np.abs(x), initial=0.0))
    if not 0.0 < m < math.inf:
        return m if m == m else math.nan
    return m * float(np.sqrt(np.sum((x / m) ** 2)))


def framing_box(points, weights=None, cut: bool = True):
    """The axis box of the finite part of a sampled surface, for the automatic camera.

    ``points`` (n, 3) are samples of the surface (rows with a non-finite coordinate are
    dropped: the formulas are undefined or overflow there), ``weights`` (n,) the parameter
    area each stands for (default equal). The box is the bounding box of the finite samples
    cut to the ball of :data:`FRAMING_RADII` median radii around the weighted median point
    (per axis), the median radius being the weighted median distance of the samples from
    it (only with ``cut``; :func:`tree_box` cuts only surfaces that are unbounded). A
    compact surface lies well within that ball, so its box is its bounding box; where a
    formula has a pole (``tan(u)``, ``1/(u - v)``, ``u**v`` at ``u = 0``) the unbounded
    spikes are cut and the camera sees the rest. The box is finally kept within
    ``±``:data:`FRAMING_LIMIT`. Returns ``(lo, hi)``; NaN boxes when no sample is finite.

    Examples
    --------
    >>> u = np.linspace(0.01, 3.0, 300)
    >>> p = np.stack([u, 0 * u, 0.1 * np.tan(u)], axis=1)      # a pole at pi/2
    >>> lo, hi = framing_box(p)
    >>> bool(p[:, 2].max() > 100 and -6 < lo[2] and hi[2] < 6)
    True
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    keep = np.all(np.isfinite(p), axis=1) & np.isfinite(w) & (w > 0)
    p, w = p[keep], w[keep]
    if len(p) == 0:
        return np.full(3, np.nan), np.full(3, np.nan)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = np.array([_weighted_median(p[:, k], w) for k in range(3)])
    scale = float(np.max(np.abs(p - centre), initial=0.0))
    if cut and scale > 0.0:
        # distances computed scaled (no overflow), then the weighted median of them
        radius = scale * _weighted_median(np.linalg.norm((p - centre) / scale, axis=1), w)
        reach = FRAMING_RADII * radius
        if reach > 0.0:
            lo = np.maximum(lo, centre - reach)
            hi = np.minimum(hi, centre + reach)
    lo = np.clip(lo, -FRAMING_LIMIT, FRAMING_LIMIT)
    hi = np.clip(hi, -FRAMING_LIMIT, FRAMING_LIMIT)
    return lo, hi


def tree_samples(tree):
    """Samples of a surface for :func:`framing_box`, from its tree (:class:`core.tree.Tree`):
    the point and the four corners of every leaf's parallelogram
    (:meth:`core.tree.Tree.parallelograms`; a plane is one leaf: its centre alone would be a
    point), each weighted by the leaf's parameter area relative to the largest. Returns
    ``(points (5L, 3), weights (5L,))``."""
    leaf = tree.children[:, 0] < 0
    dom = tree.domain[leaf]
    hu = 0.5 * (dom[:, 1] - dom[:, 0])
    hv = 0.5 * (dom[:, 3] - dom[:, 2])
    corners = tree.parallelograms()
    points = np.concatenate([corners[:, k] for k in range(4)] + [tree.approx[:, 0:3]])
    # relative areas (only their ratios matter): no overflow on a domain of ±1e300
    area = (hu / hu.max()) * (hv / hv.max())
    return points, np.tile(area, 5)


def tree_box(tree):
    """The box the automatic camera frames for one surface (:class:`core.tree.Tree`): the
    bounding box of its finite samples (:func:`tree_samples`) when every leaf's enclosure is
    bounded (the surface is then bounded, however steep: ``u**v`` on [0, 3]², ``sqrt(u)``),
    else :func:`framing_box` with the spikes cut (a leaf's slabs are unbounded exactly where
    its values are: a pole, ``log`` at 0, an overflow), or where a leaf is empty (its
    formulas undefined, or its values beyond the doubles: ``exp(exp(u))`` for u > 6.56;
    the cut keeps the whole box of a compact surface such as ``sqrt(u)`` on [-1, 1])."""
    from .enclosure import FLAG_EMPTY

    leaf = tree.children[:, 0] < 0
    unbounded = bool(np.any(np.isinf(tree.slabs[leaf]))
                     or np.any(tree.flags[leaf] & FLAG_EMPTY))
    return framing_box(*tree_samples(tree), cut=unbounded)


def _weighted_median(x, w) -> float:
    order = np.argsort(x, kind="stable")
    c = np.cumsum(w[order])
    return float(x[order][min(int(np.searchsorted(c, 0.5 * c[-1])), len(x) - 1)])


def framing_camera(lo, hi, fov: float = 40.0, view=(1.0, -2.0, 1.2)):
    """A camera that sees the box ``[lo, hi]`` whole, from direction ``view``, z up.

    Computed without overflow; a box beyond ``±``:data:`FRAMING_LIMIT` is cut to it first,
    so that the camera's position (and every primary ray) is finite.

    Examples
    --------
    >>> c = framing_camera((-1e300, -1, -1), (1e300, 1, 1))
    >>> bool(np.all(np.isfinite(c.position)))
    True
    """
    from .scene import Camera

    lo = np.clip(np.asarray(lo, dtype=np.float64), -FRAMING_LIMIT, FRAMING_LIMIT)
    hi = np.clip(np.asarray(hi, dtype=np.float64), -FRAMING_LIMIT, FRAMING_LIMIT)
    centre = 0.5 * lo + 0.5 * hi
    radius = max(0.5 * diagonal(lo, hi), 1e-300)
    v = np.asarray(view, dtype=np.float64)
    v /= np.linalg.norm(v)
    dist = 1.1 * radius / math.sin(math.radians(fov) / 2.0)
    pos = centre + dist * v
    return Camera(tuple(pos.tolist()), tuple(centre.tolist()), (0.0, 0.0, 1.0), fov)
