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
from dataclasses import dataclass

import numba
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
    """Origin ``(3,)`` and unit directions ``(height, width, samples, 3)`` of every pixel:
    sample (i, j) of the image plane, with offsets :func:`sample_offsets` in its pixel, looks
    along ``f + x r + y w``, normalised, where ``x = a (2 i / width - 1) tan(fov/2)`` and
    ``y = (1 - 2 j / height) tan(fov/2)`` (a the aspect ratio; f, r, w the camera's
    :func:`frame`).

    Examples
    --------
    >>> from paratrace.core.scene import Camera

    The upper left pixel of a 2 × 2 image with a 90° field of view looks along
    f - r/2 + w/2 (its centre is half-way to the image's corner):

    >>> o, d = primary_rays(Camera((0, -5, 0), (0, 0, 0), (0, 0, 1), 90.0), 2, 2)
    >>> d.shape, (d[0, 0, 0] * 6 ** 0.5).round(12).tolist()
    ((2, 2, 1, 3), [-1.0, 2.0, 1.0])
    """
    f, r, w = frame(camera)
    t = math.tan(math.radians(camera.fov) / 2.0)
    d = np.empty((height, width, samples, 3))
    _directions(f, r, w, width / height, t, width, height,
                np.ascontiguousarray(sample_offsets(samples)), d)
    return np.asarray(camera.position, dtype=np.float64), d


@numba.njit(cache=True)
def _directions(f, r, w, a, t, width, height, off, d):
    """:func:`primary_rays`' directions into ``d``, each in the order of operations that
    numpy's broadcasting of the same formula takes (so that the rays, and the pictures, are
    bit for bit those of ``f + x[..., None] r + y[..., None] w`` divided by its norm)."""
    for j in range(height):
        for i in range(width):
            for k in range(off.shape[0]):
                x = a * (2.0 * (i + off[k, 0]) / width - 1.0) * t
                y = (1.0 - 2.0 * (j + off[k, 1]) / height) * t
                d0 = f[0] + x * r[0] + y * w[0]
                d1 = f[1] + x * r[1] + y * w[1]
                d2 = f[2] + x * r[2] + y * w[2]
                n = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                d[j, i, k, 0] = d0 / n
                d[j, i, k, 1] = d1 / n
                d[j, i, k, 2] = d2 / n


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
#: median point (the "finite part" whose size scales the tree, :func:`core.tree.surface_scale`);
#: no sample surface reaches beyond 5 of them.
FRAMING_RADII = 6.0
#: The automatic camera's core of an unbounded surface (:func:`core_box`): per axis the
#: range between these area-weighted quantiles of its points (5 % and 95 %) ...
CORE_QUANTILE = 0.05
#: ... widened by this share of its width on either side (no sample surface is cut: they
#: are bounded, and only an unbounded surface's box is cut).
CORE_MARGIN = 0.5
#: A framed box whose longest side exceeds this many times its second longest is a needle
#: (:func:`needle_window`): framed whole, it would be thinner than half a pixel of a
#: 640 × 480 picture. The sample surfaces' boxes are at most 2.7 times longer than wide.
NEEDLE_RATIO = 1000.0
#: A needle's framed stretch is at least this share of its distance from the origin long:
#: doubles resolve a smaller piece that far out no better than the tracer's tolerance.
NEEDLE_RESOLUTION = 1e-5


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


