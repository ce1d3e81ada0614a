"""Colouring a surface by what its parametrisation and its geometry say (``color_by``).

The ray tracer finds, per pixel, the surface and its (u, v) (Sect. 4 of Barth, Lieger and
Schindler 1994); everything here is computed afterwards, per hit, vectorised:

* ``uv`` — a checker board or iso-parameter stripes with a period per direction, the way the
  paper's figures and VTK's parametric sources show a parametrisation;
* ``normal`` — the unit normal s_u × s_v of the placed surface as a colour (0.5 + 0.5·n);
* ``gaussian_curvature`` and ``mean_curvature`` — from the exact first and second
  derivatives (automatic differentiation to second order, :func:`core.autodiff.second_tangents`),
  with the fundamental forms E, F, G and L, M, N (do Carmo, Sect. 3-3):
  K = (LN − M²)/(EG − F²), H = (EN − 2FM + GL)/(2(EG − F²)), the normal s_u × s_v/|s_u × s_v|
  (so H's sign follows the parametrisation's orientation);
* ``area`` — the area element |s_u × s_v|, which vanishes at poles, pinch points and folds;
* ``iterations`` and ``nodes`` — the per-pixel counters of the tracer over the shaded surface.

All geometric quantities are those of the surface *as placed* (:mod:`core.transform`): its
derivatives are mapped by the placement's linear part before the forms are taken. A mode
that maps a number uses a colour map (:data:`DIVERGING` for the curvatures, :data:`SEQUENTIAL`
otherwise) over a range (``color_range``, or :func:`auto_range` of the surface), reported
with the image so that a colour bar can be drawn.

Examples
--------
>>> import numpy as np
>>> su, sv = np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]])
>>> suu, suv, svv = np.array([[0, 0, 1.0]]), np.zeros((1, 3)), np.array([[0, 0, 1.0]])
>>> k, h = curvatures(su, sv, suu, suv, svv)
>>> float(k[0]), float(h[0])
(1.0, 1.0)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Modes that map a number through a colour map.
MAPPED = ("gaussian_curvature", "mean_curvature", "area", "iterations", "nodes")
#: Modes whose number is a per-pixel counter of the tracer, mapped after the image is whole.
COUNTERS = ("iterations", "nodes")
#: What each mapped mode's colour bar says.
LABELS = {"gaussian_curvature": "Gaussian curvature K", "mean_curvature": "mean curvature H",
          "area": "area element |s_u x s_v|", "iterations": "Newton iterations per pixel",
          "nodes": "tree nodes visited per pixel"}

#: Display (sRGB-encoded) colours of matplotlib's "coolwarm" at 0, 1/32, …, 1: the
#: curvatures' diverging map, 0 in the middle (tests/test_coloring.py checks the table
#: against matplotlib; core/ imports numpy only).
DIVERGING = np.array([
    [0.2298, 0.2987, 0.7537], [0.2664, 0.3533, 0.8016], [0.3042, 0.4069, 0.8453],
    [0.3433, 0.4594, 0.8841], [0.3837, 0.5102, 0.9178], [0.4252, 0.5591, 0.9461],
    [0.4677, 0.6056, 0.9685], [0.5108, 0.6494, 0.9851], [0.5543, 0.6901, 0.9955],
    [0.5978, 0.7273, 0.9998], [0.6408, 0.7608, 0.9978], [0.6831, 0.7900, 0.9898],
    [0.7240, 0.8149, 0.9757], [0.7634, 0.8351, 0.9557], [0.8006, 0.8504, 0.9300],
    [0.8353, 0.8605, 0.8990], [0.8674, 0.8644, 0.8626], [0.8995, 0.8475, 0.8178],
    [0.9256, 0.8255, 0.7711], [0.9455, 0.7986, 0.7231], [0.9595, 0.7670, 0.6741],
    [0.9675, 0.7308, 0.6247], [0.9697, 0.6905, 0.5751], [0.9660, 0.6461, 0.5259],
    [0.9567, 0.5980, 0.4773], [0.9417, 0.5464, 0.4297], [0.9214, 0.4914, 0.3834],
    [0.8959, 0.4331, 0.3387], [0.8654, 0.3711, 0.2958], [0.8302, 0.3047, 0.2549],
    [0.7906, 0.2314, 0.2162], [0.7468, 0.1400, 0.1800], [0.7057, 0.0156, 0.1502]])
#: Display colours of matplotlib's "viridis" at 0, 1/32, …, 1: the map of areas and counters.
SEQUENTIAL = np.array([
    [0.2670, 0.0049, 0.3294], [0.2770, 0.0503, 0.3757], [0.2823, 0.0950, 0.4173],
    [0.2829, 0.1359, 0.4534], [0.2788, 0.1755, 0.4834], [0.2706, 0.2141, 0.5071],
    [0.2590, 0.2515, 0.5247], [0.2450, 0.2877, 0.5373], [0.2297, 0.3224, 0.5457],
    [0.2143, 0.3556, 0.5512], [0.1994, 0.3876, 0.5546], [0.1856, 0.4186, 0.5568],
    [0.1727, 0.4488, 0.5579], [0.1607, 0.4785, 0.5581], [0.1490, 0.5081, 0.5573],
    [0.1378, 0.5375, 0.5549], [0.1276, 0.5669, 0.5506], [0.1206, 0.5964, 0.5436],
    [0.1206, 0.6258, 0.5335], [0.1323, 0.6550, 0.5197], [0.1579, 0.6838, 0.5017],
    [0.1966, 0.7118, 0.4792], [0.2461, 0.7389, 0.4520], [0.3041, 0.7647, 0.4199],
    [0.3692, 0.7889, 0.3829], [0.4401, 0.8111, 0.3410], [0.5160, 0.8312, 0.2943],
    [0.5958, 0.8487, 0.2433], [0.6785, 0.8637, 0.1895], [0.7624, 0.8764, 0.1371],
    [0.8456, 0.8873, 0.0997], [0.9261, 0.8973, 0.1041], [0.9932, 0.9062, 0.1439]])
#: Dark share of the uv pattern (its second colour is this times the base colour).
PATTERN_DARK = 0.35
#: Width of a stripe of the ``stripes`` pattern, as a share of the period.
STRIPE_WIDTH = 0.12
#: Grid of (u, v) samples per direction from which :func:`auto_range` estimates a range.
RANGE_SAMPLES = 64
#: Share of those samples a mapped range covers (the rest, poles and spikes, saturate).
RANGE_QUANTILE = 0.95


def _knots(table: np.ndarray) -> np.ndarray:
    """Positions 0..1 of a colour map's rows."""
    return np.linspace(0.0, 1.0, len(table))


