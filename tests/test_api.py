"""The Python API (``paratrace.<name>``, :mod:`paratrace.app.api`): imported lazily, and each
function gives what the command line and the GUI give."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import pyvista as pv
from paratrace.core.config import TreeOptions
from paratrace.core.expr import FormulaError
from paratrace.core.tree import build_tree as core_build_tree

import paratrace


def test_import_is_lazy_until_a_name_is_used():
    code = ("import sys, json, paratrace\n"
            "heavy = ('numba', 'vtk', 'pyvista', 'vtkmodules')\n"
            "before = [m for m in heavy if m in sys.modules]\n"
            "paratrace.render\n"
            "after = [m for m in heavy if m in sys.modules]\n"
            "print(json.dumps([before, after]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True).stdout
    before, after = json.loads(out.strip().splitlines()[-1])
    assert before == [] and "numba" in after


def test_every_public_name_is_there_and_documented():
    assert set(paratrace.__all__) <= set(dir(paratrace))
    for name in paratrace.__all__:
        obj = getattr(paratrace, name)
        if callable(obj) and name != "version":
            assert obj.__doc__ and ("Examples" in obj.__doc__ or isinstance(obj, type)), name
    with pytest.raises(AttributeError):
        paratrace.no_such_name  # noqa: B018


def test_surface_from_formulas_with_params_and_defs():
    s = paratrace.surface("r*cos(u)", "r*sin(u)", "a*v", u=(0, "2*pi"), v=(0, 1),
                          params={"a": {"value": 0.5, "min": 0, "max": 1}},
                          defs={"r": "1 + a*v"})
    assert s.u[1] >= 2 * np.pi and s.params["a"].max == 1
    p, _, pv_ = s.evaluate([0.0], [1.0])
    assert np.allclose(p, [[1.5, 0.0, 0.5]]) and np.allclose(pv_, [[0.5, 0.0, 0.5]])
    with pytest.raises(FormulaError):
        paratrace.surface("sn(u)", "v", "0")


def test_build_tree_takes_options_as_keywords():
    t = paratrace.build_tree("sphere", tolerance=0.3)
    ref = core_build_tree(paratrace.load_surface("sphere"), TreeOptions(tolerance=0.3))
    assert t.leaves == ref.leaves and t.options.tolerance == 0.3
    with pytest.raises(TypeError, match="tolerence"):
        paratrace.build_tree("sphere", tolerence=0.3)


def test_render_gives_the_arrays_and_statistics():
    im = paratrace.render("torus", size=(48, 36))
    hit = im.surface_index >= 0
    assert im.rgb.shape == (36, 48, 3) and im.normal.shape == (36, 48, 3)
    assert im.uv.shape == (36, 48, 2) and im.iterations.shape == (36, 48)
    assert 0 < hit.sum() < hit.size
    assert np.isfinite(im.depth[hit]).all() and np.isinf(im.depth[~hit]).all()
    assert np.isnan(im.uv[~hit]).all()
    assert np.allclose(np.linalg.norm(im.normal[hit], axis=1), 1)
    assert (im.iterations[hit] > 0).all() and (im.nodes > 0).all()
    for key in ("width", "height", "rays", "primary_rays", "hits", "leaves", "tree_depth",
                "newton_iterations_per_hit", "build_seconds", "trace_seconds", "effects"):
        assert key in im.stats
    assert im.stats["hits"] == hit.sum() and im.stats["primary_rays"] == 48 * 36
    # the hit points lie on the surface at their (u, v)
    from paratrace.core.camera import primary_rays
    from paratrace.core.render import prepare
    from paratrace.core.scene import load_scene
    cam = prepare(load_scene("torus")).camera
    origin, dirs = primary_rays(cam, 48, 36)
    pts = origin + dirs.reshape(36, 48, 3)[hit] * im.depth[hit][:, None]
    s, _, _ = paratrace.load_surface("torus").evaluate(im.uv[hit][:, 0], im.uv[hit][:, 1])
    assert np.abs(pts - s).max() < 1e-9


def test_render_a_surface_object_with_params():
    torus = paratrace.load_surface("torus")
    thin = paratrace.render(torus, size=(40, 30), params={"r": 0.1})
    thick = paratrace.render(torus, size=(40, 30))
    assert (thin.surface_index >= 0).sum() < (thick.surface_index >= 0).sum()
    with pytest.raises(KeyError):
        paratrace.render(torus, size=(8, 6), params={"rr": 1.0})


def test_verify_and_enclose():
    assert paratrace.verify("sphere", size=(16, 12))["passed"]
    e = paratrace.enclose("sin(u)", u=(0, 3), v=(0, 1))
    assert e["value"][0] <= 0 and 1 <= e["value"][1] and e["dv"] == (0.0, 0.0)
    assert e["defined_everywhere"]
    s = paratrace.enclose(paratrace.load_surface("cycloid"), u=(0, 1), v=(0, 1))
    assert set(s) == {"x", "y", "z", "defined_everywhere"}
    assert not paratrace.enclose("log(u)", u=(-1, 1), v=(0, 1))["defined_everywhere"]


def test_pyvista_objects_of_a_tree():
    tree = paratrace.build_tree("goblet")
    level = 6
    grid = paratrace.enclosures(tree, level)
    assert isinstance(grid, pv.UnstructuredGrid)
    assert grid.n_cells == np.count_nonzero(tree.level == level)
    assert (grid.cell_data["level"] == level).all()
    ids = grid.cell_data["node_id"]
    assert np.allclose(grid.compute_cell_sizes()["Volume"],
                       tree.volumes["volume_parallelepiped"][ids], rtol=1e-6, atol=1e-15)
    box, pp = (tree.volumes[k][ids] for k in ("volume_box", "volume_parallelepiped"))
    assert np.allclose(grid.cell_data["tightness"], box / pp)
    cover = paratrace.enclosures(tree, level, cover=True)
    assert cover.n_cells >= grid.n_cells
    blocks = paratrace.tree_blocks(tree)
    assert isinstance(blocks, pv.MultiBlock) and len(blocks) == tree.depth + 1
    assert blocks[f"level_{level}"].n_cells == grid.n_cells
    quads = paratrace.parallelograms(tree)
    assert quads.n_cells == tree.leaves
    view = paratrace.preview("goblet", resolution=12)
    assert view.n_points == 144 and {"u", "v"} <= set(view.point_data.keys())


def test_mesh_from_the_api():
    m = paratrace.mesh("mobius", max_error=0.02)
    assert isinstance(m, pv.PolyData) and m.is_all_triangles
    assert m.field_data["error_bound"][0] <= 0.02
    g = paratrace.mesh(paratrace.load_surface("mobius"), grid=4)
    assert g.n_cells == 32
