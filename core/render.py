"""Rendering a scene: primary rays, Blinn–Phong shading, shadows and mirrors (Sect. 4–5).

The image is rendered in bands of rows, wavefront style: all rays of a band are generated
(:mod:`core.camera`), intersected with every surface's tree in parallel numba code
(:func:`core.intersect.trace`), the nearest hit per ray is shaded, and the secondary rays the
scene calls for are traced as the next wave. **Only the effects a scene calls for are
simulated**: shadow rays only toward lights with ``shadows = true``, reflection rays only from
surfaces with ``mirror > 0`` (up to ``max_bounces``), several samples per pixel only when
``samples > 1``; the statistics count every kind of ray, so that this is visible.

Surfaces are two-sided: the normal is turned to face the ray, and the back side has its own
colour (:attr:`core.scene.PlacedSurface.back`); the front is the side s_u × s_v points to.
A surface's diffuse colour comes from its colouring (:mod:`core.coloring`, ``color_by``);
its highlight from its ``specular`` strength and ``shininess`` exponent; each light adds its
``color`` times its ``intensity``. A scene without lights gets one white headlight of
intensity 1 beside the camera (:func:`headlight`), without shadows (docs/formats.rst).

A placed surface (:mod:`core.transform`) is traced in its own frame: every ray is taken there
with the same ray parameter t, and the normals come back by the inverse transpose.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numba
import numpy as np

from . import coloring as colouring
from .camera import Framing, diagonal, framing_camera, primary_rays, row_norms, tree_framing
from .config import TraceOptions, TreeOptions
from .intersect import COUNT_FIELDS, FAILURES, ITERATIONS, NODES, RETRIES, UNSETTLED, trace
from .scene import Light, Scene
from .tree import Tree
from .tree_cache import cached_tree

#: Blinn–Phong ambient share (each surface has its own specular strength and exponent).
AMBIENT = 0.12
#: The headlight: this far beside the camera, up and to the right, relative to the scene's size.
HEADLIGHT_OFFSET = 0.3
#: Secondary rays start this far (relative to the scene's size) from their surface point.
SECONDARY_TMIN = 1e-7
#: Rows per band (progress is reported per band).
BAND_ROWS = 32


@dataclass
class Prepared:
    """A scene ready to trace: per surface its kernels and tree; the camera and lights."""

    scene: Scene
    trees: list[Tree]
    kernels: list
    camera: object
    lights: list[Light]
    size: float
    compile_seconds: float
    build_seconds: float
    tree_options: TreeOptions
    trace_options: TraceOptions
    colorings: list = field(default_factory=list)
    #: what the automatic camera frames (:class:`core.camera.Framing`); None where the
    #: scene's own camera (or :func:`with_camera`'s) is used
    framing: Framing | None = None


@dataclass
class Image:
    """A rendered image with its per-pixel data (the AOVs of docs/formats.rst "Image files")."""

    rgb: np.ndarray            # (H, W, 3) linear colour
    alpha: np.ndarray          # (H, W) fraction of primary rays that hit
    depth: np.ndarray          # (H, W) distance along the unit primary ray (inf: miss)
    normal: np.ndarray         # (H, W, 3) unit normal facing the camera (NaN: miss)
    uv: np.ndarray             # (H, W, 2) surface parameters of the hit (NaN: miss)
    surface_index: np.ndarray  # (H, W) index of the surface hit, -1 for a miss
    iterations: np.ndarray     # (H, W) Newton iterations spent on the pixel (all its rays)
    nodes: np.ndarray          # (H, W) tree nodes visited for the pixel (all its rays)
    stats: dict = field(default_factory=dict)

    def channels(self) -> dict[str, np.ndarray]:
        """The EXR channels of docs/formats.rst, in order."""
        return {"R": self.rgb[..., 0], "G": self.rgb[..., 1], "B": self.rgb[..., 2],
                "A": self.alpha, "Z": self.depth,
                "N.x": self.normal[..., 0], "N.y": self.normal[..., 1],
                "N.z": self.normal[..., 2], "uv.u": self.uv[..., 0], "uv.v": self.uv[..., 1],
                "surface.index": self.surface_index.astype(np.float32),
                "stats.iterations": self.iterations.astype(np.float32),
                "stats.nodes": self.nodes.astype(np.float32)}


def prepare(scene: Scene, tree_options: TreeOptions | None = None,
            trace_options: TraceOptions | None = None) -> Prepared:
    """Compile every surface's kernels and build its tree; choose camera and lights."""
    tree_options = tree_options or TreeOptions()
    trace_options = trace_options or TraceOptions()
    trees, kernels, views = [], [], []
    compile_s = build_s = 0.0
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for placed in scene.surfaces:
        k = placed.surface.kernels()
        compile_s += k.seconds
        tree, built = cached_tree(placed.surface, tree_options, placed.params or None)
        compile_s += built.compile_seconds         # numba's lazy compiles, not the build
        build_s += built.build_seconds
        view = tree_framing(tree, k)
        if not view.whole:
            # the camera frames a core of the surface: Newton resolves the hits relative to
            # it, not to the whole finite part (core.tree.surface_scale: 1e300 for
            # exp(exp(u)), whose bottom the camera shows), as verify judges them (relative
            # to the scene's size below)
            tree = replace(tree, scale=min(tree.scale, diagonal(view.lo, view.hi)))
        trees.append(tree)
        kernels.append(k)
        views.append(view)
        b_lo, b_hi = placed.transform.box(view.lo, view.hi)
        lo = np.minimum(lo, b_lo)
        hi = np.maximum(hi, b_hi)
    if not np.all(np.isfinite(lo) & np.isfinite(hi)):
        lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    size = min(diagonal(lo, hi), np.finfo(float).max) or 1.0
    framing = None if scene.camera else \
        Framing(lo, hi, "; ".join(v.note for v in views if v.note))
    camera = scene.camera or framing_camera(lo, hi)
    lights = list(scene.lights) or [headlight(camera, size)]
    colorings = [colouring.coloring(placed, tree.params)
                 for placed, tree in zip(scene.surfaces, trees, strict=True)]
    return Prepared(scene, trees, kernels, camera, lights, size, compile_s, build_s,
                    tree_options, trace_options, colorings, framing)