def colormap(name: str) -> np.ndarray:
    """The display colour table of a mapped mode (rows of sRGB-encoded RGB in [0, 1])."""
    return DIVERGING if name in ("gaussian_curvature", "mean_curvature") else SEQUENTIAL


def map_values(values, lo: float, hi: float, table: np.ndarray) -> np.ndarray:
    """Linear colours (not sRGB-encoded) of ``values`` on the colour map ``table`` over
    ``[lo, hi]`` (saturating beyond it; NaN at the middle), shape ``values.shape + (3,)``."""
    x = np.asarray(values, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        s = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    s = np.where(np.isfinite(s), s, 0.5)
    knots = _knots(table)
    display = np.stack([np.interp(s, knots, table[:, c]) for c in range(3)], axis=-1)
    return srgb_decode(display)


def srgb_decode(encoded) -> np.ndarray:
    """The inverse sRGB transfer function (IEC 61966-2-1): display colour to linear."""
    c = np.clip(np.asarray(encoded, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def curvatures(su, sv, suu, suv, svv):
    """Gaussian and mean curvature from the first and second derivatives, arrays ``(n, 3)``
    (the fundamental forms; see the module docstring). NaN where s_u × s_v = 0."""
    e = np.einsum("ij,ij->i", su, su)
    f = np.einsum("ij,ij->i", su, sv)
    g = np.einsum("ij,ij->i", sv, sv)
    n = np.cross(su, sv)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        n = n / np.linalg.norm(n, axis=1)[:, None]
        big_l = np.einsum("ij,ij->i", suu, n)
        big_m = np.einsum("ij,ij->i", suv, n)
        big_n = np.einsum("ij,ij->i", svv, n)
        det = e * g - f * f
        k = (big_l * big_n - big_m * big_m) / det
        h = (e * big_n - 2.0 * f * big_m + g * big_l) / (2.0 * det)
    bad = ~(det > 0)
    k[bad] = np.nan
    h[bad] = np.nan
    return k, h


def surface_values(placed, params, u, v, mode: str) -> np.ndarray:
    """The number ``mode`` maps at the points ``(u, v)`` of a placed surface
    (:class:`core.scene.PlacedSurface`), in the scene's frame."""
    s = placed.surface
    _, su, sv = s.evaluate(u, v, params)
    a = placed.transform
    su, sv = a.vector(su), a.vector(sv)
    if mode == "area":
        with np.errstate(invalid="ignore", over="ignore"):
            return np.linalg.norm(np.cross(su, sv), axis=-1)
    suu, suv, svv = (a.vector(d) for d in s.second_derivatives(u, v, params))
    k, h = curvatures(su, sv, suu, suv, svv)
    return k if mode == "gaussian_curvature" else h


def auto_range(placed, params) -> tuple[float, float]:
    """A range for a mapped mode of a surface when its scene gives none: over a
    :data:`RANGE_SAMPLES`² grid of the domain, the :data:`RANGE_QUANTILE` quantile of |K|
    or |H| (a range symmetric about 0) or of the area element (from 0)."""
    s = placed.surface
    n = RANGE_SAMPLES
    u = s.u[0] + (np.arange(n) + 0.5) / n * (s.u[1] - s.u[0])
    v = s.v[0] + (np.arange(n) + 0.5) / n * (s.v[1] - s.v[0])
    uu, vv = np.meshgrid(u, v)
    x = surface_values(placed, params, uu.ravel(), vv.ravel(), placed.color_by)
    x = np.abs(x[np.isfinite(x)])
    top = float(np.quantile(x, RANGE_QUANTILE)) if x.size else 1.0
    if not (np.isfinite(top) and top > 0):
        top = float(x.max()) if x.size and np.isfinite(x.max()) and x.max() > 0 else 1.0
    return (0.0, top) if placed.color_by == "area" else (-top, top)


def uv_pattern(u, v, placed) -> np.ndarray:
    """The pattern's dark share per point: 1 on the base colour's cells, :data:`PATTERN_DARK`
    on the others (a checker board, or stripes along the iso-parameter lines)."""
    pu, pv = placed.period
    s = placed.surface
    a = (np.asarray(u) - s.u[0]) / pu
    b = (np.asarray(v) - s.v[0]) / pv
    if placed.uv_pattern == "checker":
        dark = (np.floor(a) + np.floor(b)) % 2 == 1
    else:
        dark = (a - np.floor(a) < STRIPE_WIDTH) | (b - np.floor(b) < STRIPE_WIDTH)
    return np.where(dark, PATTERN_DARK, 1.0)


@dataclass(frozen=True)
class Coloring:
    """How a prepared scene colours one surface: its mode and, for a mapped mode, the range
    (given or estimated) and the colour table."""

    mode: str
    range: tuple[float, float] | None = None

    @property
    def label(self) -> str:
        return LABELS.get(self.mode, self.mode)

    def as_dict(self) -> dict:
        """For the statistics and the EXR's metadata (what a colour bar needs)."""
        out = {"color_by": self.mode}
        if self.range is not None:
            out.update(range=list(self.range), label=self.label)
        return out


def coloring(placed, params) -> Coloring:
    """The :class:`Coloring` of a placed surface (a counter's range comes with the image)."""
    mode = placed.color_by
    if mode in MAPPED and mode not in COUNTERS:
        return Coloring(mode, placed.color_range or auto_range(placed, params))
    return Coloring(mode, placed.color_range if mode in COUNTERS else None)


def base_colors(placed, coloring_: Coloring, params, uv, back) -> np.ndarray:
    """The diffuse colour of the hits ``uv`` (n, 2) on one placed surface; ``back`` (n,)
    says which hits see the back side. Counters are white here: their map multiplies the
    shading once the whole image is known (:func:`counter_overlay`)."""
    n = len(uv)
    side = np.where(back[:, None], np.asarray(placed.back), np.asarray(placed.color))
    mode = coloring_.mode
    if mode == "constant":
        return side
    if mode in COUNTERS:
        return np.ones((n, 3))
    u, v = uv[:, 0], uv[:, 1]
    if mode == "uv":
        return side * uv_pattern(u, v, placed)[:, None]
    if mode == "normal":
        _, su, sv = placed.surface.evaluate(u, v, params)
        nrm = placed.transform.normal(np.cross(su, sv))
        with np.errstate(invalid="ignore", divide="ignore"):
            nrm = nrm / np.linalg.norm(nrm, axis=1)[:, None]
        return srgb_decode(np.nan_to_num(0.5 + 0.5 * nrm, nan=0.5))
    lo, hi = coloring_.range
    return map_values(surface_values(placed, params, u, v, mode), lo, hi, colormap(mode))


def counter_range(counts) -> tuple[float, float]:
    """The range of a counter's map when the scene gives none: 0 to the
    :data:`RANGE_QUANTILE` quantile of the counts over the surface's pixels (the few pixels
    beyond, silhouettes and retries, saturate)."""
    counts = np.asarray(counts, dtype=np.float64)
    top = float(np.quantile(counts, RANGE_QUANTILE)) if counts.size else 1.0
    return 0.0, top if top > 0 else 1.0


def counter_overlay(rgb, counts, mask, lo: float, hi: float) -> np.ndarray:
    """The shaded grey of ``mask``'s pixels times the colour of their counter ``counts``."""
    out = np.array(rgb, dtype=np.float64)
    colour = map_values(counts[mask], lo, hi, SEQUENTIAL)
    out[mask] = out[mask] * colour
    return out
