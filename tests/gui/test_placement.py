"""A surface placed by scale, rotation and shift stands in every view where it is traced.

The traced picture takes rays into the surface's frame (core/transform.py); view (a)'s
enclosures, the surface preview, the leaves' parallelograms, the inspector's part and the
exported meshes must put the same surface at the same place: the hit points of the traced
picture lie inside the placed root enclosure and on the placed meshes' extent. With the
shift alone (as these views had it) the rotated torus's hits fall outside its root box.
"""

from __future__ import annotations

import numpy as np
import pytest
from paratrace.app.gui_inspector import part_construction
from paratrace.app.gui_views import LevelBoxes, parallelograms, surface_preview
from paratrace.app.mesh import scene_mesh
from paratrace.core.camera import primary_rays
from paratrace.core.render import prepare, render
from paratrace.core.scene import load_scene


@pytest.fixture(scope="module")
def placed(tmp_path_factory):
    path = tmp_path_factory.mktemp("placed") / "placed.toml"
    path.write_text('[[surface]]\nfile = "torus"\nscale = [1.0, 2.0, 0.5]\n'
                    'rotate = [60, 1, 0, 0]\ntranslate = [0.5, -0.3, 0.2]\n')
    scene = load_scene(path)
    prep = prepare(scene)
    w, h = 48, 36
    image = render(prep, w, h)
    o, d = primary_rays(prep.camera, w, h)
    d = d.reshape(h, w, 3)
    unit = d / np.linalg.norm(d, axis=-1, keepdims=True)
    hit = np.isfinite(image.depth)
    points = o + image.depth[hit][:, None] * unit[hit]
    assert len(points) > 50
    return scene, prep, points


def _inside(points, bounds, slack):
    lo = np.array(bounds[0::2]) - slack
    hi = np.array(bounds[1::2]) + slack
    return np.all((points >= lo) & (points <= hi))


def test_the_root_enclosure_and_the_previews_hold_the_traced_hits(placed):
    scene, prep, points = placed
    tr = scene.surfaces[0].transform
    slack = 1e-9 * prep.size
    root = LevelBoxes(prep.trees, [tr]).grid(0)
    assert _inside(points, root.bounds, slack)
    shifted = LevelBoxes(prep.trees, [scene.surfaces[0].translate]).grid(0)
    assert not _inside(points, shifted.bounds, slack)          # the shift alone misses
    # the preview, the parallelograms and both meshes span what the picture shows
    for mesh in (surface_preview(scene.surfaces[0].surface, None, tr),
                 parallelograms(prep.trees[0], tr), scene_mesh(scene, grid=24),
                 scene_mesh(scene, max_error=1e-3 * prep.size, trees=prep.trees)):
        assert _inside(points, mesh.bounds, 0.02 * prep.size)


def test_the_inspected_part_is_placed_like_the_tree(placed):
    scene, prep, _ = placed
    tree = prep.trees[0]
    node = int(np.flatnonzero(tree.level == 4)[3])
    c = part_construction(scene.surfaces[0].surface, tree.domain[node], None,
                          scene.surfaces[0].transform)
    boxes = LevelBoxes(prep.trees, [scene.surfaces[0].transform])
    origin, edges, _ = boxes.frames[0]
    centre = origin[node] + 0.5 * edges[node].sum(axis=0)
    patch = np.asarray(c.patch.points)
    assert np.all(np.isfinite(patch))
    # the part's own surface patch lies near the centre of its placed enclosure
    assert np.linalg.norm(patch.mean(axis=0) - centre) < 0.2 * prep.size
    for grid in (c.line_boxes, c.corner_boxes):
        assert grid.n_cells > 0
        assert np.linalg.norm(np.mean(np.asarray(grid.points), axis=0) - centre) < 0.2 * prep.size
