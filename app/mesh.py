"""Meshes out (``paratrace mesh``): the tessellations of :mod:`core.mesh` as pyvista data and
as files (``.vtp``, ``.vtk``, ``.ply``, ``.obj``, ``.stl``, ``.glb``).

Every mesh is a :class:`pyvista.PolyData` of triangles whose vertices are points s(u, v) of the
surface, with the point arrays ``Normals`` (unit ``s_u × s_v``, the active normals) and ``uv``
(the surface parameters, also the active texture coordinates, so that OBJ, PLY and glTF carry
them), and the cell array ``surface`` (the index of the scene's surface). Two kinds:

* **adaptive** (``max_error``): within a proven distance E of the surface both ways, without
  cracks; closed surfaces have their seam's vertices twice, at the same points (one per side,
  each with its own (u, v)), which ``clean()`` merges (see :mod:`core.mesh`);
* **uniform** (``grid``): the N × N grid of (u, v) of the GUI's preview
  (:func:`app.gui_views.surface_preview`), two triangles per cell; no error bound.

Examples
--------
>>> from paratrace.core.scene import load_surface
>>> m = adaptive_mesh(load_surface("torus"), max_error=0.01)
>>> sorted(m.point_data.keys()), m.is_all_triangles
(['Normals', 'uv'], True)
>>> grid_mesh(load_surface("torus"), 8).n_cells
128
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyvista as pv

from ..core import mesh as core_mesh
from ..core.scene import Scene, Surface
from .files import atomic_path
from .gui_views import placement, surface_preview

#: The file formats of :func:`write_mesh`, by suffix.
FORMATS = (".vtp", ".vtk", ".ply", ".obj", ".stl", ".glb")


def polydata(points, uv, normals, triangles, surface_index: int = 0) -> pv.PolyData:
    """A triangle :class:`pyvista.PolyData` with ``Normals`` and ``uv`` point arrays."""
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    faces = np.hstack([np.full((len(triangles), 1), 3, np.int64), triangles]).ravel()
    poly = pv.PolyData(np.asarray(points, dtype=np.float64), faces=faces)
    poly.point_data["Normals"] = np.asarray(normals, dtype=np.float64)
    poly.point_data.active_normals_name = "Normals"
    poly.point_data["uv"] = np.asarray(uv, dtype=np.float64)
    poly.active_texture_coordinates = np.asarray(uv, dtype=np.float64)
    poly.point_data.pop("Texture Coordinates", None)
    poly.point_data.active_texture_coordinates_name = "uv"
    poly.cell_data["surface"] = np.full(len(triangles), surface_index, np.int64)
    return poly


def adaptive_mesh(surface: Surface, max_error: float, params=None, tree=None,
                  translate=(0.0, 0.0, 0.0)) -> pv.PolyData:
    """The adaptive tessellation of :func:`core.mesh.tessellate` within ``max_error``.

    Parameters
    ----------
    surface : Surface
    max_error : float
        Largest distance between mesh and surface, both ways (proven, see :mod:`core.mesh`).
    params : dict or sequence, optional
        Parameter values; default the surface's own.
    tree : core.tree.Tree, optional
        A tree of the surface whose halvings the cells follow.
    translate : (3,) float or core.transform.Transform
        The surface's placement in the scene (``Placed.transform``); ``max_error`` is then a
        distance in the scene (the frame's tolerance divided by the map's largest stretch).

    Returns
    -------
    pyvista.PolyData
        Field data: ``max_error`` (asked), ``error_bound`` (the largest proven cell bound),
        ``unproven_cells`` (cells left above ``max_error`` at a limit, normally 0).
    """
    tr = placement(translate)
    stretch = tr.scale_factor
    m = core_mesh.tessellate(surface, max_error / stretch, params, tree)
    points, normals = _placed(tr, m.points, m.normals)
    poly = polydata(points, m.uv, normals, m.triangles)
    poly.field_data["max_error"] = [float(max_error)]
    poly.field_data["error_bound"] = [m.bound_max * stretch]
    poly.field_data["unproven_cells"] = [m.unproven]
    return poly


def grid_mesh(surface: Surface, n: int, params=None,
              translate=(0.0, 0.0, 0.0)) -> pv.PolyData:
    """A uniform ``n × n`` grid of (u, v) cells, two triangles each (2 n² triangles)."""
    if n < 1:
        raise ValueError(f"grid must be >= 1, got {n!r}")
    preview = surface_preview(surface, params, translate, resolution=n + 1)
    tri = preview.extract_surface(algorithm=None).triangulate()
    u = np.asarray(tri.point_data["u"])
    v = np.asarray(tri.point_data["v"])
    faces = tri.faces.reshape(-1, 4)[:, 1:]
    points, uv, normals, faces = core_mesh.points_normals(surface, u, v, faces, params)
    # the preview was placed; the points and normals here are of the surface's frame
    points, normals = _placed(placement(translate), points, normals)
    return polydata(points, uv, normals, faces)


def _placed(tr, points, normals):
    """Points and unit normals of the surface's frame where the surface stands in the scene
    (:class:`core.transform.Transform`: A·p + b, and A⁻ᵀ·n renormalised)."""
    points = tr.point(points)
    if tr.is_shift:
        return points, normals
    n = tr.normal(normals)
    with np.errstate(all="ignore"):
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    return points, n


def scene_mesh(scene: Scene, max_error: float | None = None, grid: int | None = None,
               trees=None) -> pv.PolyData:
    """Every surface of a scene, placed, as one mesh (cell array ``surface``)."""
    if (max_error is None) == (grid is None):
        raise ValueError("give exactly one of max_error and grid")
    parts = []
    for k, placed in enumerate(scene.surfaces):
        params = placed.params or None
        if grid is not None:
            poly = grid_mesh(placed.surface, grid, params, placed.transform)
        else:
            tree = trees[k] if trees is not None else None
            poly = adaptive_mesh(placed.surface, max_error, params, tree, placed.transform)
        poly.cell_data["surface"] = np.full(poly.n_cells, k, np.int64)
        parts.append(poly)
    if len(parts) == 1:
        return parts[0]
    out = parts[0].merge(parts[1:], merge_points=False)
    out = pv.PolyData(out.points, faces=out.cells) if not isinstance(out, pv.PolyData) \
        else out
    for name in ("max_error", "error_bound", "unproven_cells"):
        if name in parts[0].field_data:
            vals = [p.field_data[name][0] for p in parts]
            out.field_data[name] = [max(vals) if name != "unproven_cells" else sum(vals)]
    return out


def write_mesh(path, poly: pv.PolyData) -> None:
    """Write a mesh by its suffix (:data:`FORMATS`), atomically (:mod:`app.files`).

    ``.vtp`` and ``.vtk`` keep every array; ``.ply`` and ``.obj`` keep the normals and the
    texture coordinates (u, v); ``.stl`` keeps triangles only (the format has nothing else);
    ``.glb`` (binary glTF 2.0, read back by VTK's ``vtkGLTFReader``) keeps points, normals,
    (u, v) and triangles.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"unsupported mesh format '{path.suffix}' (use "
                         f"{', '.join(FORMATS)})")
    with atomic_path(path) as tmp:
        if suffix == ".glb":
            _write_glb(tmp, poly)
        elif suffix in (".ply", ".obj"):
            out = poly.copy()                  # their writers take float32 (u, v) only
            out.point_data["uv"] = np.asarray(poly.point_data["uv"], dtype=np.float32)
            out.point_data.active_texture_coordinates_name = "uv"
            out.save(tmp)
        else:
            poly.save(tmp)