def headlight(camera, size: float) -> Light:
    """The light of a scene without ``[[light]]``: white, intensity 1, no shadows, at
    :data:`HEADLIGHT_OFFSET` times the scene's size up and to the right of the camera."""
    from .camera import frame

    f, r, w = frame(camera)
    pos = np.asarray(camera.position) + HEADLIGHT_OFFSET * size * (r + w)
    return Light(tuple(pos.tolist()), 1.0, False)


class Tally:
    """Mergeable counters of a set of pixels: rays by kind, the per-ray counters of
    :func:`core.intersect.trace` summed, primary hits and the Newton iterations they cost.

    Tallies of disjoint bands add up (:meth:`merge`) to the tally of the whole image, in
    any order: every field is an integer count except ``trace_seconds``, a timing.

    Examples
    --------
    >>> a, b = Tally(), Tally()
    >>> a.kinds["primary"], b.kinds["primary"], b.hits = 4, 6, 3
    >>> a.merge(b).kinds["primary"], a.hits
    (10, 3)
    """

    def __init__(self):
        self.kinds = {"primary": 0, "shadow": 0, "reflection": 0}
        self.totals = np.zeros(COUNT_FIELDS, np.int64)
        self.hits = 0
        self.hit_iterations = 0
        self.unsettled_rays = 0
        self.trace_seconds = 0.0

    def merge(self, other: Tally) -> Tally:
        """Add ``other``'s counts to this tally; returns this tally."""
        for kind, n in other.kinds.items():
            self.kinds[kind] += n
        self.totals += other.totals
        self.hits += other.hits
        self.hit_iterations += other.hit_iterations
        self.unsettled_rays += other.unsettled_rays
        self.trace_seconds += other.trace_seconds
        return self


def nearest(prep: Prepared, o, d, tmin=0.0, tmax=np.inf):
    """The nearest hit of rays ``o + t d`` over all surfaces of a prepared scene.

    Returns ``(t, uv, normal, surface, counts)``: t (inf for a miss), (u, v), the
    unnormalised normal s_u × s_v of the placed surface, the surface's index (-1 for a
    miss), and the per-ray counters of :func:`core.intersect.trace` summed over the
    surfaces. Each surface is traced only up to the nearest hit found so far.
    """
    n = len(d)
    t = np.full(n, np.inf)
    uv = np.full((n, 2), np.nan)
    nrm = np.full((n, 3), np.nan)
    idx = np.full(n, -1, np.int64)
    total = np.zeros((n, COUNT_FIELDS), np.int64)
    for k, (placed, tree, kern) in enumerate(zip(prep.scene.surfaces, prep.trees,
                                                prep.kernels, strict=True)):
        so, sd = placed.transform.to_surface(o, d)
        hits, counts = trace(tree, kern, so, sd, tmin, np.minimum(tmax, t),
                             prep.trace_options)
        better = hits[:, 0] < t
        t[better] = hits[better, 0]
        uv[better] = hits[better, 1:3]
        nrm[better] = placed.transform.normal(hits[better, 3:6])
        idx[better] = k
        total += counts
    return t, uv, nrm, idx, total


