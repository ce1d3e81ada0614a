"""Screenshots of the three views and of every control, driven through VTK events.

Each snap is compared with ``tests/gui/image_cache`` (pytest-pyvista); the assertions beside
them check the state the picture should show.
"""

from __future__ import annotations

import numpy as np
from paratrace.app.gui_controls import surface_choices

from tests.gui.drive import slide, tick


def test_three_views_of_the_goblet(make_app, snap):
    app = make_app("goblet")
    tree = app.prep.trees[0]
    assert app.level == 9 and np.count_nonzero(tree.level == 9) <= 600
    assert app.image.rgb.shape == (108, 120, 3)
    snap(app)


def test_level_slider_shows_that_level(make_app, snap):
    app = make_app("torus")
    slide(app, "level", 3)
    assert app.level == 3
    assert app.panels.box_actor.mapper.dataset.n_cells == 8
    snap(app)
    slide(app, "level", 7.4, event="InteractionEvent")  # dragging: snaps to 7 on the way
    assert app.level == 7
    assert app.controls.widgets["level"].GetRepresentation().GetValue() == 7
    snap(app)


def test_axis_boxes_instead_of_parallelepipeds(make_app, snap):
    app = make_app("torus", level=8)
    tick(app, "enclosure", True)
    assert app.tree_options.enclosure == "box"
    assert "axis boxes" in app.status
    snap(app)


def test_reduction_off_widens_parents(make_app, snap):
    app = make_app("torus", level=6)
    reduced = app.prep.trees[0].volumes["volume_parallelepiped"][app.prep.trees[0].level == 6]
    snap(app)
    tick(app, "reduce", False)
    assert not app.tree_options.reduce
    plain = app.prep.trees[0].volumes["volume_parallelepiped"][app.prep.trees[0].level == 6]
    assert plain.sum() > 3 * reduced.sum()      # Sect. 4: "much tighter enclosures"
    snap(app)


def test_colour_by_tightness(make_app, snap):
    app = make_app("torus", level=8)
    tick(app, "tightness", True)
    assert app.colour_by == "tightness"
    assert "box / enclosure volume" in app.plotter.scalar_bars
    snap(app)


def test_parallelograms_of_the_leaves(make_app, snap):
    app = make_app("goblet", level=9)
    tick(app, "boxes", False)
    tick(app, "parallelograms", True)
    assert not app.panels.box_actor.visibility
    assert not app.panels.surface_actors[0].visibility
    snap(app)


def test_leaves_above_cover_the_surface(make_app, snap):
    app = make_app("goblet", level=13)
    tick(app, "cover", True)
    snap(app)


def test_nodes_heatmap(make_app, snap):
    app = make_app("sphere")
    tick(app, "nodes", True)
    assert "nodes" in app.plotter.scalar_bars
    snap(app)


def test_parameter_slider_thickens_the_tube(make_app, snap):
    app = make_app("torus")
    before = app.image.surface_index >= 0
    slide(app, "param:r", 0.7)
    assert app.scene.surfaces[0].params["r"] == 0.7
    assert (app.image.surface_index >= 0).sum() > before.sum()
    snap(app)


def test_surface_switch(make_app, snap):
    app = make_app("torus")
    names = surface_choices(app)
    slide(app, "surface", names.index("whitney"))
    assert app.scene_name == "whitney"
    assert "param:r" not in app.controls.widgets
    assert "surface: whitney" in app.controls.widgets["surface"].GetRepresentation() \
        .GetTitleText()
    snap(app)


def test_max_iterations_slider_fails_iterations(make_app, snap):
    app = make_app("cycloid", tolerance=0.3)
    failures = app.image.stats["newton_failures"]
    slide(app, "max_iterations", 1)
    assert app.trace_options.max_iterations == 1
    # Fig. 11: too few iterations fail; the tracer's retries (split leaves) rescue the rays
    assert app.image.stats["newton_failures"] > failures
    snap(app)


def test_camera_change_traces_again(make_app, snap):
    app = make_app("torus")
    first = app.image.rgb.copy()
    app.panels.view.camera.elevation = 35.0
    style = app.plotter.iren.interactor.GetInteractorStyle()
    style.InvokeEvent("StartInteractionEvent")
    style.InvokeEvent("EndInteractionEvent")
    assert "preview" in app.timings and "full" in app.timings
    assert not np.allclose(first, app.image.rgb)
    assert app.prep.camera.position == tuple(app.panels.view.camera.position)
    snap(app)
