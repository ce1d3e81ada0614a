"""``paratrace gui``: the surface, its enclosures per tree level, and the ray-traced image
with its Newton-iteration heatmap, side by side in one pyvista window (Figs. 6–7 of Barth,
Lieger and Schindler 1994, and the statistics of Sect. 5).

Three linked views share one camera:

(a) the surface as a tessellated preview (orientation only) with the enclosures of the chosen
    tree level, translucent, coloured by level or by tightness (axis box volume over
    parallelepiped volume) with a legend, and optionally the leaves' parallelograms (Fig. 7);
(b) the ray-traced image from (a)'s camera, one ray per pixel of the panel, its surfaces
    coloured as the scene says or by a mode of :mod:`core.coloring` (uv, normal, curvature,
    area, iterations, nodes), with a colour bar where the mode maps a number;
(c) the Newton iterations per pixel (or the tree nodes visited), with a colour bar.

Moving the camera in (a) traces again: a low-resolution pass while dragging and at once when
the camera stops, then the full one at the panel's resolution. The strip below holds the
controls and a status line; a caption too long for its place is cut short with "…".
Clicking a box in (a) shows that part's construction (Figs. 2–5), clicking a pixel in (b) or
(c) shows its ray's way through the tree and the Newton path. Bad formulas and parameters
are reported in the window, never raised.

Keys: ``z`` zooms view (a) to the selection, ``Escape`` clears it; pyvista's own keys stay
(``r`` resets the camera, ``q`` quits). A click is a press and release within two pixels.

Entry points: :func:`run` (the command line) and :func:`build_app` (tests, scripts).
"""

from __future__ import annotations

import math

import numpy as np
import pyvista as pv

from . import gui_controls, gui_panels
from .gui_controls import Controls
from .gui_events import WindowEvents
from .gui_views import camera_from_view, set_view_camera
from .model import (  # noqa: F401 - the knobs' ranges and defaults, as before the model
    DEFAULT_LEVEL_NODES,
    DEFAULT_SCENE,
    ITERATIONS_RANGE,
    MAX_DEPTH_RANGE,
    PREVIEW_FACTOR,
    QUICK_VERIFY,
    RENDER_HEIGHT,
    TOLERANCE_RANGE,
    Model,
    split_options,
)

#: The window's default size in pixels.
WINDOW_SIZE = (1500, 600)
#: Seconds between low-resolution passes while the camera is being dragged.
DRAG_INTERVAL = 0.12


