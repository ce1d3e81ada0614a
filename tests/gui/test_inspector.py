"""The inspector: a click on a box shows its part's construction (Figs. 2–5), a click on a
pixel shows its ray's traversal and Newton path as the tracer itself traced it (its event
log): on a grazing ray, the proof that failed and the retry's sub-parts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from paratrace.core.camera import primary_rays
from paratrace.core.intersect import RETRIES, trace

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
    assert "leaves settled by: " in r.summary and sum(r.proofs.values()) >= 1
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


def test_click_on_a_grazing_pixel_shows_its_retry(make_app, snap):
    """A pixel whose ray no one-root proof settled in some leaf (a silhouette of the torus):
    the inspector names the retry, draws the sub-parts it enclosed afresh, and its hit is
    the tracer's for that ray, bit for bit (and the pixel's depth)."""
    app = make_app("torus", level=7)
    height, width = app.image.surface_index.shape
    origin, dirs = primary_rays(app.traced_camera, width, height)
    d = dirs.reshape(-1, 3)
    o_s, d_s = app.scene.surfaces[0].transform.to_surface(
        np.broadcast_to(np.reshape(origin, (1, 3)), d.shape), d)
    options = replace(app.prep.trace_options, tiles=False)        # ray by ray, as logged
    hits, counts = trace(app.prep.trees[0], app.prep.kernels[0], np.ascontiguousarray(o_s),
                         np.ascontiguousarray(d_s), options=options)
    retried = np.flatnonzero((counts[:, RETRIES] > 0) & np.isfinite(hits[:, 0]))
    assert len(retried) >= 1
    k = int(retried[len(retried) // 2])
    j, i = divmod(k, width)
    click(app, *pixel_position(app, i, j))
    assert app.selection == ("pixel", i, j)
    r = app.panels.ray
    assert r.proofs.get("retry", 0) >= 1 and "retry: " in r.summary
    assert r.retried.n_cells >= 1
    assert np.array_equal(r.hit, np.asarray(origin, dtype=np.float64) + hits[k, 0] * d[k])
    eye = np.asarray(app.prep.camera.position)
    assert np.isclose(np.linalg.norm(r.hit - eye), app.image.depth[j, i], rtol=1e-9)
    # from aside, around the retried sub-parts
    view = app.panels.view
    view.camera.azimuth = 30.0
    lo, hi = np.reshape(r.retried.bounds, (3, 2)).T
    view.reset_camera(render=False, bounds=np.ravel(np.c_[lo - 0.5 * (hi - lo),
                                                          hi + 0.5 * (hi - lo)]))
    view.reset_camera_clipping_range()
    snap(app)