def _nearest(prep: Prepared, o, d, tmin, tmax, pixel, per_pixel, counter, kind):
    """:func:`nearest`, with the counters added per pixel and in total; returns (t, uv, n,
    surface index, Newton iterations per ray)."""
    counter.kinds[kind] += len(d)
    start = time.perf_counter()
    t, uv, nrm, idx, counts = nearest(prep, o, d, tmin, tmax)
    add_per_pixel(per_pixel, pixel, counts)
    counter.totals += counts.sum(axis=0)
    counter.unsettled_rays += int(np.count_nonzero(counts[:, UNSETTLED]))
    counter.trace_seconds += time.perf_counter() - start
    return t, uv, nrm, idx, counts[:, ITERATIONS]


@numba.njit(cache=True)
def add_per_pixel(per_pixel, pixel, counts):
    """``per_pixel[pixel[r]] += counts[r]`` for every ray r: ``np.add.at``, which costs
    5 ms per band of 32 000 rays, in a loop (0.1 ms).

    Examples
    --------
    >>> per = np.zeros((2, 1), np.int64)
    >>> add_per_pixel(per, np.array([1, 0, 1]), np.array([[3], [4], [5]], np.int64))
    >>> per.ravel().tolist()
    [4, 8]
    """
    for r in range(pixel.shape[0]):
        for f in range(counts.shape[1]):
            per_pixel[pixel[r], f] += counts[r, f]


def _occluded(prep: Prepared, o, d, tmax, pixel, per_pixel, counter):
    """Whether each shadow ray meets any surface before tmax."""
    blocked = np.zeros(len(d), bool)
    counter.kinds["shadow"] += len(d)
    start = time.perf_counter()
    tmin = SECONDARY_TMIN * prep.size
    for placed, tree, kern in zip(prep.scene.surfaces, prep.trees, prep.kernels,
                                  strict=True):
        todo = ~blocked
        if not todo.any():
            break
        so, sd = placed.transform.to_surface(o[todo], d[todo])
        hits, counts = trace(tree, kern, so, sd, tmin, tmax[todo], prep.trace_options,
                             any_hit=True)
        blocked[np.flatnonzero(todo)[hits[:, 0] < np.inf]] = True
        add_per_pixel(per_pixel, pixel[todo], counts)
        counter.totals += counts.sum(axis=0)
    counter.trace_seconds += time.perf_counter() - start
    return blocked


def _base(prep: Prepared, uv, idx, back) -> np.ndarray:
    """The diffuse colour of each hit (``idx`` its surface, ``back`` its side), from each
    surface's colouring (:func:`core.coloring.base_colors`)."""
    base = np.empty((len(idx), 3))
    for k, placed in enumerate(prep.scene.surfaces):
        sel = idx == k
        if sel.any():
            base[sel] = colouring.base_colors(placed, prep.colorings[k], prep.trees[k].params,
                                              uv[sel], back[sel])
    return base


