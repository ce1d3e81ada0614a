"""Geometry of the GUI's views: the surface preview, the enclosures of a tree level as one
grid of hexahedra, the leaves' parallelograms, the image panels, and the camera's two forms.

Everything here turns :mod:`core` arrays into pyvista datasets; nothing draws. The enclosures
of thousands of parts are one :class:`pyvista.UnstructuredGrid` of ``VTK_HEXAHEDRON`` cells
with a ``node_id`` cell array (for picking), never one actor per part (ECOSYSTEM.md (a),
"Many parallelepipeds efficiently").

Examples
--------
>>> import numpy as np
>>> grid = hexahedra(np.zeros((1, 3)), np.eye(3)[None])
>>> grid.n_cells, round(grid.volume, 12)
(1, 1.0)
"""

from __future__ import annotations

import math

import numpy as np
import pyvista as pv

from ..core.scene import Camera
from ..core.transform import Transform

#: The corners of the unit cube in VTK's hexahedron order: point k is
#: ``origin + a e1 + b e2 + c e3`` with ``(a, b, c) = HEX_CORNERS[k]``.
HEX_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                        [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=np.float64)


def hexahedra(origin, edges, cell_data: dict | None = None) -> pv.UnstructuredGrid:
    """Parallelepipeds ``origin[i] + a e[i,0] + b e[i,1] + c e[i,2]`` (a, b, c in [0, 1]) as
    one grid of hexahedra, with the given per-cell arrays.

    The edges may be left-handed: the corners are then reordered so that VTK sees a
    positively oriented hexahedron (volumes and picking stay right).
    """
    origin = np.asarray(origin, dtype=np.float64).reshape(-1, 3)
    edges = np.asarray(edges, dtype=np.float64).reshape(-1, 3, 3)
    left = np.linalg.det(edges) < 0
    edges = edges.copy()
    edges[left] = edges[left][:, [1, 0, 2]]
    points = origin[:, None, :] + np.einsum("pk,nkj->npj", HEX_CORNERS, edges)
    cells = np.arange(8 * len(origin), dtype=np.int64).reshape(-1, 8)
    grid = pv.UnstructuredGrid({pv.CellType.HEXAHEDRON: cells}, points.reshape(-1, 3))
    for name, values in (cell_data or {}).items():
        grid.cell_data[name] = np.asarray(values)
    return grid


def axis_boxes(bounds, cell_data: dict | None = None) -> pv.UnstructuredGrid:
    """Axis-aligned boxes ``bounds[i] = [[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]]``."""
    bounds = np.asarray(bounds, dtype=np.float64).reshape(-1, 3, 2)
    lo = bounds[:, :, 0]
    width = bounds[:, :, 1] - bounds[:, :, 0]
    edges = width[:, :, None] * np.eye(3)[None]
    return hexahedra(lo, edges, cell_data)


def placement(where) -> Transform:
    """A surface's placement in the scene as a :class:`core.transform.Transform`: ``where``
    is one already (``Placed.transform``: scale, rotation, matrix) or a translation (3,)."""
    if isinstance(where, Transform):
        return where
    return Transform.compose(translate=tuple(float(x) for x in np.asarray(where).reshape(3)))


def placed_boxes(bounds, where, cell_data: dict | None = None) -> pv.UnstructuredGrid:
    """Axis boxes of a surface's frame (``bounds`` as :func:`axis_boxes`) where the surface
    stands in the scene: under a rotation or scale they are parallelepipeds."""
    tr = placement(where)
    bounds = np.asarray(bounds, dtype=np.float64).reshape(-1, 3, 2)
    width = bounds[:, :, 1] - bounds[:, :, 0]
    edges = width[:, :, None] * np.eye(3)[None]
    return hexahedra(tr.point(bounds[:, :, 0]), tr.vector(edges), cell_data)


