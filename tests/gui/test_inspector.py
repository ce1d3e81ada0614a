"""The inspector: a click on a box shows its part's construction (Figs. 2–5), a click on a
pixel shows its ray's traversal and Newton path."""

from __future__ import annotations

import numpy as np

from tests.gui.drive import click, nearest_box, pixel_position, to_display


def test_click_on_a_box_shows_its_construction(make_app, snap):
    app = make_app("torus", level=7)
    node, centre = nearest_box(app)
    click(app, *to_display(app.panels.view, centre))
    assert app.selection is not None and app.selection[0] == "part"
    picked = app.selection[2]
    assert app.prep.trees[0].level[picked] == 7
    c = app.panels.construction
    assert c.corner_boxes.n_cells == 4 and c.line_boxes.n_cells == 4
    # the part's surface lies in its parallelepiped (the theorem of Sect. 2), and each corner
    # of the part in its corner box (Eq. 2.8)
    e = c.enclosure
    m = np.asarray(c.patch.points) @ e.directions.T
    assert np.all(m >= e.slabs[:, 0] - 1e-12) and np.all(m <= e.slabs[:, 1] + 1e-12)
    surface = app.scene.surfaces[0].surface
    corners, _, _ = surface.evaluate([e.u[0], e.u[1], e.u[0], e.u[1]],
                                     [e.v[0], e.v[0], e.v[1], e.v[1]])
    assert np.all((corners >= e.corners[..., 0]) & (corners <= e.corners[..., 1]))
    assert "corner ratio" in c.summary
    app.zoom_to_selection()                     # closer, traced again, still inspected
    assert app.selection[2] == picked and app.timings["full"] > 0
    snap(app)


def test_click_on_a_pixel_shows_its_ray(make_app, snap):
    app = make_app("torus", level=7)
    i, j = 40, 30
    click(app, *pixel_position(app, i, j))
    assert app.selection == ("pixel", i, j)
    r = app.panels.ray
    assert r.hit is not None and r.tested.n_cells >= r.entered.n_cells >= 1
    assert r.iterates.n_points >= 2
    # the ray's hit is the pixel's depth in the image
    depth = app.image.depth[j, i]
    eye = np.asarray(app.prep.camera.position)
    assert np.isclose(np.linalg.norm(r.hit - eye), depth, rtol=1e-9)
    # seen from aside (not traced again: the panels still show the picked pixel)
    view = app.panels.view
    view.camera.azimuth = 30.0
    view.camera.elevation = 30.0
    lo, hi = np.reshape(r.iterated.bounds, (3, 2)).T
    view.reset_camera(render=False, bounds=np.ravel(np.c_[lo - 1.5 * (hi - lo),
                                                          hi + 1.5 * (hi - lo)]))
    view.reset_camera_clipping_range()
    snap(app)


def test_click_in_the_heatmap_picks_the_same_pixel(make_app):
    app = make_app("sphere")
    click(app, *pixel_position(app, 60, 54, panel=(0, 2)))
    assert app.selection == ("pixel", 60, 54)


def test_click_on_empty_background_picks_nothing(make_app):
    app = make_app("sphere")
    click(app, 3, app.plotter.window_size[1] - 40)   # top left corner of view (a)
    assert app.selection is None