def _finite(points, weights=None):
    """The rows of ``points`` (n, 3) with every coordinate finite and a positive weight."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    keep = np.all(np.isfinite(p), axis=1) & np.isfinite(w) & (w > 0)
    return p[keep], w[keep]


def framing_box(points, weights=None, cut: bool = True):
    """The axis box of the finite part of a sampled surface: its extent, whose diagonal is
    the surface's size (:func:`core.tree.surface_scale`) and, uncut, the box the automatic
    camera frames of a bounded surface (:func:`tree_framing`).

    ``points`` (n, 3) are samples of the surface (rows with a non-finite coordinate are
    dropped: the formulas are undefined or overflow there), ``weights`` (n,) the parameter
    area each stands for (default equal). The box is the bounding box of the finite samples
    cut to the ball of :data:`FRAMING_RADII` median radii around the weighted median point
    (per axis), the median radius being the weighted median distance of the samples from
    it (only with ``cut``). A compact surface lies well within that ball, so its box is its
    bounding box; where a formula has a pole (``tan(u)``, ``1/(u - v)``, ``u**v`` at
    ``u = 0``) the unbounded spikes are cut. The box is finally kept within
    ``±``:data:`FRAMING_LIMIT`. Returns ``(lo, hi)``; NaN boxes when no sample is finite.

    Examples
    --------
    >>> u = np.linspace(0.01, 3.0, 300)
    >>> p = np.stack([u, 0 * u, 0.1 * np.tan(u)], axis=1)      # a pole at pi/2
    >>> lo, hi = framing_box(p)
    >>> bool(p[:, 2].max() > 100 and -6 < lo[2] and hi[2] < 6)
    True
    """
    p, w = _finite(points, weights)
    if len(p) == 0:
        return np.full(3, np.nan), np.full(3, np.nan)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = np.array([_weighted_quantile(p[:, k], w) for k in range(3)])
    scale = float(np.max(np.abs(p - centre), initial=0.0))
    if cut and scale > 0.0:
        # distances computed scaled (no overflow), then the weighted median of them
        radius = scale * _weighted_quantile(np.linalg.norm((p - centre) / scale, axis=1), w)
        reach = FRAMING_RADII * radius
        if reach > 0.0:
            lo = np.maximum(lo, centre - reach)
            hi = np.minimum(hi, centre + reach)
    lo = np.clip(lo, -FRAMING_LIMIT, FRAMING_LIMIT)
    hi = np.clip(hi, -FRAMING_LIMIT, FRAMING_LIMIT)
    return lo, hi


def tree_samples(tree):
    """Samples of a surface for its bounding box (:func:`framing_box`), from its tree
    (:class:`core.tree.Tree`): the point and the four corners of every leaf's parallelogram
    (:meth:`core.tree.Tree.parallelograms`; a plane is one leaf: its centre alone would be a
    point), each weighted by the leaf's parameter area relative to the largest. Returns
    ``(points (5L, 3), weights (5L,))``."""
    leaf = tree.children[:, 0] < 0
    dom = tree.domain[leaf]
    corners = tree.parallelograms()
    points = np.concatenate([corners[:, k] for k in range(4)] + [tree.approx[:, 0:3]])
    return points, np.tile(_leaf_areas(dom), 5)


def surface_points(tree, kernels):
    """Points of the surface itself for the statistics of the automatic camera (its core's
    quantiles, a needle's cross-section): s at the centre and the four parameter corners of
    every leaf of ``tree``, computed by ``kernels`` (:class:`core.codegen.Kernels`), each
    weighted by its leaf's parameter area; unlike the parallelograms' corners of
    :func:`tree_samples` they are never extrapolated (a leaf of ``exp(exp(u))`` whose tangent
    plane reaches below zero). Returns ``(points (5L, 3), weights (5L,))``, NaN where the
    formulas are undefined."""
    leaf = tree.children[:, 0] < 0
    dom = tree.domain[leaf]
    uc, vc = 0.5 * dom[:, 0] + 0.5 * dom[:, 1], 0.5 * dom[:, 2] + 0.5 * dom[:, 3]
    u = np.concatenate([dom[:, 0], dom[:, 1], dom[:, 0], dom[:, 1], uc])
    v = np.concatenate([dom[:, 2], dom[:, 2], dom[:, 3], dom[:, 3], vc])
    with np.errstate(all="ignore"):
        s, _, _ = kernels.evaluate(u, v, tree.params)
    return s, np.tile(_leaf_areas(dom), 5)


def _leaf_areas(dom) -> np.ndarray:
    """Parameter areas of the leaves ``dom`` (L, 4) relative to the largest widths (only
    their ratios matter): no overflow on a domain of ±1e300."""
    hu = 0.5 * (dom[:, 1] - dom[:, 0])
    hv = 0.5 * (dom[:, 3] - dom[:, 2])
    return (hu / hu.max()) * (hv / hv.max())


@dataclass(frozen=True)
class Framing:
    """What the automatic camera frames of a surface (:func:`tree_framing`) or of a scene
    (:func:`core.render.prepare`: the hull of its placed surfaces' boxes): the box
    ``[lo, hi]`` and, where it is not the whole finite part, ``note``: one line saying what
    was left out and why."""

    lo: np.ndarray
    hi: np.ndarray
    note: str = ""

    @property
    def whole(self) -> bool:
        """Whether the box holds the whole finite part (the camera frames all of it)."""
        return not self.note


def tree_framing(tree, kernels) -> Framing:
    """What the automatic camera frames of one surface (its :class:`core.tree.Tree` and
    :class:`core.codegen.Kernels`), by docs/formats.rst's rule ("Camera"):

    1. the bounding box of its finite samples (:func:`tree_samples`), when every leaf's
       enclosure is bounded (the surface is bounded, however steep: ``u**v`` on [0, 3]²,
       ``sqrt(u)``) — every sample surface;
    2. else (a pole, ``log`` at 0, an overflow, an undefined region: a leaf's slabs are
       unbounded or it is empty) that box cut to its core (:func:`core_box`), so that the
       spikes of ``tan(u)`` or ``1/(u - v)`` leave the picture and the rest fills it;
    3. if the box is then still a needle (:data:`NEEDLE_RATIO`: ``x = 1e300*u``,
       ``exp(exp(u))`` at every quantile), a stretch of it (:func:`needle_window`), so
       that the picture shows the surface instead of a line thinner than a pixel.

    Examples
    --------
    >>> from paratrace.core.scene import Surface
    >>> from paratrace.core.tree import build_tree
    >>> s = Surface.from_formulas("1e300*u", "v", "u*v", u=(-1, 1), v=(-1, 1))
    >>> f = tree_framing(build_tree(s), s.kernels())
    >>> f.lo.tolist(), f.hi.tolist()       # 2e300 long, 2 wide: the stretch around x = 0
    ([-1.0, -1.0, 0.0], [1.0, 1.0, 0.0])
    >>> f.note
    'x in [-1, 1] of a needle (its points reach [-1e+300, 1e+300], 2 across)'
    """
    from .enclosure import FLAG_EMPTY

    lo, hi = framing_box(*tree_samples(tree), cut=False)
    if not np.all(np.isfinite(lo) & np.isfinite(hi)):
        return Framing(lo, hi)
    leaf = tree.children[:, 0] < 0
    unbounded = bool(np.any(np.isinf(tree.slabs[leaf]))
                     or np.any(tree.flags[leaf] & FLAG_EMPTY))
    note = ""
    points = None
    if unbounded:
        points, weights = _finite(*surface_points(tree, kernels))
        if len(points):
            lo, hi, note = core_box(points, weights, lo, hi)
    if _needle_axes(lo, hi) is not None:
        if points is None:
            points, _ = _finite(*surface_points(tree, kernels))
        if len(points):
            lo, hi, needle = needle_window(points, lo, hi)
            note = needle or note       # a stretch of the core: the needle says enough
    return Framing(lo, hi, note)


def core_box(points, weights, lo, hi):
    """The core of an unbounded surface inside its bounding box ``[lo, hi]``: on each axis
    the range between the :data:`CORE_QUANTILE` and ``1 - CORE_QUANTILE`` area-weighted
    quantiles of the surface's finite ``points`` (:func:`surface_points`), widened by
    :data:`CORE_MARGIN` of its width on either side; an axis whose extremes lie within that
    keeps ``[lo, hi]``, one whose extremes reach beyond is cut to it (and to the extremes of
    ``points``). Returns ``(lo, hi, note)``, the note naming the axes cut ("" if none).

    Examples
    --------
    >>> u = np.linspace(0.0, 3.0, 301)[:-1] + 0.005
    >>> p = np.stack([u, 0 * u, 0.1 * np.tan(u)], axis=1)      # a pole at pi/2
    >>> lo, hi, note = core_box(p, np.ones(len(u)), p.min(axis=0), p.max(axis=0))
    >>> [round(float(x), 3) for x in (lo[0], hi[0])]               # x is kept whole
    [0.005, 2.995]
    >>> note
    'z in [-1.35, 1.3] (its points reach [-23.8, 17.3]: a pole or an overflow)'
    """
    lo, hi = np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)
    cut = []
    for k in range(3):
        a = _weighted_quantile(points[:, k], weights, CORE_QUANTILE)
        b = _weighted_quantile(points[:, k], weights, 1.0 - CORE_QUANTILE)
        with np.errstate(over="ignore"):
            reach = 2.0 * CORE_MARGIN * (0.5 * b - 0.5 * a)     # no overflow of b - a
        if a - reach > lo[k] or b + reach < hi[k]:
            least, most = points[:, k].min(), points[:, k].max()
            lo[k] = max(lo[k], a - reach, least)
            hi[k] = min(hi[k], b + reach, most)
            cut.append(f"{'xyz'[k]} in [{lo[k]:.3g}, {hi[k]:.3g}] (its points reach "
                       f"[{least:.3g}, {most:.3g}]: a pole or an overflow)")
    return lo, hi, ", ".join(cut)


def _needle_axes(lo, hi):
    """``(long, across)``: the axes of the longest and second longest sides of ``[lo, hi]``
    if the longest exceeds :data:`NEEDLE_RATIO` times the second (a needle), else None."""
    half = 0.5 * np.asarray(hi, dtype=np.float64) - 0.5 * np.asarray(lo, dtype=np.float64)
    order = np.argsort(-half, kind="stable")
    k, j = int(order[0]), int(order[1])
    if half[j] > 0.0 and half[k] > NEEDLE_RATIO * half[j]:
        return k, j
    return None


def needle_window(points, lo, hi):
    """A needle's framed stretch: ``[lo, hi]`` cut, along its long axis, to a stretch as long
    as the needle is wide there, around the point of the surface (``points``, finite,
    :func:`surface_points`) nearest the origin along that axis — where doubles resolve the
    surface best — and, across, to the extent of the points in that stretch (the whole
    box's where it holds fewer than two distinct ones). The length starts at the box's
    second longest side and takes the stretch's own width until that no longer shrinks it
    (a few rounds), but never below :data:`NEEDLE_RESOLUTION` of the stretch's distance
    from the origin (max norm); a needle too far out for a stretch that is no needle
    itself keeps its box (note ""). Returns ``(lo, hi, note)``.

    Examples
    --------
    >>> u = np.linspace(-1.0, 1.0, 201)
    >>> p = np.stack([1e300 * u, np.sin(u), np.cos(u)], axis=1)
    >>> lo, hi, note = needle_window(p, p.min(axis=0), p.max(axis=0))
    >>> [round(float(x), 3) for x in lo], [round(float(x), 3) for x in hi]
    ([-0.841, -0.841, 0.54], [0.841, 0.841, 1.0])
    >>> note
    'x in [-0.841, 0.841] of a needle (its points reach [-1e+300, 1e+300], 1.68 across)'
    >>> far = p + [2e300, 0.0, 0.0]                       # x in [1e300, 3e300]
    >>> needle_window(far, far.min(axis=0), far.max(axis=0))[2]
    ''
    """
    lo, hi = np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)
    k, j = _needle_axes(lo, hi)
    inside = np.all((points >= lo) & (points <= hi), axis=1)
    along = points[inside, k]
    start = float(along[np.argmin(np.abs(along))]) if len(along) else 0.5 * lo[k] + 0.5 * hi[k]
    across = [i for i in range(3) if i != k]
    # the stretch's distance from the origin (max norm), which bounds its resolution
    far = max(abs(start), float(np.max(np.abs(0.5 * lo[across] + 0.5 * hi[across]))))
    width = hi[j] - lo[j]
    length = width
    box = lo.copy(), hi.copy()
    for _ in range(4):
        length = max(length, NEEDLE_RESOLUTION * far)
        if not length < 2.0 * (0.5 * hi[k] - 0.5 * lo[k]):
            return lo, hi, ""       # so far out that no shorter stretch is resolved
        a = min(max(start - 0.5 * length, lo[k]), hi[k] - length)
        stretch = points[inside & (points[:, k] >= a) & (points[:, k] <= a + length)]
        box = lo.copy(), hi.copy()
        box[0][k], box[1][k] = a, a + length
        if len(np.unique(stretch, axis=0)) >= 2:
            box[0][across], box[1][across] = stretch[:, across].min(axis=0), \
                stretch[:, across].max(axis=0)
        wide = float(np.max(box[1][across] - box[0][across]))
        if not 0.0 < wide < length:
            break
        length = wide                   # as long as it is wide there
    if _needle_axes(*box) is not None:
        return lo, hi, ""               # too far out: a resolved stretch is a needle too
    note = (f"{'xyz'[k]} in [{box[0][k]:.3g}, {box[1][k]:.3g}] of a needle (its points reach "
            f"[{points[:, k].min():.3g}, {points[:, k].max():.3g}], {width:.3g} across)")
    return box[0], box[1], note


def _weighted_quantile(x, w, q: float = 0.5) -> float:
    """The weighted ``q``-quantile of ``x`` (the median by default): the smallest value
    whose cumulated weight reaches ``q`` of the total."""
    order = np.argsort(x, kind="stable")
    c = np.cumsum(w[order])
    return float(x[order][min(int(np.searchsorted(c, q * c[-1])), len(x) - 1)])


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
