"""Meshes out: vertices on the surface, the proven distance bound against the exact surface,
no cracks (T-junctions split, seams glued), and ``paratrace mesh`` writing every format.

The distance is measured two ways, each against the exact surface s(u, v):

- the surface against the mesh: s at a dense uniform grid of (u, v), independent of the
  mesh, to the mesh's nearest point (VTK's cell locator, ``find_closest_cell``);
- the mesh against the surface: the mesh point L(p) at dense barycentric points p of every
  triangle, to the surface point s(p) (an upper bound of its distance to the surface; the same
  number bounds the distance from s(p) to the mesh).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import pyvista as pv
from paratrace.app.mesh import FORMATS, adaptive_mesh, grid_mesh, scene_mesh, write_mesh
from paratrace.core import mesh as core_mesh
from paratrace.core.scene import load_scene, load_surface, sample_names
from paratrace.core.tree import surface_scale

SAMPLES = sample_names()
#: The requested error, relative to each surface's size (small meshes: a quick test).
RELATIVE_ERROR = 0.01
#: Surfaces that close on themselves: after merging coincident boundary points no edge is
#: left open.
CLOSED = {"sphere", "torus", "klein", "raindrop", "boy", "steiner"}

#: Barycentric sample points of a triangle: corners, edge points and interior points.
_BARY = np.array([[a, b, 1 - a - b] for a in np.linspace(0, 1, 7) for b in np.linspace(0, 1, 7)
                  if a + b <= 1 + 1e-12])


def _size(surface) -> float:
    return surface_scale(surface.kernels(), surface.u, surface.v, surface.param_values)


@pytest.fixture(scope="module")
def meshes():
    out = {}
    for name in SAMPLES:
        s = load_surface(name)
        error = RELATIVE_ERROR * _size(s)
        out[name] = (s, error, adaptive_mesh(s, error))
    return out


def _triangles(poly) -> np.ndarray:
    return poly.faces.reshape(-1, 4)[:, 1:]


def mesh_to_surface(surface, poly) -> float:
    """Largest |L(p) - s(p)| over dense barycentric points p of every triangle."""
    tri = _triangles(poly)
    uv = np.asarray(poly.point_data["uv"])[tri]                 # (m, 3, 2)
    pts = np.asarray(poly.points)[tri]                          # (m, 3, 3)
    p_uv = np.einsum("bk,mkj->mbj", _BARY, uv).reshape(-1, 2)
    lin = np.einsum("bk,mkj->mbj", _BARY, pts).reshape(-1, 3)
    s, _, _ = surface.evaluate(p_uv[:, 0], p_uv[:, 1])
    return float(np.linalg.norm(s - lin, axis=1).max())


def surface_to_mesh(surface, poly, n: int = 160) -> float:
    """Largest distance from s on an n x n grid of (u, v) to the mesh's nearest point."""
    u = np.linspace(surface.u[0], surface.u[1], n)
    v = np.linspace(surface.v[0], surface.v[1], n)
    uu, vv = np.meshgrid(u, v)
    s, _, _ = surface.evaluate(uu.ravel(), vv.ravel())
    _, closest = poly.find_closest_cell(s, return_closest_point=True)
    return float(np.linalg.norm(s - closest, axis=1).max())


@pytest.mark.parametrize("name", SAMPLES)
def test_vertices_lie_on_the_surface_in_the_written_file(name, meshes, tmp_path):
    surface, _, poly = meshes[name]
    write_mesh(tmp_path / "m.vtp", poly)
    back = pv.read(tmp_path / "m.vtp")
    uv = np.asarray(back.point_data["uv"])
    s, su, sv = surface.evaluate(uv[:, 0], uv[:, 1])
    assert np.abs(np.asarray(back.points) - s).max() <= 1e-12 * _size(surface)
    n = np.asarray(back.point_data["Normals"])
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    regular = np.linalg.norm(np.cross(su, sv), axis=1) > 1e-6 * _size(surface) ** 2
    exact = np.cross(su, sv)[regular]
    exact /= np.linalg.norm(exact, axis=1)[:, None]
    assert np.allclose(n[regular], exact, atol=1e-9)


@pytest.mark.parametrize("name", SAMPLES)
def test_adaptive_mesh_is_within_the_error_both_ways(name, meshes):
    surface, error, poly = meshes[name]
    assert poly.field_data["unproven_cells"][0] == 0
    assert poly.field_data["error_bound"][0] <= error
    there = mesh_to_surface(surface, poly)
    back = surface_to_mesh(surface, poly)
    assert there <= error and back <= error, (there, back, error)


def test_the_measurement_sees_a_coarse_mesh():
    """The same measurements on a 4 x 4 grid of the torus exceed the adaptive mesh's error:
    they can fail."""
    torus = load_surface("torus")
    error = RELATIVE_ERROR * _size(torus)
    coarse = grid_mesh(torus, 4)
    assert mesh_to_surface(torus, coarse) > error
    assert surface_to_mesh(torus, coarse) > error


def test_bound_falls_quadratically_and_the_mesh_with_it():
    """Halving E costs about twice the triangles (the bound falls like the cell's area)."""
    cycloid = load_surface("cycloid")
    e = RELATIVE_ERROR * _size(cycloid)
    counts = [len(core_mesh.tessellate(cycloid, e / 4 ** k).triangles) for k in range(3)]
    ratios = np.array(counts[1:]) / np.array(counts[:-1])
    assert np.all((ratios > 2.5) & (ratios < 6)), counts