def _shade(prep: Prepared, o, d, t, uv, nrm, idx, pixel, per_pixel, counter, depth):
    """Colour of each ray (hit or background), following mirrors up to max_bounces."""
    scene = prep.scene
    n = len(d)
    color = np.tile(np.asarray(scene.render.background, dtype=np.float64), (n, 1))
    hit = idx >= 0
    if not hit.any():
        return color
    h = np.flatnonzero(hit)
    dh = d[h]                                    # gathered once
    p = o[h] + t[h, None] * dh
    nn = nrm[h]
    length = row_norms(nn)
    good = length > 0
    nn[good] /= length[good, None]
    nn[~good] = -dh[~good]                       # a degenerate normal: face the ray
    back = np.einsum("ij,ij->i", nn, dh) > 0
    nn[back] *= -1.0
    ph = pixel[h]
    base = _base(prep, uv[h], idx[h], back)
    specular = np.array([s.specular for s in scene.surfaces])[idx[h]]
    shininess = np.array([s.shininess for s in scene.surfaces])[idx[h]]
    local = AMBIENT * base
    for light in prep.lights:
        to = np.asarray(light.position, dtype=np.float64) - p
        dist = row_norms(to)
        ldir = to / np.maximum(dist, 1e-300)[:, None]
        lam = np.einsum("ij,ij->i", nn, ldir)
        lit = lam > 0
        if light.shadows and lit.any():
            sel = np.flatnonzero(lit)
            blocked = _occluded(prep, p[sel], ldir[sel], dist[sel] * (1 - 1e-9), ph[sel],
                                per_pixel, counter)
            lit[sel[blocked]] = False
        half = ldir - dh
        half /= np.maximum(row_norms(half), 1e-300)[:, None]
        spec = specular * np.maximum(np.einsum("ij,ij->i", nn, half), 0.0) ** shininess
        contrib = light.intensity * np.asarray(light.color) * (
            base * np.maximum(lam, 0.0)[:, None] + spec[:, None])
        local += np.where(lit[:, None], contrib, 0.0)
    mirror = np.array([s.mirror for s in scene.surfaces])[idx[h]]
    color[h] = local
    bounce = (mirror > 0) & (depth < scene.render.max_bounces)
    if bounce.any():
        sel = np.flatnonzero(bounce)
        rd = dh[sel] - 2.0 * np.einsum("ij,ij->i", dh[sel], nn[sel])[:, None] * nn[sel]
        ro = p[sel]
        rpix = ph[sel]
        tmin = SECONDARY_TMIN * prep.size
        rt, ruv, rn, ri, _ = _nearest(prep, ro, rd, tmin, np.inf, rpix, per_pixel, counter,
                                      "reflection")
        rc = _shade(prep, ro, rd, rt, ruv, rn, ri, rpix, per_pixel, counter, depth + 1)
        m = mirror[sel, None]
        color[h[sel]] = (1.0 - m) * local[sel] + m * rc
    return color


@dataclass
class Band:
    """The rendered pixels of a band of rows (or of any set of pixels) with their counters:
    what one back end (this process, a Dask worker) hands to :class:`Canvas`.

    ``pixels`` are flat indices ``row * width + column``; the other arrays are per pixel in
    that order, as the channels of :class:`Image`; ``counts`` holds the per-ray counters of
    :func:`core.intersect.trace` summed over all rays of the pixel.
    """

    pixels: np.ndarray         # (n,) int64
    rgb: np.ndarray            # (n, 3)
    alpha: np.ndarray          # (n,)
    depth: np.ndarray          # (n,)
    normal: np.ndarray         # (n, 3)
    uv: np.ndarray             # (n, 2)
    surface_index: np.ndarray  # (n,) int32
    counts: np.ndarray         # (n, COUNT_FIELDS) int64
    tally: Tally


def bands(height: int, rows: int = BAND_ROWS) -> list[tuple[int, int]]:
    """The bands of rows ``(start, stop)`` an image of ``height`` rows is rendered in.

    Every back end renders the same bands, so that every batch of rays is the same and the
    pictures agree bit for bit.

    Examples
    --------
    >>> bands(70)
    [(0, 32), (32, 64), (64, 70)]
    """
    return [(r, min(height, r + rows)) for r in range(0, height, rows)]


def as_run(pixels):
    """``pixels`` as a slice where they are one run of consecutive indices (a band of
    rows), else themselves: a slice indexes without gathering or scattering a copy.

    Examples
    --------
    >>> as_run(np.arange(3, 7)), as_run(np.array([3, 5]))
    (slice(3, 7, None), array([3, 5]))
    """
    n = len(pixels)
    if n and pixels[-1] - pixels[0] == n - 1 and np.all(np.diff(pixels) == 1):
        return slice(int(pixels[0]), int(pixels[-1]) + 1)
    return pixels


def render_rows(prep: Prepared, start: int, stop: int, width: int, height: int,
                samples: int, rays=None) -> Band:
    """Render rows ``start`` to ``stop`` (exclusive) of a ``width`` × ``height`` image;
    ``rays`` is ``primary_rays(prep.camera, width, height, samples)`` if already computed."""
    return render_pixels(prep, np.arange(start * width, stop * width), width, height,
                         samples, rays)