class App(Model):
    """The desktop face of :class:`app.model.Model`: its state shown in one pyvista window.
    Build one with :func:`build_app`.

    The public methods are the model's actions, which the controls call, so that scripts and
    tests can do what a user does: :meth:`set_level`, :meth:`set_tolerance`,
    :meth:`set_max_depth`, :meth:`set_max_iterations`, :meth:`set_enclosure`,
    :meth:`set_reduce`, :meth:`set_param`, :meth:`set_surface`, :meth:`set_formula`,
    :meth:`pick_part`, :meth:`pick_pixel`, :meth:`camera_changed`; the window adds
    :meth:`pick_at` and :meth:`zoom_to_selection`.

    Attributes
    ----------
    plotter : pyvista.Plotter
    controls : :class:`app.gui_controls.Controls` (``controls.widgets`` by name)
    panels : :class:`app.gui_panels.Panels`, the actors
    (and the model's: ``prep``, ``boxes``, ``image``, ``status``, ``error``, ``timings``)
    """

    def __init__(self, scene_name, window_size=WINDOW_SIZE, level=None, off_screen=True,
                 tree_options=None, trace_options=None, size=None, view=None):
        self.interactive = False
        self.drag_interval = DRAG_INTERVAL
        self.plotter = None
        super().__init__(scene_name, level=level, tree_options=tree_options,
                         trace_options=trace_options, size=size, view=view)
        self.plotter = pv.Plotter(shape=(2, 3), row_weights=[3, 1],
                                  groups=[(1, np.s_[:])], window_size=list(window_size),
                                  off_screen=off_screen, border=False,
                                  title="paratrace")
        # no multisampling: on a software renderer it triples the cost of every frame
        self.plotter.render_window.SetMultiSamples(0)
        self.panels = gui_panels.Panels(self)
        self.controls = Controls(self.plotter, (1, 0), self.report)
        self.panels.build()
        set_view_camera(self.panels.view.camera, self.prep.camera)
        gui_controls.layout(self)
        self.events = WindowEvents(self)
        self.panels.show_level()
        self.panels.show_surfaces()
        self.panels.show_parallelograms()
        self.refresh(progressive=False)

    # -- what the model asks of the window --------------------------------------------

    def view_camera(self):
        return camera_from_view(self.panels.view.camera)

    def view_aspect(self) -> float:
        return self.panels.view_aspect()

    def panel_pixels(self) -> tuple[int, int]:
        return self.panels.image_pixels(self.view_aspect())

    # -- what the window draws of the model -------------------------------------------

    def _show_control(self, name: str, value) -> None:
        c = self.controls
        if name == "level":
            c.set_value("level", value, rng=(0, max(1, self.boxes.depth)))
        elif name == "tolerance":
            shown = min(max(value, TOLERANCE_RANGE[0]), TOLERANCE_RANGE[1])
            c.set_value("tolerance", math.log10(shown), title=f"tolerance {value:.3g}")
        elif name in ("max_depth", "max_iterations"):
            c.set_value(name, value)
        elif name == "enclosure":
            c.set_state("enclosure", value == "box")
        elif name == "reduce":
            c.set_state("reduce", value)
        elif name == "colour_by":
            c.set_state("tightness", value == "tightness")
        elif name == "color_by" and "color_by" in c.widgets:
            c.set_choice("color_by", value)
        elif name.startswith("param:"):
            _, k, pname = name.split(":", 2)
            key = name if len(self.scene.surfaces) > 1 else f"param:{pname}"
            if key in c.widgets:
                c.set_value(key, value)

    def _show_scene(self) -> None:
        choices = self.surface_choices()
        if self.scene_name in choices:
            self.controls.set_value("surface", choices.index(self.scene_name),
                                    f"surface: {self.choice_title(self.scene_name)}")
        gui_controls.param_sliders(self)
        set_view_camera(self.panels.view.camera, self.prep.camera)
        self.panels.view.reset_camera_clipping_range()

    def _show_surfaces(self) -> None:
        self.panels.show_surfaces()

    def _show_level(self) -> None:
        self.panels.show_level()

    def _show_parallelograms(self) -> None:
        self.panels.show_parallelograms()

    def _show_image(self, image, preview: bool) -> None:
        self.panels.show_image(image, preview=preview)
        if not preview and self.selection and self.selection[0] == "pixel":
            self.panels.clear_pixel_marker()

    def _show_selection(self) -> None:
        if self.plotter is not None:
            self.panels.show_selection()

    def _show_status(self, text: str) -> None:
        self.panels.show_status(text)

    def _show_error(self, text: str) -> None:
        self.panels.show_error(text)

    def _defer(self, fn) -> bool:
        if self.interactive:
            self.events.defer(fn)
            return True
        return False

    def _cancel_deferred(self) -> None:
        self.events.cancel()

    # -- the window's own actions ------------------------------------------------------

    def relayout(self) -> None:
        """After the window changed size: controls, captions and colour bars fitted anew."""
        self.controls.relayout()
        self.panels.recaption()
        self.panels.show_level()
        if self.image is not None:
            self.panels.show_image(self.image)

    def pick_at(self, x: int, y: int) -> bool:
        """A click at display position (x, y): a box in view (a), a pixel in (b) or (c)."""
        return self.panels.pick_at(x, y)

    def zoom_to_selection(self) -> None:
        """Move view (a)'s camera in on the selected part (or the ray's leaves), keeping the
        direction, and trace again (key ``z``)."""
        if self.selection is None:
            return
        self.panels.view.reset_camera(render=False, bounds=self.selection_bounds)
        self.panels.view.reset_camera_clipping_range()
        self.camera_changed()

    # -- drawing ------------------------------------------------------------------------------

    def draw(self) -> None:
        """Render the window now, also before the first ``show`` (``Plotter.render`` alone
        does nothing then, and a screenshot would be stale)."""
        pl = self.plotter
        if pl is None or pl.render_window is None:
            return
        if pl._first_time:  # noqa: SLF001 - pyvista's own first-render set-up, once
            pl._on_first_render_request()  # noqa: SLF001
        pl.render()

    def screenshot(self, path) -> None:
        """Draw once and save the window as a PNG (atomically)."""
        from .files import atomic_path

        path = _check_target(path)
        self.draw()
        with atomic_path(path) as tmp:
            self.plotter.screenshot(str(tmp))

    def close(self) -> None:
        self.events.cancel()
        self.plotter.close()


