"""Driving the GUI as a user does: through the widgets' VTK events and simulated clicks."""

from __future__ import annotations

import numpy as np


def slide(app, name, value, event="EndInteractionEvent"):
    """Move slider ``name`` to ``value`` and release it."""
    widget = app.controls.widgets[name]
    widget.GetRepresentation().SetValue(value)
    widget.InvokeEvent(event)


def tick(app, name, state: bool):
    """Click check box ``name`` into ``state``."""
    widget = app.controls.widgets[name]
    widget.GetRepresentation().SetState(int(state))
    widget.InvokeEvent("StateChangedEvent")


def to_display(renderer, point):
    """Display coordinates (pixels, origin lower left) of a world point in a renderer."""
    renderer.SetWorldPoint(*point, 1.0)
    renderer.WorldToDisplay()
    x, y, _ = renderer.GetDisplayPoint()
    return int(round(x)), int(round(y))


def click(app, x, y):
    """A left click (press and release without moving) at display position (x, y)."""
    app.plotter.iren._mouse_left_button_click(x, y)  # noqa: SLF001 - pyvista's test helper


def pixel_position(app, i, j, panel=(0, 1)):
    """Display position of the centre of pixel (i, j) of the shown image in panel (b)/(c)."""
    width, height = app.panels.image_shown
    aspect = width / height
    pl = app.plotter
    ren = pl.renderers[pl.renderers.loc_to_index(panel)]
    return to_display(ren, ((i + 0.5) * aspect / width, 1.0 - (j + 0.5) / height, 0.0))


def nearest_box(app):
    """The shown box whose centre is nearest the camera, and its centre."""
    grid = app.panels.box_actor.mapper.dataset
    centres = np.asarray(grid.cell_centers().points)
    eye = np.asarray(app.panels.view.camera.position)
    k = int(np.argmin(np.linalg.norm(centres - eye, axis=1)))
    return int(grid.cell_data["node_id"][k]), centres[k]