def render_pixels(prep: Prepared, pixels, width: int, height: int, samples: int,
                  rays=None) -> Band:
    """Render the pixels with flat indices ``pixels`` (``row * width + column``) of a
    ``width`` × ``height`` image with ``samples`` rays each: the primary rays, shading and
    the secondary rays the scene calls for, the first sample's hit as the pixel's data."""
    origin, dirs = rays if rays is not None else primary_rays(prep.camera, width, height,
                                                              samples)
    pixels = np.asarray(pixels, dtype=np.int64)
    n = len(pixels)
    s = samples
    d = dirs.reshape(-1, s, 3)[as_run(pixels)].reshape(-1, 3)
    o = np.broadcast_to(origin, d.shape).copy()
    pixel = np.repeat(np.arange(n), s)
    per_pixel = np.zeros((n, COUNT_FIELDS), np.int64)
    tally = Tally()
    t, puv, pn, pi, iters = _nearest(prep, o, d, 0.0, np.inf, pixel, per_pixel, tally,
                                     "primary")
    hit = pi >= 0
    tally.hits += int(hit.sum())
    tally.hit_iterations += int(iters[hit].sum())
    color = _shade(prep, o, d, t, puv, pn, pi, pixel, per_pixel, tally, 0)
    rgb = color.reshape(n, s, 3).mean(axis=1)
    alpha = hit.reshape(n, s).mean(axis=1)
    # the first sample's hit gives the pixel's data
    first = slice(None, None, s)                 # a view, not a gather
    nn = pn[first]
    length = row_norms(nn)[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        nn = nn / length
    flat = (length[:, 0] == 0) | ~np.isfinite(length[:, 0])
    flat &= np.isfinite(t[first])
    d1 = d[first]
    nn[flat] = -d1[flat]                         # no normal at the hit (a pinch point)
    flip = np.einsum("ij,ij->i", nn, d1) > 0
    nn[flip] *= -1.0
    return Band(pixels, rgb, alpha, t[first], nn, puv[first], pi[first].astype(np.int32),
                per_pixel, tally)


class Canvas:
    """Bands assembled into an :class:`Image`, in any order; their tallies summed.

    Examples
    --------
    >>> c = Canvas(4, 2, 1)
    >>> c.image(summary={}).rgb.shape
    (2, 4, 3)
    """

    def __init__(self, width: int, height: int, samples: int):
        self.width, self.height, self.samples = width, height, samples
        n = width * height
        self.rgb = np.zeros((n, 3))
        self.alpha = np.zeros(n)
        self.depth = np.full(n, np.inf)
        self.normal = np.full((n, 3), np.nan)
        self.uv = np.full((n, 2), np.nan)
        self.index = np.full(n, -1, np.int32)
        self.counts = np.zeros((n, COUNT_FIELDS), np.int64)
        self.tally = Tally()

    def add(self, band: Band) -> None:
        """Put a band's pixels in place and add its counters."""
        p = as_run(band.pixels)
        self.rgb[p] = band.rgb
        self.alpha[p] = band.alpha
        self.depth[p] = band.depth
        self.normal[p] = band.normal
        self.uv[p] = band.uv
        self.index[p] = band.surface_index
        self.counts[p] += band.counts
        self.tally.merge(band.tally)

    def image(self, summary: dict, seconds: float = 0.0) -> Image:
        """The image with its statistics; ``summary`` is :func:`summary` of the prepared
        scene (the tree's numbers), ``seconds`` the wall time of the rendering."""
        h, w = self.height, self.width
        per = self.counts.reshape(h, w, COUNT_FIELDS)
        rgb = self.rgb.reshape(h, w, 3)
        index = self.index.reshape(h, w)
        colorings = [dict(c) for c in summary.get("colorings", [])]
        for k, c in enumerate(colorings):
            if c["color_by"] in colouring.COUNTERS:
                # the counters' map multiplies the shading, over the whole image's range
                counts = per[..., ITERATIONS if c["color_by"] == "iterations" else NODES]
                mask = index == k
                lo, hi = c.get("range") or colouring.counter_range(counts[mask])
                rgb = colouring.counter_overlay(rgb, counts, mask, lo, hi)
                c.update(range=[lo, hi], label=colouring.LABELS[c["color_by"]])
        image = Image(rgb, self.alpha.reshape(h, w),
                      self.depth.reshape(h, w), self.normal.reshape(h, w, 3),
                      self.uv.reshape(h, w, 2), index,
                      per[..., ITERATIONS], per[..., NODES])
        image.stats = _stats(summary, self.tally, w, h, self.samples, seconds)
        image.stats["colorings"] = colorings
        return image


def summary(prep: Prepared) -> dict:
    """The statistics of docs/formats.rst that come from the prepared scene, not from the
    rays: the scene's name, the trees' sizes, compile and build times, the options."""
    return {
        "scene": prep.scene.name,
        "leaves": int(sum(t.leaves for t in prep.trees)),
        "parts": int(sum(t.parts for t in prep.trees)),
        "tree_depth": int(max(t.depth for t in prep.trees)),
        "compile_seconds": prep.compile_seconds, "build_seconds": prep.build_seconds,
        "enclosure": prep.tree_options.enclosure, "reduced": prep.tree_options.reduce,
        "tree_options": prep.tree_options.as_dict(),
        "trace_options": prep.trace_options.as_dict(),
        "colorings": [c.as_dict() for c in prep.colorings],
        "surfaces": [placed.surface.name for placed in prep.scene.surfaces],
        "camera": {"position": [float(x) for x in prep.camera.position],
                   "look_at": [float(x) for x in prep.camera.look_at],
                   "up": [float(x) for x in prep.camera.up], "fov": float(prep.camera.fov)},
        "framing": None if prep.framing is None else
        {"whole": prep.framing.whole, "note": prep.framing.note},
    }


def with_camera(prep: Prepared, camera) -> Prepared:
    """The prepared scene seen from another camera: the trees and kernels are shared; a
    scene without lights gets the new camera's headlight."""
    lights = list(prep.scene.lights) or [headlight(camera, prep.size)]
    return replace(prep, camera=camera, lights=lights, framing=None)


def render(prep: Prepared, width: int | None = None, height: int | None = None,
           samples: int | None = None, progress=None) -> Image:
    """Render the prepared scene band by band (:func:`render_rows`, :class:`Canvas`);
    ``progress(done_rows, rows)`` is called per band."""
    settings = prep.scene.render
    width = width or settings.width
    height = height or settings.height
    samples = samples or settings.samples
    rays = primary_rays(prep.camera, width, height, samples)
    canvas = Canvas(width, height, samples)
    start = time.perf_counter()
    for first, stop in bands(height):
        canvas.add(render_rows(prep, first, stop, width, height, samples, rays))
        if progress is not None:
            progress(stop, height)
    return canvas.image(summary(prep), time.perf_counter() - start)


def _stats(summary: dict, tally: Tally, width, height, samples, seconds) -> dict:
    kinds = tally.kinds
    rays = sum(kinds.values())
    effects = ["shading"]
    if samples > 1:
        effects.append("antialiasing")
    if kinds["shadow"]:
        effects.append("shadows")
    if kinds["reflection"]:
        effects.append("reflections")
    it = tally.totals[ITERATIONS]
    hits = tally.hits
    out = {
        "scene": summary.get("scene"), "width": width, "height": height, "samples": samples,
        "rays": rays, "primary_rays": kinds["primary"], "shadow_rays": kinds["shadow"],
        "reflection_rays": kinds["reflection"], "hits": hits,
        "newton_iterations": int(it),
        "newton_iterations_per_ray": float(it / rays) if rays else 0.0,
        "newton_iterations_per_hit": float(tally.hit_iterations / hits) if hits else 0.0,
        "nodes_visited_per_ray": float(tally.totals[NODES] / rays) if rays else 0.0,
        "newton_failures": int(tally.totals[FAILURES]),
        "retries": int(tally.totals[RETRIES]),
        "unsettled_rays": tally.unsettled_rays,
    }
    out.update({k: summary.get(k) for k in ("leaves", "parts", "tree_depth",
                                            "compile_seconds", "build_seconds")})
    out.update({
        "trace_seconds": tally.trace_seconds, "render_seconds": seconds,
        "rays_per_second": rays / tally.trace_seconds if tally.trace_seconds else math.inf,
        "enclosure": summary.get("enclosure"), "reduced": summary.get("reduced"),
        "effects": effects,
        "tree_options": summary.get("tree_options"),
        "trace_options": summary.get("trace_options"),
        "surfaces": summary.get("surfaces"),
        "camera": summary.get("camera"),
        "framing": summary.get("framing"),
    })
    return out