def _no_display() -> bool:
    """Whether this is a Linux session without X or Wayland (VTK would only warn)."""
    import os
    import sys

    return sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                     or os.environ.get("WAYLAND_DISPLAY"))


def _check_target(path):
    """The screenshot's path, or a one-line :class:`OSError` if it cannot be written."""
    from pathlib import Path

    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write '{path}': no such directory '{path.parent}'")
    if path.is_dir():
        raise IsADirectoryError(f"cannot write '{path}': is a directory")
    return path


def build_app(scene: str | None = None, window_size=WINDOW_SIZE, level: int | None = None,
              off_screen: bool = True, **options) -> App:
    """The application for ``scene`` (a scene or surface file, or a sample's name; default
    the goblet), drawn once. ``options``: any field of :class:`core.config.TreeOptions`,
    :class:`core.config.TraceOptions` or :class:`app.model.ViewOptions` (what the views show
    at first: ``colour_by="tightness"``, ``cover=True``, ``color_by="normal"``, ...), and
    ``size=(W, H)`` of the full render pass (default: the traced panel's pixels).

    Raises :class:`core.scene.SceneError` or :class:`core.expr.FormulaError` for bad input.

    Examples
    --------
    >>> app = build_app("sphere", window_size=(600, 240), size=(40, 30))  # doctest: +SKIP
    >>> app.image.rgb.shape                                               # doctest: +SKIP
    (30, 40, 3)
    """
    tree, trace, size, view = split_options(options)
    return App(scene or DEFAULT_SCENE, window_size=window_size, level=level,
               off_screen=off_screen, tree_options=tree, trace_options=trace, size=size,
               view=view)


def run(scene: str | None, screenshot: str | None = None, window_size=WINDOW_SIZE,
        level: int | None = None, **options) -> int:
    """``paratrace gui [SCENE] [--screenshot OUT.png]``: open the window (or, with
    ``screenshot``, draw it off-screen once, save it and return). ``options`` as
    :func:`build_app`'s. Returns 0.

    Raises :class:`core.scene.SceneError` / :class:`core.expr.FormulaError` for a bad scene
    or option, :class:`OSError` for a screenshot that cannot be written.
    """
    if screenshot is not None:
        _check_target(screenshot)
    elif not pv.OFF_SCREEN and _no_display():
        raise OSError("no display to open the window on (DISPLAY is not set); "
                      "use --screenshot OUT.png")
    app = build_app(scene, window_size=window_size, level=level,
                    off_screen=screenshot is not None or pv.OFF_SCREEN, **options)
    if screenshot is not None:
        try:
            app.screenshot(screenshot)
        finally:
            app.close()
        return 0
    app.interactive = True
    app.plotter.show()
    return 0