def finite_frames(origin, edges) -> np.ndarray:
    """Which frames are drawable: the finite ones (unbounded or empty parts give non-finite
    numbers, docs/formats.rst "Contracts")."""
    ok = np.all(np.isfinite(origin), axis=1) & np.all(np.isfinite(edges), axis=(1, 2))
    return ok


class LevelBoxes:
    """The enclosures of every part of a prepared scene, cut by tree level on demand.

    One instance per tree build; :meth:`grid` of a level is built once (plain numpy, a few
    milliseconds for thousands of parts) and cached, so switching levels only swaps the
    mapper's input.

    Cell arrays of each grid: ``node_id`` (the node in its tree), ``surface`` (the index of
    the placed surface), ``level``, and ``tightness`` (the axis box's volume over the
    enclosure's: how much the parallelepiped gains, Sect. 2).

    ``frames[k]`` is ``(origin, edges, drawable)`` of every node of tree k, placed in the
    scene (``placements[k]``: a :class:`core.transform.Transform` or a translation).
    """

    def __init__(self, trees, placements):
        self.trees = list(trees)
        self.placements = [placement(p) for p in placements]
        self.depth = max(t.depth for t in self.trees)
        self.frames = []
        self._tightness = []
        for tree, tr in zip(self.trees, self.placements, strict=True):
            origin, edges = tree.frames()
            ok = finite_frames(origin, edges)
            with np.errstate(all="ignore"):
                self.frames.append((tr.point(origin), tr.vector(edges), ok))
            box = tree.volumes["volume_box"]
            pp = tree.volumes["volume_parallelepiped"]
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(pp > 0, box / pp, np.nan)
            ratio[~np.isfinite(ratio)] = np.nan
            self._tightness.append(ratio)
        finite = np.concatenate([r[np.isfinite(r) & (r > 0)] for r in self._tightness])
        lo = min(1.0, float(finite.min())) if finite.size else 1.0
        hi = max(2.0, float(finite.max())) if finite.size else 2.0
        self.tightness_range = (lo, hi)
        self._cache: dict[tuple[int, bool], pv.UnstructuredGrid] = {}

    def select(self, k: int, level: int, cover: bool) -> np.ndarray:
        """Node ids of surface ``k`` shown at ``level``: its nodes there, and with ``cover``
        also the leaves above it (so that the boxes cover the whole surface)."""
        tree = self.trees[k]
        sel = tree.level == level
        if cover:
            sel |= (tree.level < level) & tree.is_leaf()
        return np.flatnonzero(sel & self.frames[k][2])

    def grid(self, level: int, cover: bool = False) -> pv.UnstructuredGrid:
        key = (int(level), bool(cover))
        if key not in self._cache:
            parts = {"origin": [], "edges": [], "node_id": [], "surface": [], "level": [],
                     "tightness": []}
            for k, tree in enumerate(self.trees):
                ids = self.select(k, level, cover)
                origin, edges, _ = self.frames[k]
                parts["origin"].append(origin[ids])
                parts["edges"].append(edges[ids])
                parts["node_id"].append(ids.astype(np.int64))
                parts["surface"].append(np.full(len(ids), k, np.int64))
                parts["level"].append(tree.level[ids].astype(np.int64))
                parts["tightness"].append(self._tightness[k][ids])
            joined = {k: np.concatenate(v) for k, v in parts.items()}
            self._cache[key] = hexahedra(
                joined.pop("origin").reshape(-1, 3), joined.pop("edges").reshape(-1, 3, 3),
                joined)
        return self._cache[key]

    def count(self, level: int) -> int:
        """Nodes of all trees at ``level`` (drawable or not)."""
        return int(sum(np.count_nonzero(t.level == level) for t in self.trees))