def _write_glb(path: Path, poly: pv.PolyData) -> None:
    """Binary glTF 2.0 (one mesh: POSITION, NORMAL, TEXCOORD_0 = (u, v), uint32 indices).

    Written here from the arrays: in VTK 9.7 ``vtkGLTFWriter`` crashes on a
    :class:`pyvista.MultiBlock`, and ``vtkGLTFExporter`` (``Plotter.export_gltf``) needs a
    render window and keeps neither normals nor texture coordinates.
    """
    import json
    import struct

    points = np.asarray(poly.points, dtype=np.float32)
    normals = np.asarray(poly.point_data["Normals"], dtype=np.float32)
    uv = np.asarray(poly.point_data["uv"], dtype=np.float32)
    indices = np.asarray(poly.faces.reshape(-1, 4)[:, 1:], dtype=np.uint32)
    blobs = [points.tobytes(), normals.tobytes(), uv.tobytes(), indices.tobytes()]
    views, offset = [], 0
    for k, blob in enumerate(blobs):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob),
                      "target": 34963 if k == 3 else 34962})
        offset += len(blob) + (-len(blob)) % 4
    binary = b"".join(b + b"\0" * ((-len(b)) % 4) for b in blobs)
    accessors = [
        {"bufferView": 0, "componentType": 5126, "count": len(points), "type": "VEC3",
         "min": points.min(axis=0).tolist(), "max": points.max(axis=0).tolist()},
        {"bufferView": 1, "componentType": 5126, "count": len(points), "type": "VEC3"},
        {"bufferView": 2, "componentType": 5126, "count": len(points), "type": "VEC2"},
        {"bufferView": 3, "componentType": 5125, "count": indices.size, "type": "SCALAR"}]
    doc = {"asset": {"version": "2.0", "generator": "paratrace"},
           "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1,
                                                      "TEXCOORD_0": 2},
                                       "indices": 3, "mode": 4}]}],
           "accessors": accessors, "bufferViews": views,
           "buffers": [{"byteLength": len(binary)}]}
    text = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode()
    text += b" " * ((-len(text)) % 4)
    with open(path, "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + 8 + len(binary)))
        f.write(struct.pack("<I4s", len(text), b"JSON") + text)
        f.write(struct.pack("<I4s", len(binary), b"BIN\0") + binary)
