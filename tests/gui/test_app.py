"""The GUI's state without pictures: the status line, the level grids, errors that stay in
the window, and ``run`` for the command line."""

from __future__ import annotations

import numpy as np
import pytest
from paratrace.core.expr import FormulaError
from paratrace.core.scene import SceneError

from tests.gui.drive import slide


def test_cells_at_a_level_are_the_nodes_of_that_level(make_app):
    app = make_app("goblet")
    tree = app.prep.trees[0]
    for level in (0, 5, 9, 12, tree.depth):
        app.set_level(level)
        grid = app.panels.box_actor.mapper.dataset
        assert grid.n_cells == np.count_nonzero(tree.level == level)
        assert np.all(tree.level[grid.cell_data["node_id"]] == level)
    app.set_cover(True)
    grid = app.panels.box_actor.mapper.dataset
    above = (tree.level < tree.depth) & tree.is_leaf()
    assert grid.n_cells == np.count_nonzero(tree.level == tree.depth) + above.sum()


def test_status_line_says_parts_depth_times_and_ratio(make_app):
    app = make_app("torus", level=8)
    tree = app.prep.trees[0]
    lv = tree.levels()[8]
    ratio = lv["volume_box"] / lv["volume_parallelepiped"]
    status = app.status
    assert f"{tree.parts} parts ({tree.leaves} leaves), depth {tree.depth}" in status
    assert "built " in status and "traced 120x108 in" in status
    assert f"{app.image.stats['newton_iterations_per_hit']:.2f} iterations/hit" in status
    assert f"level 8: {lv['nodes']} {app.enclosure_kind()}, box/enclosure volume {ratio:.3g}" \
        in status
    assert app.plotter.renderers[3].actors["status"].input == status


def test_every_knob_change_is_checked_against_the_reference(make_app):
    # the trade-off, live: a quick certified verify after each change of a knob
    app = make_app("torus", level=4)
    assert app.quick_verify["missed"] == 0 and "verify 24x18: exact" in app.status
    before = app.timings["verify"]
    app.trace_options = app.trace_options.__class__(newton_tolerance=1e-3)
    app.prep.trace_options = app.trace_options
    app.set_max_iterations(3)                  # a knob: traces and verifies again
    assert app.timings["verify"] != before
    q = app.quick_verify
    assert q["wrong_depth"] > 0 and f"{q['wrong_depth'] + q['missed'] + q['false_hits']} " \
        f"wrong" in app.status


def test_sliders_do_not_fire_at_creation(make_app):
    app = make_app("torus")
    assert "rebuild" not in app.timings and "level" not in app.timings


def test_tolerance_and_depth_sliders_rebuild_the_tree(make_app):
    app = make_app("torus", level=4)
    parts = app.prep.trees[0].parts
    slide(app, "tolerance", np.log10(0.2))
    assert app.tree_options.tolerance == 0.2
    assert app.prep.trees[0].parts < parts
    app.set_level(9)
    slide(app, "max_depth", 7)
    assert app.tree_options.max_depth == 7 and app.prep.trees[0].depth == 7
    assert app.level == 7                       # clamped to the new tree
    assert app.prep.trees[0].limits["max_depth"] > 0


def test_bad_formula_is_shown_and_the_app_keeps_running(make_app):
    app = make_app("torus")
    before = app.scene.surfaces[0].surface
    assert not app.set_formula("z", "r*sinn(v)")
    assert "sinn" in app.error and "did you mean" in app.error
    assert app.scene.surfaces[0].surface is before
    assert app.plotter.renderers[3].actors["error"].input == app.error
    assert not app.set_formula("z", "r*sin(v")
    assert app.error
    app.draw()                                   # still draws
    assert app.set_formula("z", "0.5*r*sin(v)")
    assert app.error == "" and app.scene.surfaces[0].surface.z == "0.5*r*sin(v)"


def test_bad_parameter_is_shown(make_app):
    app = make_app("torus")
    app.set_param("r", 9.0)
    assert "outside" in app.error and app.scene.surfaces[0].params.get("r", 0.4) == 0.4
    app.set_param("q", 1.0)
    assert "unknown parameter 'q'" in app.error
    app.set_param("r", "pi/")
    assert app.error
    app.set_param("r", "pi/8")
    assert app.error == "" and np.isclose(app.scene.surfaces[0].params["r"], np.pi / 8)


def test_formula_without_any_defined_point_draws_nothing_and_survives(make_app):
    app = make_app("sphere")
    assert app.set_formula("x", "sqrt(-1 - u*u)")
    assert (app.image.surface_index >= 0).sum() == 0
    app.set_level(3)
    app.draw()