def surface_preview(surface, params=None, translate=(0.0, 0.0, 0.0),
                    resolution: int = 96) -> pv.DataSet:
    """The surface tessellated on a ``resolution``² grid of (u, v), for orientation only:
    a :class:`pyvista.StructuredGrid` with ``u`` and ``v`` point arrays (points where a
    formula is undefined are dropped), placed by ``translate`` (a translation or a
    :class:`core.transform.Transform`, :func:`placement`)."""
    u = np.linspace(surface.u[0], surface.u[1], resolution)
    v = np.linspace(surface.v[0], surface.v[1], resolution)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    with np.errstate(all="ignore"):
        points, _, _ = surface.evaluate(uu, vv, params)
    points = np.asarray(points, dtype=np.float64).reshape(resolution, resolution, 3)
    with np.errstate(all="ignore"):
        points = placement(translate).point(points)
    finite = np.all(np.isfinite(points), axis=2)
    safe = np.where(finite[..., None], points, 0.0)
    grid = pv.StructuredGrid(safe[..., 0], safe[..., 1], safe[..., 2])
    grid.point_data["u"] = uu.ravel(order="F")
    grid.point_data["v"] = vv.ravel(order="F")
    if not finite.all():
        grid = grid.extract_points(finite.ravel(order="F"), adjacent_cells=False)
    return grid


def part_patch(surface, domain, params=None, translate=(0.0, 0.0, 0.0),
               resolution: int = 17) -> pv.DataSet:
    """The surface over one part's domain ``[u_lo, u_hi, v_lo, v_hi]``."""
    sub = _Domain(surface, (domain[0], domain[1]), (domain[2], domain[3]))
    return surface_preview(sub, params, translate, resolution)


class _Domain:
    """A surface seen over a sub-rectangle (what :func:`surface_preview` needs of it)."""

    def __init__(self, surface, u, v):
        self.surface, self.u, self.v = surface, u, v

    def evaluate(self, u, v, params=None):
        return self.surface.evaluate(u, v, params)


def parallelograms(tree, translate=(0.0, 0.0, 0.0)) -> pv.PolyData:
    """The leaves' approximating parallelograms ``s0 + a s_u + b s_v``, ``|a| <= h_u``,
    ``|b| <= h_v`` (the tangent planes of Sect. 2, Fig. 7 of the paper: gaps and all)."""
    leaves = np.flatnonzero(tree.leaf_index >= 0)
    corners = tree.parallelograms()
    ok = np.all(np.isfinite(corners), axis=(1, 2))
    corners = placement(translate).point(corners[ok])
    n = len(corners)
    faces = np.hstack([np.full((n, 1), 4), np.arange(4 * n).reshape(n, 4)]).ravel()
    poly = pv.PolyData(corners.reshape(-1, 3), faces=faces)
    poly.cell_data["node_id"] = leaves[ok]
    return poly


def image_quad(width: int, height: int) -> pv.PolyData:
    """The panel of a ``width × height`` image: one textured quad spanning
    ``[0, width/height] × [0, 1]`` whatever the resolution, so that a low-resolution pass and
    the full one share the panel's camera (and a texture draws far faster than one cell per
    pixel on a software renderer)."""
    aspect = width / height
    quad = pv.PolyData(np.array([[0.0, 0.0, 0.0], [aspect, 0.0, 0.0], [aspect, 1.0, 0.0],
                                 [0.0, 1.0, 0.0]]), faces=[4, 0, 1, 2, 3])
    quad.active_texture_coordinates = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0],
                                                [0.0, 1.0]])
    return quad


def image_texture(colours) -> pv.Texture:
    """A texture of display colours ``(H, W, 3)`` in [0, 1] (row 0 on top), drawn with
    nearest-neighbour sampling so that pixels stay square."""
    data = np.ascontiguousarray(np.round(np.clip(colours, 0.0, 1.0) * 255).astype(np.uint8))
    texture = pv.Texture(data)
    texture.interpolate = False
    return texture


