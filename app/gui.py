"""``paratrace gui``: the surface, its enclosures per tree level, and the ray-traced image
with its Newton-iteration heatmap, side by side in one pyvista window (Figs. 6–7 of Barth,
Lieger and Schindler 1994, and the statistics of Sect. 5).

Three linked views share one camera:

(a) the surface as a tessellated preview (orientation only) with the enclosures of the chosen
    tree level, translucent, coloured by level or by tightness (axis box volume over
    parallelepiped volume), and optionally the leaves' parallelograms (Fig. 7);
(b) the ray-traced image from (a)'s camera;
(c) the Newton iterations per pixel (or the tree nodes visited), with a colour bar.

Moving the camera in (a) traces again: a low-resolution pass first, then the full one. The
strip below holds the controls and a status line. Clicking a box in (a) shows that part's
construction (Figs. 2–5), clicking a pixel in (b) or (c) shows its ray's way through the tree
and the Newton path. Bad formulas and parameters are reported in the window, never raised.

Keys: ``z`` zooms view (a) to the selection, ``Escape`` clears it; pyvista's own keys stay
(``r`` resets the camera, ``q`` quits). A click is a press and release within two pixels.

Entry points: :func:`run` (the command line) and :func:`build_app` (tests, scripts).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pyvista as pv

from ..core.config import TraceOptions, TreeOptions
from ..core.expr import FormulaError
from ..core.render import prepare, render
from ..core.scene import Light, SceneError, load_scene
from ..core.verify import verify
from . import gui_controls, gui_panels
from .gui_controls import Controls
from .gui_events import WindowEvents
from .gui_views import LevelBoxes, camera_from_view, headlight_position, set_view_camera

#: The window's default size in pixels.
WINDOW_SIZE = (1500, 600)
#: Default height of the full render pass (the width follows view (a)'s aspect): small, so
#: that the window stays responsive on two cores (about 0.5–1 M rays per second).
RENDER_HEIGHT = 160
#: The first pass after a camera change has this fraction of the full pass's width and height.
PREVIEW_FACTOR = 3
#: Size of the quick certified check after each change of a knob (the trade-off, live).
QUICK_VERIFY = (24, 18)
#: Seconds between low-resolution passes while the camera is being dragged.
DRAG_INTERVAL = 0.12
#: The default level: the deepest such that it and every level above have at most this many
#: nodes (Fig. 6 of the paper shows 512 parts).
DEFAULT_LEVEL_NODES = 600
#: Ranges of the controls.
TOLERANCE_RANGE = (0.03, 0.6)
MAX_DEPTH_RANGE = (1, 40)
ITERATIONS_RANGE = (1, 30)
#: The scene shown without an argument: the paper's goblet (Figs. 6 and 7).
DEFAULT_SCENE = "goblet"

_TREE_KEYS = set(TreeOptions.names())
_TRACE_KEYS = set(TraceOptions.names())


def _options(options: dict):
    """Split keyword options into TreeOptions, TraceOptions and the render size; bad values
    become a one-line :class:`SceneError`."""
    options = dict(options)
    size = options.pop("size", None)
    unknown = set(options) - _TREE_KEYS - _TRACE_KEYS
    if unknown:
        raise SceneError(f"gui: unknown option(s) {', '.join(sorted(unknown))}")
    try:
        tree = TreeOptions(**{k: v for k, v in options.items() if k in _TREE_KEYS})
        trace = TraceOptions(**{k: v for k, v in options.items() if k in _TRACE_KEYS})
    except (TypeError, ValueError) as err:
        raise SceneError(f"gui: {err}") from None
    if size is not None:
        if len(size) != 2 or not all(int(s) >= 1 for s in size):
            raise SceneError(f"gui: --size needs two positive numbers, got {size!r}")
        size = (int(size[0]), int(size[1]))
    return tree, trace, size


class App:
    """The GUI's state and its window. Build one with :func:`build_app`.

    The public methods are what the controls call, so that scripts and tests can do what a
    user does: :meth:`set_level`, :meth:`set_tolerance`, :meth:`set_max_depth`,
    :meth:`set_max_iterations`, :meth:`set_enclosure`, :meth:`set_reduce`,
    :meth:`set_param`, :meth:`set_surface`, :meth:`set_formula`, :meth:`pick_part`,
    :meth:`pick_pixel`, :meth:`camera_changed`.

    Attributes
    ----------
    plotter : pyvista.Plotter
    controls : :class:`app.gui_controls.Controls` (``controls.widgets`` by name)
    prep : :class:`core.render.Prepared` of the current scene and options
    boxes : :class:`app.gui_views.LevelBoxes` of the current trees
    image : the last full :class:`core.render.Image`
    status : the status line's text; ``error`` the last error ('' if none)
    timings : seconds of the last ``preview`` and ``full`` passes, ``level`` switch,
        ``rebuild``
    """

    def __init__(self, scene_name, window_size=WINDOW_SIZE, level=None, off_screen=True,
                 tree_options=None, trace_options=None, size=None):
        self.tree_options = tree_options or TreeOptions()
        self.trace_options = trace_options or TraceOptions()
        self.size_option = size
        self.error = ""
        self.status = ""
        self.timings: dict[str, float] = {}
        self.colour_by = "level"
        self.heat_quantity = "iterations"
        self.cover = False
        self.show_boxes = True
        self.show_parallelograms = False
        self.selection = None
        self.interactive = False
        self.drag_interval = DRAG_INTERVAL
        self._traced_view = None
        self.quick_verify: dict | None = None
        self._verify_due = True
        self._scene_from(scene_name)
        self.prep = prepare(self.scene, self.tree_options, self.trace_options)
        self.boxes = LevelBoxes(self.prep.trees, [p.translate for p in self.scene.surfaces])
        self.level = self._default_level() if level is None else self._clamp_level(level)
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
        self.refresh(progressive=False)

    # -- scene and tree -----------------------------------------------------------------

    def _scene_from(self, name):
        self.scene = load_scene(name)
        self.scene_name = str(name)
        self.scene.surfaces = [replace(p, params=dict(p.params)) for p in self.scene.surfaces]

    def _default_level(self) -> int:
        """The deepest level above which no level has more than DEFAULT_LEVEL_NODES nodes."""
        level = 0
        for k, lv in enumerate(self._levels()):
            if lv["nodes"] > DEFAULT_LEVEL_NODES:
                break
            level = k
        return level

    def _clamp_level(self, level) -> int:
        return int(min(max(0, int(level)), self.boxes.depth))

    def _levels(self) -> list[dict]:
        """Per level: nodes and summed volumes over every surface's tree (cached per build)."""
        if getattr(self, "_levels_of", None) is self.prep.trees:
            return self._levels_rows
        per_tree = [t.levels() for t in self.prep.trees]
        out = []
        for lv in range(self.boxes.depth + 1):
            row = {"level": lv, "nodes": 0, "volume_parallelepiped": 0.0, "volume_box": 0.0}
            for levels in per_tree:
                if lv < len(levels):
                    for k in ("nodes", "volume_parallelepiped", "volume_box"):
                        row[k] += levels[lv][k]
            out.append(row)
        self._levels_of, self._levels_rows = self.prep.trees, out
        return out

    def _rebuild(self, what: str = "tree") -> None:
        """Build the trees again (options or parameters changed) and redraw everything."""
        start = time.perf_counter()
        self.prep = prepare(self.scene, self.tree_options, self.trace_options)
        self.boxes = LevelBoxes(self.prep.trees, [p.translate for p in self.scene.surfaces])
        self.level = self._clamp_level(self.level)
        self.controls.set_value("level", self.level, rng=(0, max(1, self.boxes.depth)))
        self.timings["rebuild"] = time.perf_counter() - start
        self._redraw(surfaces=what == "surface")

    def _redraw(self, surfaces: bool) -> None:
        """After a new tree: views (a) anew (the surfaces too if they changed), then trace
        and verify again."""
        self.clear_selection(draw=False)
        if surfaces:
            self.panels.show_surfaces()
        self.panels.show_level()
        self.panels.show_parallelograms()
        self._retrace()

    def _retrace(self) -> None:
        """Trace the current view again, and run the quick verify after it."""
        self._traced_view = None
        self._verify_due = True
        self.refresh(progressive=False)

    # -- what the controls do ---------------------------------------------------------

    def set_level(self, level: int) -> None:
        """Show the enclosures of tree level ``level`` (clamped to the tree)."""
        start = time.perf_counter()
        self.level = self._clamp_level(level)
        self.controls.set_value("level", self.level)
        self.panels.show_level()
        self._update_status()
        self.draw()
        self.timings["level"] = time.perf_counter() - start

    def set_tolerance(self, tolerance: float) -> None:
        """Subdivision tolerance (corner-box size over part size of a leaf); rebuilds."""
        if self._set_tree(tolerance=float(tolerance)) and tolerance > 0:
            shown = min(max(tolerance, TOLERANCE_RANGE[0]), TOLERANCE_RANGE[1])
            self.controls.set_value("tolerance", math.log10(shown),
                                    title=f"tolerance {tolerance:.3g}")

    def set_max_depth(self, depth: int) -> None:
        """Deepest tree level; rebuilds."""
        if self._set_tree(max_depth=int(depth)):
            self.controls.set_value("max_depth", int(depth))

    def set_enclosure(self, kind: str) -> None:
        """``"parallelepiped"`` or ``"box"`` (axis-aligned interval boxes); rebuilds."""
        self._set_tree(enclosure=kind)
        self.controls.set_state("enclosure", kind == "box")

    def set_reduce(self, on: bool) -> None:
        """Bottom-up reduction of the parents on or off; rebuilds."""
        self._set_tree(reduce=bool(on))
        self.controls.set_state("reduce", bool(on))

    def _set_tree(self, **changes) -> bool:
        """New tree options (rebuilds if they differ); False if they are invalid."""
        try:
            options = replace(self.tree_options, **changes)
        except ValueError as err:
            self.report(err)
            return False
        if options != self.tree_options:
            self.tree_options = options
            self._rebuild()
        return True

    def set_max_iterations(self, n: int) -> None:
        """Newton steps per start point (Fig. 11 shows what too few cost); traces again."""
        try:
            self.trace_options = replace(self.trace_options, max_iterations=int(n))
        except ValueError as err:
            return self.report(err)
        self.controls.set_value("max_iterations", int(n))
        self.prep.trace_options = self.trace_options
        self._retrace()
        return None

    def set_param(self, name: str, value, surface: int = 0) -> None:
        """Set a surface parameter; ``value`` may be a number or a constant formula such as
        ``"pi/4"``. Errors (unknown name, outside [min, max], bad formula) are shown."""
        try:
            placed = self.scene.surfaces[surface]
            spec = placed.surface.params.get(name)
            if spec is None:
                known = ", ".join(placed.surface.params) or "none"
                raise SceneError(f"unknown parameter '{name}' (the surface has {known})")
            if isinstance(value, str):
                from ..core.scene import constant
                value = constant(value, f"params.{name}")
            value = float(value)
            if not (spec.min <= value <= spec.max) or not math.isfinite(value):
                raise SceneError(f"parameter {name} = {value:g} outside [{spec.min:g}, "
                                 f"{spec.max:g}]")
        except (SceneError, FormulaError, IndexError) as err:
            return self.report(err)
        placed.params[name] = value
        key = f"param:{surface}:{name}" if len(self.scene.surfaces) > 1 else f"param:{name}"
        if key in self.controls.widgets:
            self.controls.set_value(key, value)
        self._clear_error()
        self._rebuild("surface")
        return None

    def set_formula(self, axis: str, text: str, surface: int = 0) -> bool:
        """Replace the formula of ``x``, ``y`` or ``z`` (there is no text entry in pyvista:
        this is the programmatic edit). A bad formula leaves the surface as it was and is
        shown in the status line; returns whether the new formula was taken."""
        try:
            if axis not in ("x", "y", "z"):
                raise SceneError(f"no formula '{axis}': use x, y or z")
            placed = self.scene.surfaces[surface]
            new = replace(placed.surface, **{axis: str(text)})  # parses, may raise
            new.kernels()
        except (SceneError, FormulaError, IndexError) as err:
            self.report(err)
            return False
        placed.surface = new
        self._clear_error()
        self._rebuild("surface")
        return True

    def set_surface(self, name: str) -> None:
        """Switch to another sample surface (or scene): a fresh tree, camera and sliders."""
        try:
            old = (self.scene, self.scene_name)
            self._scene_from(name)
            self.prep = prepare(self.scene, self.tree_options, self.trace_options)
        except (SceneError, FormulaError) as err:
            self.scene, self.scene_name = old
            return self.report(err)
        self._clear_error()
        self.boxes = LevelBoxes(self.prep.trees, [p.translate for p in self.scene.surfaces])
        self.level = self._default_level()
        self.controls.set_value("level", self.level, rng=(0, max(1, self.boxes.depth)))
        choices = gui_controls.surface_choices(self)
        if name in choices:
            self.controls.set_value("surface", choices.index(name), f"surface: {name}")
        gui_controls.param_sliders(self)
        set_view_camera(self.panels.view.camera, self.prep.camera)
        self.panels.view.reset_camera_clipping_range()
        self._redraw(surfaces=True)
        return None

    def set_colour_by(self, what: str) -> None:
        """Colour the enclosures by ``"level"`` or by ``"tightness"``."""
        self.colour_by = what
        self.panels.show_level()
        self.draw()

    def set_cover(self, on: bool) -> None:
        """Also show the leaves above the chosen level, so the boxes cover the surface."""
        self.cover = bool(on)
        self.set_level(self.level)

    def set_show_boxes(self, on: bool) -> None:
        self.show_boxes = bool(on)
        self.panels.show_level()
        self.draw()

    def set_show_parallelograms(self, on: bool) -> None:
        """The leaves' approximating parallelograms (Fig. 7), gaps and all."""
        self.show_parallelograms = bool(on)
        self.panels.show_parallelograms()
        self.draw()

    def set_heat_quantity(self, what: str) -> None:
        """The heatmap shows Newton ``"iterations"`` or tree ``"nodes"`` visited per pixel."""
        self.heat_quantity = what
        self.panels.show_image(self.image)
        self.draw()

    # -- inspector ------------------------------------------------------------------------

    def pick_part(self, node: int, surface: int = 0) -> None:
        """Show the construction of part ``node`` of surface ``surface`` (Figs. 2–5)."""
        self.selection = ("part", int(surface), int(node))
        self.panels.show_part(int(surface), int(node))
        self.draw()

    def pick_pixel(self, i: int, j: int) -> None:
        """Show the ray of pixel (column i, row j from the top) of the shown image: the nodes
        it visited and its Newton path."""
        self.selection = ("pixel", int(i), int(j))
        self.panels.show_ray(int(i), int(j))
        self.draw()

    def pick_at(self, x: int, y: int) -> bool:
        """A click at display position (x, y): a box in view (a), a pixel in (b) or (c)."""
        return self.panels.pick_at(x, y)

    def zoom_to_selection(self) -> None:
        """Move view (a)'s camera in on the selected part (or the ray's leaves), keeping the
        direction, and trace again (key ``z``)."""
        if self.selection is None:
            return
        self.panels.view.reset_camera(render=False, bounds=self.panels.selection_bounds)
        self.panels.view.reset_camera_clipping_range()
        self.camera_changed()

    def clear_selection(self, draw: bool = True) -> None:
        self.selection = None
        self.panels.clear_inspector()
        if draw:
            self.draw()

    # -- tracing ----------------------------------------------------------------------------

    def render_size(self) -> tuple[int, int]:
        """The full pass's size: ``--size``, else RENDER_HEIGHT rows at view (a)'s aspect."""
        if self.size_option:
            return self.size_option
        aspect = self.panels.view_aspect()
        return max(1, int(round(RENDER_HEIGHT * aspect))), RENDER_HEIGHT

    def _view_state(self):
        cam = self.panels.view.camera
        return (tuple(cam.position), tuple(cam.focal_point), tuple(cam.up),
                float(cam.view_angle), self.render_size())

    def trace(self, width: int, height: int):
        """Ray-trace the scene from view (a)'s camera at ``width × height``."""
        camera = camera_from_view(self.panels.view.camera)
        self.prep.camera = camera
        if not self.scene.lights:
            self.prep.lights = [Light(headlight_position(camera, self.prep.size), 1.0, False)]
        return render(self.prep, width, height, samples=1)

    def refresh(self, progressive: bool = True) -> None:
        """Trace again from the current camera: with ``progressive`` a low-resolution pass is
        shown first, then the full pass (deferred to a timer when the window is live)."""
        self.events.cancel()
        if progressive:
            self.preview_pass()
            if self.interactive:
                self.events.defer(self._full_pass)
                return
        self._full_pass()

    def preview_pass(self) -> None:
        """The low-resolution pass (1/PREVIEW_FACTOR of the full pass's sides), drawn."""
        start = time.perf_counter()
        width, height = self.render_size()
        low = self.trace(max(1, width // PREVIEW_FACTOR), max(1, height // PREVIEW_FACTOR))
        self.panels.show_image(low, preview=True)
        self.draw()
        self.timings["preview"] = time.perf_counter() - start

    def _full_pass(self) -> None:
        start = time.perf_counter()
        width, height = self.render_size()
        self.image = self.trace(width, height)
        self._traced_view = self._view_state()
        if self._verify_due:
            # the trade-off, live: a quick certified check of the current knobs
            t0 = time.perf_counter()
            self.quick_verify = verify(self.prep, *QUICK_VERIFY)
            self.timings["verify"] = time.perf_counter() - t0
            self._verify_due = False
        self.panels.show_image(self.image)
        if self.selection and self.selection[0] == "pixel":
            self.panels.clear_pixel_marker()
        self._update_status()
        self.draw()
        self.timings["full"] = time.perf_counter() - start

    def view_moved(self) -> bool:
        """Whether view (a)'s camera (or the render size) differs from the last full pass."""
        return self._view_state() != self._traced_view

    def camera_changed(self) -> None:
        """The camera moved (end of an interaction, a key): trace again if the view differs
        from the one last traced."""
        if self.view_moved():
            self.refresh(progressive=True)

    # -- status and errors --------------------------------------------------------------------

    def report(self, err) -> None:
        """Show an error in the window (one line), keep running."""
        text = str(err).splitlines()[0] if str(err) else type(err).__name__
        if not isinstance(err, (SceneError, FormulaError, ValueError)):
            text = f"{type(err).__name__}: {text}"
        self.error = text
        self.panels.show_error(text)
        self.draw()

    def _clear_error(self) -> None:
        self.error = ""
        self.panels.show_error("")

    def _update_status(self) -> None:
        trees = self.prep.trees
        parts = sum(t.parts for t in trees)
        leaves = sum(t.leaves for t in trees)
        st = self.image.stats
        lv = self._levels()[self.level]
        pp, box = lv["volume_parallelepiped"], lv["volume_box"]
        kind = "parallelepipeds" if self.tree_options.enclosure == "parallelepiped" \
            else "axis boxes"
        ratio = f"{box / pp:.3g}" if pp > 0 and math.isfinite(box / pp) else "n/a"
        limits = sum(sum(t.limits.values()) for t in trees)
        self.status = (
            f"{self.prep.scene.name}: {parts} parts ({leaves} leaves), depth "
            f"{max(t.depth for t in trees)}, built {self.prep.build_seconds:.2f} s"
            f"{f', {limits} stopped by a limit' if limits else ''};  traced "
            f"{st['width']}x{st['height']} in {st['trace_seconds']:.3f} s, "
            f"{st['newton_iterations_per_hit']:.2f} iterations/hit;  level {self.level}: "
            f"{lv['nodes']} {kind}, box/enclosure volume {ratio}")
        q = self.quick_verify
        if q is not None:
            wrong = q["missed"] + q["false_hits"] + q["wrong_depth"]
            verdict = "exact" if not wrong else f"{wrong} wrong, {q['missed']} missed"
            self.status += f";  verify {q['width']}x{q['height']}: {verdict}"
        self.panels.show_status(self.status)

    # -- drawing ------------------------------------------------------------------------------

    def draw(self) -> None:
        """Render the window now, also before the first ``show`` (``Plotter.render`` alone
        does nothing then, and a screenshot would be stale)."""
        pl = self.plotter
        if pl.render_window is None:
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
    the goblet), drawn once. ``options``: any field of :class:`core.config.TreeOptions` or
    :class:`core.config.TraceOptions`, and ``size=(W, H)`` of the full render pass.

    Raises :class:`core.scene.SceneError` or :class:`core.expr.FormulaError` for bad input.

    Examples
    --------
    >>> app = build_app("sphere", window_size=(600, 240), size=(40, 30))  # doctest: +SKIP
    >>> app.image.rgb.shape                                               # doctest: +SKIP
    (30, 40, 3)
    """
    tree, trace, size = _options(options)
    return App(scene or DEFAULT_SCENE, window_size=window_size, level=level,
               off_screen=off_screen, tree_options=tree, trace_options=trace, size=size)


def run(scene: str | None, screenshot: str | None = None, window_size=WINDOW_SIZE,
        level: int | None = None, **options) -> int:
    """``paratrace gui [SCENE] [--screenshot OUT.png]``: open the window (or, with
    ``screenshot``, draw it off-screen once, save it and return). Returns 0.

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