def test_scene_with_several_surfaces(make_app):
    app = make_app("tori", level=4)
    app.set_cover(True)                         # the floor is one part: a leaf at level 0
    grid = app.panels.box_actor.mapper.dataset
    assert set(np.unique(grid.cell_data["surface"])) == {0, 1, 2}
    assert "param:0:R" in app.controls.widgets


def test_run_writes_a_screenshot(tmp_path):
    from paratrace.app.gui import run

    out = tmp_path / "window.png"
    assert run("sphere", screenshot=str(out), window_size=(600, 240), size=(40, 36),
               level=3, tolerance=0.2, max_iterations=8, enclosure="box", reduce=False) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_raises_one_line_errors(tmp_path):
    from paratrace.app.gui import run

    with pytest.raises(SceneError, match="did you mean 'sphere'"):
        run("spher", screenshot=str(tmp_path / "a.png"))
    with pytest.raises(SceneError, match="tolerance must be > 0"):
        run("sphere", screenshot=str(tmp_path / "a.png"), tolerance=-1)
    with pytest.raises(SceneError, match="unknown option"):
        run("sphere", screenshot=str(tmp_path / "a.png"), colour="red")
    with pytest.raises(OSError, match="no such directory"):
        run("sphere", screenshot=str(tmp_path / "missing" / "a.png"), window_size=(300, 120),
            size=(20, 18))
    bad = tmp_path / "bad.toml"
    bad.write_text('x = "u"\ny = "v"\nz = "sin(u"\nu = [0, 1]\nv = [0, 1]\n')
    with pytest.raises(FormulaError):
        run(str(bad), screenshot=str(tmp_path / "a.png"))


def test_run_without_a_display_says_so(monkeypatch):
    import pyvista as pv
    from paratrace.app.gui import run

    monkeypatch.setattr(pv, "OFF_SCREEN", False)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(OSError, match="use --screenshot"):
        run("sphere")


def test_live_window_defers_the_full_pass_to_a_timer(make_app):
    app = make_app("sphere")
    app.interactive = True                       # as run() sets it before the event loop
    full = app.image
    app.panels.view.camera.azimuth = 20.0
    app.camera_changed()
    assert app.image is full                     # only the low-resolution pass so far
    assert app.events._pending is not None
    iren = app.plotter.iren.interactor
    iren.SetTimerEventId(app.events._pending[0])
    iren.InvokeEvent("TimerEvent")               # what the event loop does 15 ms later
    assert app.image is not full and app.events._pending is None
    assert not app.view_moved()


def test_dragging_the_camera_shows_low_resolution_passes(make_app):
    app = make_app("sphere")
    app.drag_interval = 0.0
    full = app.image
    style = app.plotter.iren.interactor.GetInteractorStyle()
    style.InvokeEvent("StartInteractionEvent")
    app.panels.view.camera.azimuth = 10.0
    style.InvokeEvent("InteractionEvent")
    assert app.image is full and "preview" in app.timings
    assert app.plotter.renderers[1].actors["caption:beauty"].input.startswith("preview 40x36")
    style.InvokeEvent("EndInteractionEvent")
    assert app.image is not full and app.image.rgb.shape == (108, 120, 3)


def test_programmatic_changes_move_the_sliders_and_bad_values_are_shown(make_app):
    app = make_app("sphere")
    app.set_max_iterations(4)
    assert app.controls.widgets["max_iterations"].GetRepresentation().GetValue() == 4
    app.set_tolerance(0.25)
    rep = app.controls.widgets["tolerance"].GetRepresentation()
    assert np.isclose(10 ** rep.GetValue(), 0.25) and rep.GetTitleText() == "tolerance 0.25"
    app.set_tolerance(-1.0)
    assert "tolerance must be > 0" in app.error and app.tree_options.tolerance == 0.25
    app.set_max_iterations(0)
    assert "max_iterations" in app.error and app.trace_options.max_iterations == 4


def test_heatmap_captions_count_the_pixels_that_hit_a_surface(make_app):
    app = make_app("sphere")
    hit = app.image.surface_index >= 0
    counted = f"({np.count_nonzero(hit)} of {hit.size} pixels hit)"
    assert 0 < np.count_nonzero(hit) < hit.size
    assert app.heatmap(app.image)["caption"].endswith(counted)
    app.set_heat_quantity("nodes")       # every pixel is shown, but only the hits are counted
    caption = app.heatmap(app.image)["caption"]
    assert caption.startswith("tree nodes: ") and caption.endswith(counted)
    assert app.panels.captions["caption:heat"][1] == caption