def _edges(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def _on_domain_side(uv, surface):
    """Which side of the rectangle each (u, v) lies on (bit mask)."""
    u, v = uv[:, 0], uv[:, 1]
    return ((u == surface.u[0]) * 1 | (u == surface.u[1]) * 2 | (v == surface.v[0]) * 4
            | (v == surface.v[1]) * 8)


def _point_inside_segments(points, a, b, tol) -> bool:
    """Whether some point lies on a segment (a, b), away from both ends (a T-junction)."""
    for k in range(0, len(a), 256):
        aa, bb = a[k:k + 256, None], b[k:k + 256, None]
        d = bb - aa
        length2 = np.einsum("ijk,ijk->ij", d, d)
        t = np.einsum("ijk,ijk->ij", points[None] - aa, d) / np.where(length2 > 0, length2, 1)
        closest = aa + np.clip(t, 0, 1)[..., None] * d
        near = np.linalg.norm(points[None] - closest, axis=2) <= tol
        inner = (t > 1e-6) & (t < 1 - 1e-6) & (length2 > tol * tol)
        if np.any(near & inner):
            return True
    return False


@pytest.mark.parametrize("name", SAMPLES)
def test_no_cracks(name, meshes):
    """Inside the rectangle every edge has two triangles; an edge with one lies on a side of
    the rectangle; along the sides, once coincident points are merged, an open edge has no
    other side's point in its middle (the seams are glued point for point), and a closed
    surface has no open edge at all."""
    surface, _, poly = meshes[name]
    tri = _triangles(poly)
    uv = np.asarray(poly.point_data["uv"])
    edges, count = _edges(tri)
    assert count.max() <= 2
    single = edges[count == 1]
    sides = _on_domain_side(uv, surface)
    assert np.all(sides[single[:, 0]] & sides[single[:, 1]]), "an open edge inside"
    # merge coincident points (the seams, the poles) among the boundary vertices
    size = _size(surface)
    tol = 1e-9 * size
    pts = np.asarray(poly.points)
    ids = np.unique(single)
    key = np.round(pts[ids] / tol).astype(np.int64)
    _, group = np.unique(key, axis=0, return_inverse=True)
    merged = np.arange(len(pts))
    merged[ids] = ids[np.unique(group, return_index=True)[1]][group]
    m = np.sort(merged[single], axis=1)
    m = m[m[:, 0] != m[:, 1]]                       # edges collapsed at a pole
    pairs, n = np.unique(m, axis=0, return_counts=True)
    open_edges = pairs[n == 1]
    # a seam joins two edges; four where it runs along a double line (Steiner's segments)
    assert np.all((n == 1) | (n == 2) | (n == 4))
    boundary_points = pts[np.unique(merged[ids])]
    assert not _point_inside_segments(boundary_points, pts[open_edges[:, 0]],
                                      pts[open_edges[:, 1]], tol), "a T-junction on a seam"
    if name in CLOSED:
        assert len(open_edges) == 0, f"{len(open_edges)} open edges on a closed surface"


def test_scene_mesh_places_every_surface():
    scene = load_scene("tori")
    poly = scene_mesh(scene, grid=6)
    assert set(np.unique(poly.cell_data["surface"])) == set(range(len(scene.surfaces)))
    for k, placed in enumerate(scene.surfaces):
        part = poly.extract_cells(np.flatnonzero(poly.cell_data["surface"] == k))
        uv = np.asarray(part.point_data["uv"])
        s, _, _ = placed.surface.evaluate(uv[:, 0], uv[:, 1], placed.params or None)
        assert np.allclose(part.points, s + np.asarray(placed.translate))


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "paratrace", "mesh", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.mark.parametrize("suffix", FORMATS)
def test_cli_writes_every_format(suffix, tmp_path):
    r = _cli("mobius", "-o", f"m{suffix}", "--max-error", "0.01", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    back = pv.read(tmp_path / f"m{suffix}")
    if isinstance(back, pv.MultiBlock):
        back = back.combine().extract_surface(algorithm=None)
    surface = load_surface("mobius")
    direct = adaptive_mesh(surface, 0.01)
    assert back.n_cells == direct.n_cells
    # float32 formats keep the points to single precision
    assert np.abs(np.sort(back.points, axis=0) - np.sort(direct.points, axis=0)).max() < 1e-5
    if suffix in (".vtp", ".vtk", ".ply", ".obj", ".glb"):
        assert back.point_data.active_normals is not None or "NORMAL" in back.point_data
        assert back.active_texture_coordinates is not None or "uv" in back.point_data \
            or "TEXCOORD_0" in back.point_data


def test_cli_grid_and_bad_input(tmp_path):
    r = _cli("torus", "-o", "t.vtp", "--grid", "5", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert pv.read(tmp_path / "t.vtp").n_cells == 50
    for args in (["torus", "-o", "t.xyz"], ["torus", "-o", "t.stl", "--grid", "0"],
                 ["torus", "-o", "t.stl", "--grid", "3", "--max-error", "1"],
                 ["nosuch", "-o", "t.stl"], ["torus", "-o", "no/such/dir/t.stl"]):
        r = _cli(*args, cwd=tmp_path)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)
        assert "Traceback" not in r.stderr
    assert not (tmp_path / "t.xyz").exists()
