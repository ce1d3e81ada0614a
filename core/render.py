"""Rendering a scene: primary rays, Blinn–Phong shading, shadows and mirrors (Sect. 4–5).

The image is rendered in bands of rows, wavefront style: all rays of a band are generated
(:mod:`core.camera`), intersected with every surface's tree in parallel numba code
(:func:`core.intersect.trace`), the nearest hit per ray is shaded, and the secondary rays the
scene calls for are traced as the next wave. **Only the effects a scene calls for are
simulated**: shadow rays only toward lights with ``shadows = true``, reflection rays only from
surfaces with ``mirror > 0`` (up to ``max_bounces``), several samples per pixel only when
``samples > 1``; the statistics count every kind of ray, so that this is visible.

Surfaces are two-sided: the normal is turned to face the ray, and the back side has its own
colour (:attr:`core.scene.PlacedSurface.back`). A scene without lights gets one headlight
beside the camera, without shadows (docs/formats.rst).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .camera import diagonal, framing_camera, primary_rays, tree_box
from .config import TraceOptions, TreeOptions
from .intersect import COUNT_FIELDS, FAILURES, ITERATIONS, NODES, RETRIES, trace
from .scene import Light, Scene
from .tree import Tree
from .tree_cache import cached_tree

#: Blinn–Phong constants: ambient share, specular weight and exponent.
AMBIENT = 0.12
SPECULAR = 0.25
SHININESS = 40.0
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
    trees, kernels = [], []
    compile_s = build_s = 0.0
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for placed in scene.surfaces:
        k = placed.surface.kernels()
        compile_s += k.seconds
        tree, built = cached_tree(placed.surface, tree_options, placed.params or None)
        compile_s += built.compile_seconds         # numba's lazy compiles, not the build
        build_s += built.build_seconds
        trees.append(tree)
        kernels.append(k)
        b_lo, b_hi = _bounds(tree)
        lo = np.minimum(lo, b_lo + placed.translate)
        hi = np.maximum(hi, b_hi + placed.translate)
    if not np.all(np.isfinite(lo) & np.isfinite(hi)):
        lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    size = min(diagonal(lo, hi), np.finfo(float).max) or 1.0
    camera = scene.camera or framing_camera(lo, hi)
    lights = list(scene.lights) or [_headlight(camera, size)]
    return Prepared(scene, trees, kernels, camera, lights, size, compile_s, build_s,
                    tree_options, trace_options)


def _bounds(tree: Tree):
    """An axis box around the surface's finite part (:func:`core.camera.tree_box`): the
    centres and corners s0 ± h_u s_u ± h_v s_v of the leaves' parallelograms (a plane is one
    leaf: its centre alone would be a point); a bounded surface keeps its whole bounding
    box, the spikes of a pole (tan u, 1/(u - v)) are cut."""
    return tree_box(tree)


def _headlight(camera, size: float) -> Light:
    from .camera import frame

    f, r, w = frame(camera)
    pos = np.asarray(camera.position) + 0.3 * size * (r + w)
    return Light(tuple(pos.tolist()), 1.0, False)


class _Counter:
    """Ray counts by kind, and the per-ray counters summed per pixel."""

    def __init__(self):
        self.kinds = {"primary": 0, "shadow": 0, "reflection": 0}
        self.totals = np.zeros(COUNT_FIELDS, np.int64)
        self.trace_seconds = 0.0


def nearest(prep: Prepared, o, d, tmin=0.0, tmax=np.inf):
    """The nearest hit of rays ``o + t d`` over all surfaces of a prepared scene.

    Returns ``(t, uv, normal, surface, counts)``: t (inf for a miss), (u, v), the
    unnormalised normal s_u × s_v, the surface's index (-1 for a miss), and the per-ray
    counters of :func:`core.intersect.trace` summed over the surfaces. Each surface is traced
    only up to the nearest hit found so far.
    """
    n = len(d)
    t = np.full(n, np.inf)
    uv = np.full((n, 2), np.nan)
    nrm = np.full((n, 3), np.nan)
    idx = np.full(n, -1, np.int64)
    total = np.zeros((n, COUNT_FIELDS), np.int64)
    for k, (placed, tree, kern) in enumerate(zip(prep.scene.surfaces, prep.trees,
                                                prep.kernels, strict=True)):
        hits, counts = trace(tree, kern, o - np.asarray(placed.translate), d, tmin,
                             np.minimum(tmax, t), prep.trace_options)
        better = hits[:, 0] < t
        t[better] = hits[better, 0]
        uv[better] = hits[better, 1:3]
        nrm[better] = hits[better, 3:6]
        idx[better] = k
        total += counts
    return t, uv, nrm, idx, total


def _nearest(prep: Prepared, o, d, tmin, tmax, pixel, per_pixel, counter, kind):
    """:func:`nearest`, with the counters added per pixel and in total; returns (t, uv, n,
    surface index, Newton iterations per ray)."""
    counter.kinds[kind] += len(d)
    start = time.perf_counter()
    t, uv, nrm, idx, counts = nearest(prep, o, d, tmin, tmax)
    np.add.at(per_pixel, pixel, counts)
    counter.totals += counts.sum(axis=0)
    counter.trace_seconds += time.perf_counter() - start
    return t, uv, nrm, idx, counts[:, ITERATIONS]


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
        hits, counts = trace(tree, kern, o[todo] - np.asarray(placed.translate), d[todo],
                             tmin, tmax[todo], prep.trace_options, any_hit=True)
        blocked[np.flatnonzero(todo)[hits[:, 0] < np.inf]] = True
        np.add.at(per_pixel, pixel[todo], counts)
        counter.totals += counts.sum(axis=0)
    counter.trace_seconds += time.perf_counter() - start
    return blocked


def _shade(prep: Prepared, o, d, t, nrm, idx, pixel, per_pixel, counter, depth):
    """Colour of each ray (hit or background), following mirrors up to max_bounces."""
    scene = prep.scene
    n = len(d)
    color = np.tile(np.asarray(scene.render.background, dtype=np.float64), (n, 1))
    hit = idx >= 0
    if not hit.any():
        return color
    h = np.flatnonzero(hit)
    p = o[h] + t[h, None] * d[h]
    nn = nrm[h]
    length = np.linalg.norm(nn, axis=1)
    good = length > 0
    nn[good] /= length[good, None]
    nn[~good] = -d[h][~good]                     # a degenerate normal: face the ray
    back = np.einsum("ij,ij->i", nn, d[h]) > 0
    nn[back] *= -1.0
    front = np.array([s.color for s in scene.surfaces])
    rear = np.array([s.back for s in scene.surfaces])
    base = np.where(back[:, None], rear[idx[h]], front[idx[h]])
    local = AMBIENT * base
    for light in prep.lights:
        to = np.asarray(light.position, dtype=np.float64) - p
        dist = np.linalg.norm(to, axis=1)
        ldir = to / np.maximum(dist, 1e-300)[:, None]
        lam = np.einsum("ij,ij->i", nn, ldir)
        lit = lam > 0
        if light.shadows and lit.any():
            sel = np.flatnonzero(lit)
            blocked = _occluded(prep, p[sel], ldir[sel], dist[sel] * (1 - 1e-9), pixel[h][sel],
                                per_pixel, counter)
            lit[sel[blocked]] = False
        half = ldir - d[h]
        half /= np.maximum(np.linalg.norm(half, axis=1), 1e-300)[:, None]
        spec = np.maximum(np.einsum("ij,ij->i", nn, half), 0.0) ** SHININESS
        contrib = light.intensity * (base * np.maximum(lam, 0.0)[:, None]
                                     + SPECULAR * spec[:, None])
        local += np.where(lit[:, None], contrib, 0.0)
    mirror = np.array([s.mirror for s in scene.surfaces])[idx[h]]
    color[h] = local
    bounce = (mirror > 0) & (depth < scene.render.max_bounces)
    if bounce.any():
        sel = np.flatnonzero(bounce)
        rd = d[h][sel] - 2.0 * np.einsum("ij,ij->i", d[h][sel], nn[sel])[:, None] * nn[sel]
        ro = p[sel]
        rpix = pixel[h][sel]
        tmin = SECONDARY_TMIN * prep.size
        rt, _, rn, ri, _ = _nearest(prep, ro, rd, tmin, np.inf, rpix, per_pixel, counter,
                                 "reflection")
        rc = _shade(prep, ro, rd, rt, rn, ri, rpix, per_pixel, counter, depth + 1)
        m = mirror[sel, None]
        color[h[sel]] = (1.0 - m) * local[sel] + m * rc
    return color


def render(prep: Prepared, width: int | None = None, height: int | None = None,
           samples: int | None = None, progress=None) -> Image:
    """Render the prepared scene; ``progress(done_rows, rows)`` is called per band."""
    settings = prep.scene.render
    width = width or settings.width
    height = height or settings.height
    samples = samples or settings.samples
    origin, dirs = primary_rays(prep.camera, width, height, samples)
    rgb = np.zeros((height, width, 3))
    alpha = np.zeros((height, width))
    depth = np.full((height, width), np.inf)
    normal = np.full((height, width, 3), np.nan)
    uv = np.full((height, width, 2), np.nan)
    index = np.full((height, width), -1, np.int32)
    per_pixel = np.zeros((height * width, COUNT_FIELDS), np.int64)
    counter = _Counter()
    hits = 0
    hit_iterations = 0
    start = time.perf_counter()
    for row in range(0, height, BAND_ROWS):
        rows = slice(row, min(height, row + BAND_ROWS))
        nr = rows.stop - rows.start
        d = dirs[rows].reshape(-1, 3)
        o = np.broadcast_to(origin, d.shape).copy()
        pixel = np.repeat(np.arange(rows.start * width, rows.stop * width), samples)
        t, puv, pn, pi, iters = _nearest(prep, o, d, 0.0, np.inf, pixel, per_pixel, counter,
                                         "primary")
        hit = pi >= 0
        hits += int(hit.sum())
        hit_iterations += int(iters[hit].sum())
        color = _shade(prep, o, d, t, pn, pi, pixel, per_pixel, counter, 0)
        s = samples
        rgb[rows] = color.reshape(nr, width, s, 3).mean(axis=2)
        alpha[rows] = hit.reshape(nr, width, s).mean(axis=2)
        # the first sample's hit gives the pixel's data
        first = np.arange(0, len(d), s)
        tt = t[first].reshape(nr, width)
        depth[rows] = tt
        nn = pn[first]
        length = np.linalg.norm(nn, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            nn = nn / length
        flat = (length[:, 0] == 0) | ~np.isfinite(length[:, 0])
        flat &= np.isfinite(t[first])
        nn[flat] = -d[first][flat]               # no normal at the hit (a pinch point)
        flip = np.einsum("ij,ij->i", nn, d[first]) > 0
        nn[flip] *= -1.0
        normal[rows] = nn.reshape(nr, width, 3)
        uv[rows] = puv[first].reshape(nr, width, 2)
        index[rows] = pi[first].reshape(nr, width)
        if progress is not None:
            progress(rows.stop, height)
    seconds = time.perf_counter() - start
    per = per_pixel.reshape(height, width, COUNT_FIELDS)
    image = Image(rgb, alpha, depth, normal, uv, index, per[..., ITERATIONS],
                  per[..., NODES])
    image.stats = _stats(prep, image, counter, width, height, samples, hits, hit_iterations,
                         seconds)
    return image


def _stats(prep: Prepared, image: Image, counter: _Counter, width, height, samples, hits,
           hit_iterations, seconds) -> dict:
    kinds = counter.kinds
    rays = sum(kinds.values())
    effects = ["shading"]
    if samples > 1:
        effects.append("antialiasing")
    if kinds["shadow"]:
        effects.append("shadows")
    if kinds["reflection"]:
        effects.append("reflections")
    it = counter.totals[ITERATIONS]
    return {
        "scene": prep.scene.name, "width": width, "height": height, "samples": samples,
        "rays": rays, "primary_rays": kinds["primary"], "shadow_rays": kinds["shadow"],
        "reflection_rays": kinds["reflection"], "hits": hits,
        "newton_iterations": int(it),
        "newton_iterations_per_ray": float(it / rays) if rays else 0.0,
        "newton_iterations_per_hit": float(hit_iterations / hits) if hits else 0.0,
        "nodes_visited_per_ray": float(counter.totals[NODES] / rays) if rays else 0.0,
        "newton_failures": int(counter.totals[FAILURES]),
        "retries": int(counter.totals[RETRIES]),
        "leaves": int(sum(t.leaves for t in prep.trees)),
        "parts": int(sum(t.parts for t in prep.trees)),
        "tree_depth": int(max(t.depth for t in prep.trees)),
        "compile_seconds": prep.compile_seconds, "build_seconds": prep.build_seconds,
        "trace_seconds": counter.trace_seconds, "render_seconds": seconds,
        "rays_per_second": rays / counter.trace_seconds if counter.trace_seconds else math.inf,
        "enclosure": prep.tree_options.enclosure, "reduced": prep.tree_options.reduce,
        "effects": effects,
        "tree_options": prep.tree_options.as_dict(),
        "trace_options": prep.trace_options.as_dict(),
    }