def camera_from_view(view_camera) -> Camera:
    """The ray tracer's camera (docs/formats.rst "Camera") from a pyvista camera: the same eye,
    focal point, up and vertical field of view."""
    return Camera(tuple(map(float, view_camera.position)),
                  tuple(map(float, view_camera.focal_point)),
                  tuple(map(float, view_camera.up)), float(view_camera.view_angle))


def set_view_camera(view_camera, camera: Camera) -> None:
    """Point a pyvista camera like ``camera`` (vertical field of view, as VTK's)."""
    view_camera.position = tuple(map(float, camera.position))
    view_camera.focal_point = tuple(map(float, camera.look_at))
    view_camera.up = tuple(map(float, camera.up))
    view_camera.view_angle = float(camera.fov)


def headlight_position(camera: Camera, size: float) -> tuple[float, float, float]:
    """Where a scene without lights gets its light: beside the camera, up and to the right
    (as :func:`core.render.prepare` places it), so that it follows the view."""
    pos = np.asarray(camera.position, dtype=np.float64)
    f = np.asarray(camera.look_at, dtype=np.float64) - pos
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(camera.up, dtype=np.float64))
    r /= np.linalg.norm(r)
    w = np.cross(r, f)
    return tuple((pos + 0.3 * size * (r + w)).tolist())


def _image_scale(panel_aspect: float, aspect: float, margin: float) -> float:
    """Half the height, in image heights, that a panel of ``panel_aspect`` shows when it
    frames content ``[0, aspect] × [0, 1]`` with ``margin`` (the parallel scale)."""
    return margin * 0.5 * max(1.0, aspect / max(1e-9, panel_aspect))


def fit_image_camera(renderer, aspect: float, margin: float = 1.02) -> None:
    """Frame an image panel ``[0, aspect] × [0, 1]`` in its renderer, parallel projection."""
    cam = renderer.camera
    cam.parallel_projection = True
    cam.focal_point = (0.5 * aspect, 0.5, 0.0)
    cam.position = (0.5 * aspect, 0.5, 10.0)
    cam.up = (0.0, 1.0, 0.0)
    x0, y0, x1, y1 = renderer.GetViewport()
    w, h = renderer.GetRenderWindow().GetSize() if renderer.GetRenderWindow() else (1, 1)
    panel = max(1e-9, (x1 - x0) * w) / max(1e-9, (y1 - y0) * h)
    cam.parallel_scale = _image_scale(panel, aspect, margin)
    renderer.ResetCameraClippingRange()


def image_pixels(panel_width: float, panel_height: float, aspect: float, room: float = 1.0,
                 margin: float = 1.02) -> tuple[int, int]:
    """Width and height in screen pixels of an image of ``aspect`` (width over height) in a
    panel of ``panel_width × panel_height`` pixels framed as :func:`fit_image_camera` frames
    content ``room`` times wider than the image: the size of a render that puts one ray on
    each pixel it is shown on.

    Examples
    --------
    >>> image_pixels(400, 375, 400 / 375, room=1.24, margin=1.16)
    (277, 260)
    """
    scale = _image_scale(panel_width / max(1e-9, panel_height), aspect * room, margin)
    height = max(1, int(panel_height / (2.0 * scale)))
    return max(1, int(round(height * aspect))), height


def level_ticks(depth: int, most: int = 8) -> int:
    """How many tick labels a level legend over [0, depth] gets: at most ``most``, each on
    a whole level where that can be.

    Examples
    --------
    >>> level_ticks(12), level_ticks(7), level_ticks(16), level_ticks(1)
    (7, 8, 5, 2)
    """
    depth = max(1, int(depth))
    for n in range(min(most, depth + 1), 1, -1):
        if depth % (n - 1) == 0:
            return n
    return 2


def scale_top(values) -> float:
    """Top of a heatmap's colour scale: the 99.5th percentile (at least 1), so that a few
    retried rays do not flatten the rest (as ``paratrace render --heatmap``)."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return 1.0
    return max(1.0, float(math.ceil(np.percentile(values, 99.5))))
