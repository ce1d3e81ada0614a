"""The application's state and actions, with no window: one model, two faces.

:class:`Model` holds what the desktop window (:mod:`app.gui`) and the web page
(:mod:`app.web`) show — the scene and its surfaces' formulas and parameters, the tree options
(Sect. 3 of Barth, Lieger and Schindler 1994), the tree level shown, the trace options, the
image of the last full pass with its Newton-iteration heatmap (Sect. 5), the inspector's
selection — and every action a user takes on it (:meth:`Model.set_level`,
:meth:`Model.set_formula`, :meth:`Model.pick_pixel`, ...).

A face subclasses :class:`Model` and draws. The model tells it what changed through the
``_show_*`` hooks and asks it two things: the camera of its 3-D view (:meth:`view_camera`)
and that view's aspect (:meth:`view_aspect`). Every hook of the base class does nothing, so
a bare model is a headless application (scripts, tests):

>>> m = Model("sphere", size=(24, 18))
>>> m.set_formula("z", "0.5*cos(v)"), m.error
(True, '')
>>> m.set_formula("z", "cos(v"), "unbalanced parentheses" in m.error
(False, True)
>>> m.scene.surfaces[0].surface.z
'0.5*cos(v)'
>>> m.pick_pixel(12, 9); m.inspector_text().splitlines()[0].startswith("pixel (12, 9):")
True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields, replace

import numpy as np

from ..core import coloring as colouring
from ..core.config import TraceOptions, TreeOptions
from ..core.expr import FormulaError
from ..core.render import prepare, render
from ..core.scene import COLOR_MODES, Light, SceneError, load_scene
from ..core.verify import verify
from .gui_views import LevelBoxes, headlight_position, scale_top
from .images import heatmap_rgb

#: Height of the full render pass of a face that cannot say how many pixels its traced panel
#: has (a bare model; the web page): the width follows the 3-D view's aspect. The desktop
#: window traces at its panel's own resolution (:meth:`Model.panel_pixels`).
RENDER_HEIGHT = 160
#: The first pass after a change has this fraction of the full pass's width and height.
PREVIEW_FACTOR = 3
#: Size of the quick certified check after each change of a knob (the trade-off, live).
QUICK_VERIFY = (24, 18)
#: The default level: the deepest such that it and every level above have at most this many
#: nodes (Fig. 6 of the paper shows 512 parts).
DEFAULT_LEVEL_NODES = 600
#: Ranges of the controls.
TOLERANCE_RANGE = (0.03, 0.6)
MAX_DEPTH_RANGE = (1, 40)
ITERATIONS_RANGE = (1, 30)
#: The scene shown without an argument: the paper's goblet (Figs. 6 and 7).
DEFAULT_SCENE = "goblet"

#: What the enclosures can be coloured by (``paratrace gui --colour``) and what the heatmap
#: can count (``--heatmap``).
ENCLOSURE_COLOURS = ("level", "tightness")
HEAT_QUANTITIES = ("iterations", "nodes")
#: What the traced surfaces can be coloured by: the scene files' ``color_by`` modes
#: (:data:`core.scene.COLOR_MODES`, :mod:`core.coloring`), the one list both faces offer.
COLOR_BY_CHOICES = COLOR_MODES
#: What the pickers call them (the colour bar's label is :data:`core.coloring.LABELS`').
COLOR_BY_TITLES = {"gaussian_curvature": "Gaussian curvature",
                   "mean_curvature": "mean curvature", "area": "area element",
                   "iterations": "Newton iterations", "nodes": "tree nodes"}


def color_by_title(mode: str) -> str:
    """What the pickers call colouring ``mode``.

    >>> color_by_title("gaussian_curvature"), color_by_title("uv")
    ('Gaussian curvature', 'uv')
    """
    return COLOR_BY_TITLES.get(mode, mode)


@dataclass(frozen=True)
class ViewOptions:
    """What the views show at first (``paratrace gui --colour ... --cover ...``); every
    field is also a control of both faces.

    Attributes
    ----------
    colour_by : the enclosures' colours, ``"level"`` or ``"tightness"`` (axis box volume
        over enclosure volume)
    heat_quantity : what the heatmap counts, Newton ``"iterations"`` or tree ``"nodes"``
    cover : also show the leaves above the chosen level
    show_boxes : show the enclosures at all
    show_parallelograms : the leaves' parallelograms (Fig. 7) instead of the surface preview
    color_by : the traced surfaces' colouring, one of :data:`COLOR_BY_CHOICES`; None keeps
        each surface's own (its scene's ``color_by``, constant by default)

    Examples
    --------
    >>> ViewOptions(colour_by="tightness").cover
    False
    >>> ViewOptions(color_by="curvature")
    Traceback (most recent call last):
    ...
    ValueError: color_by must be one of constant, uv, normal, gaussian_curvature, \
mean_curvature, area, iterations, nodes, got 'curvature'
    """

    colour_by: str = "level"
    heat_quantity: str = "iterations"
    cover: bool = False
    show_boxes: bool = True
    show_parallelograms: bool = False
    color_by: str | None = None

    def __post_init__(self):
        for name, allowed in (("colour_by", ENCLOSURE_COLOURS),
                              ("heat_quantity", HEAT_QUANTITIES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, got "
                                 f"{getattr(self, name)!r}")
        if self.color_by is not None and self.color_by not in COLOR_BY_CHOICES:
            raise ValueError(f"color_by must be one of {', '.join(COLOR_BY_CHOICES)}, got "
                             f"{self.color_by!r}")

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]


_TREE_KEYS = set(TreeOptions.names())
_TRACE_KEYS = set(TraceOptions.names())
_VIEW_KEYS = set(ViewOptions.names())


def param_range(param, value: float) -> tuple[float, float]:
    """A parameter control's range: the parameter's [min, max], or ``value ± |value|`` (± 1
    at 0) where the surface file leaves it open."""
    lo, hi = param.min, param.max
    if not (math.isfinite(lo) and math.isfinite(hi)):
        span = abs(value) or 1.0
        lo, hi = value - span, value + span
    return lo, hi


def split_options(options: dict, command: str = "gui"):
    """Split keyword options into TreeOptions, TraceOptions, the render size and the
    :class:`ViewOptions`; bad values become a one-line :class:`SceneError`.

    Examples
    --------
    >>> tree, trace, size, view = split_options({"tolerance": 0.2, "cover": True})
    >>> tree.tolerance, size, view.cover
    (0.2, None, True)
    """
    options = dict(options)
    size = options.pop("size", None)
    unknown = set(options) - _TREE_KEYS - _TRACE_KEYS - _VIEW_KEYS
    if unknown:
        raise SceneError(f"{command}: unknown option(s) {', '.join(sorted(unknown))}")
    try:
        tree = TreeOptions(**{k: v for k, v in options.items() if k in _TREE_KEYS})
        trace = TraceOptions(**{k: v for k, v in options.items() if k in _TRACE_KEYS})
        view = ViewOptions(**{k: v for k, v in options.items() if k in _VIEW_KEYS})
    except (TypeError, ValueError) as err:
        raise SceneError(f"{command}: {err}") from None
    if size is not None:
        if len(size) != 2 or not all(int(s) >= 1 for s in size):
            raise SceneError(f"{command}: --size needs two positive numbers, got {size!r}")
        size = (int(size[0]), int(size[1]))
    return tree, trace, size, view


class Model:
    """The application's state and actions (see the module's docstring).

    Attributes
    ----------
    scene, scene_name : the :class:`core.scene.Scene` shown and the name it was loaded by
    tree_options, trace_options : :class:`core.config.TreeOptions`, ``TraceOptions``
    colour_by, heat_quantity, cover, show_boxes, show_parallelograms : what the views show
        (:class:`ViewOptions`)
    color_by : the traced surfaces' colouring forced on every surface (one of
        :data:`COLOR_BY_CHOICES`), or None: each surface's own (:meth:`shown_color_by`)
    prep : :class:`core.render.Prepared` of the current scene and options
    boxes : :class:`app.gui_views.LevelBoxes` of the current trees
    level : the tree level shown
    image : the last full :class:`core.render.Image`; ``traced_camera`` its camera
    selection : None, ``("part", surface, node)`` or ``("pixel", i, j)``; ``construction``
        (:class:`app.gui_inspector.PartConstruction`) or ``ray``
        (:class:`app.gui_inspector.RayGeometry`) of it, and ``selection_bounds``
    status : the status line's text; ``error`` the last error ('' if none)
    timings : seconds of the last ``preview`` and ``full`` passes, ``level`` switch,
        ``rebuild``, ``verify``
    """

    def __init__(self, scene_name, level=None, tree_options=None, trace_options=None,
                 size=None, view=None):
        self.tree_options = tree_options or TreeOptions()
        self.trace_options = trace_options or TraceOptions()
        self.size_option = size
        self.error = ""
        self.status = ""
        self.timings: dict[str, float] = {}
        view = view or ViewOptions()
        self.colour_by = view.colour_by
        self.heat_quantity = view.heat_quantity
        self.cover = view.cover
        self.show_boxes = view.show_boxes
        self.show_parallelograms = view.show_parallelograms
        self.color_by = view.color_by
        self.selection = None
        self.construction = None
        self.ray = None
        self.selection_bounds = None
        self.image = None
        self.traced_camera = None
        self._traced_view = None
        self.quick_verify: dict | None = None
        self._verify_due = True
        self._scene_from(scene_name)
        self.prep = prepare(self.scene, self.tree_options, self.trace_options)
        self.boxes = LevelBoxes(self.prep.trees, [p.transform for p in self.scene.surfaces])
        self.level = self._default_level() if level is None else self._clamp_level(level)

    # -- what a face provides (a bare model: the scene's own camera, a 4:3 view) ------------

    def view_camera(self):
        """The :class:`core.scene.Camera` of the 3-D view, which the render follows."""
        return self.prep.camera

    def view_aspect(self) -> float:
        """Width over height of the 3-D view (the render has the same aspect)."""
        return 4.0 / 3.0

    def panel_pixels(self) -> tuple[int, int] | None:
        """Width and height in screen pixels of the traced image as the face shows it (the
        full pass traces that many rays, one per pixel), or None if the face cannot say."""
        return None

    # -- what a face draws (hooks; the model calls them after each change) -----------------

    def _show_control(self, name: str, value) -> None:
        """A control's value changed without the user (``level``, ``tolerance``,
        ``max_depth``, ``max_iterations``, ``enclosure``, ``reduce``, ``colour_by``,
        ``color_by``, ``param:K:NAME``)."""

    def _show_scene(self) -> None:
        """A new scene: its camera, surface choice and parameter controls."""

    def _show_surfaces(self) -> None:
        """The surfaces' previews changed."""

    def _show_level(self) -> None:
        """The enclosures shown changed (level, cover, colouring, visibility, tree)."""

    def _show_parallelograms(self) -> None:
        """The leaves' parallelograms were switched or the tree changed."""

    def _show_image(self, image, preview: bool) -> None:
        """A new image (``preview``: the low-resolution pass) or heatmap quantity."""

    def _show_selection(self) -> None:
        """The inspector's selection changed (see :attr:`selection`)."""

    def _show_status(self, text: str) -> None:
        """The status line changed."""

    def _show_error(self, text: str) -> None:
        """The error line changed ('' clears it)."""

    def draw(self) -> None:
        """Put what changed on the screen."""

    def _defer(self, fn) -> bool:
        """Run ``fn`` (the full pass) later, after the preview is on the screen; False if the
        face cannot (then the model runs it at once)."""
        return False

    def _cancel_deferred(self) -> None:
        """Forget the deferred full pass, if any (a newer change came)."""

    # -- scene and tree -----------------------------------------------------------------

    def _scene_from(self, name):
        self.scene = load_scene(name)
        self.scene_name = str(name)
        self.scene.surfaces = [replace(p, params=dict(p.params)) for p in self.scene.surfaces]
        self._scene_color_by = [p.color_by for p in self.scene.surfaces]
        self._apply_color_by()

    def _apply_color_by(self) -> None:
        """Give every surface the forced colouring (:attr:`color_by`), or its own back; and
        the prepared scene its :class:`core.coloring.Coloring` of each (ranges estimated
        anew)."""
        for placed, own in zip(self.scene.surfaces, self._scene_color_by, strict=True):
            placed.color_by = self.color_by or own
        prep = getattr(self, "prep", None)
        if prep is not None and prep.scene is self.scene:
            prep.colorings = [colouring.coloring(p, t.params)
                              for p, t in zip(self.scene.surfaces, prep.trees, strict=True)]

    def _default_level(self) -> int:
        """The deepest level above which no level has more than DEFAULT_LEVEL_NODES nodes."""
        level = 0
        for k, lv in enumerate(self.levels()):
            if lv["nodes"] > DEFAULT_LEVEL_NODES:
                break
            level = k
        return level

    def _clamp_level(self, level) -> int:
        return int(min(max(0, int(level)), self.boxes.depth))

    def levels(self) -> list[dict]:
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

    def enclosure_kind(self, level: int | None = None) -> str:
        """What the enclosures of a level (default the shown one) are called in captions:
        parallelepipeds, axis boxes, or enclosures of both kinds (nodes keep their axis box
        where it is tighter, ``TreeOptions.box_if_tighter``)."""
        if self.tree_options.enclosure != "parallelepiped":
            return "axis boxes"
        level = self.level if level is None else level
        boxed = sum(int(np.count_nonzero(t.boxed()[t.level == level]))
                    for t in self.prep.trees)
        return f"enclosures ({boxed} boxes)" if boxed else "parallelepipeds"

    def _rebuild(self, what: str = "tree") -> None:
        """Build the trees again (options or parameters changed) and redraw everything."""
        start = time.perf_counter()
        self.prep = prepare(self.scene, self.tree_options, self.trace_options)
        self.boxes = LevelBoxes(self.prep.trees, [p.transform for p in self.scene.surfaces])
        self.level = self._clamp_level(self.level)
        self._show_control("level", self.level)
        self.timings["rebuild"] = time.perf_counter() - start
        self._redraw(surfaces=what == "surface")

    def _redraw(self, surfaces: bool) -> None:
        """After a new tree: the 3-D view anew (the surfaces too if they changed), then trace
        and verify again."""
        self.clear_selection(draw=False)
        if surfaces:
            self._show_surfaces()
        self._show_level()
        self._show_parallelograms()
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
        self._show_control("level", self.level)
        self._show_level()
        self._update_status()
        self.draw()
        self.timings["level"] = time.perf_counter() - start

    def set_tolerance(self, tolerance: float) -> None:
        """Subdivision tolerance (corner-box size over part size of a leaf); rebuilds."""
        if self._set_tree(tolerance=float(tolerance)) and tolerance > 0:
            self._show_control("tolerance", float(tolerance))

    def set_max_depth(self, depth: int) -> None:
        """Deepest tree level; rebuilds."""
        if self._set_tree(max_depth=int(depth)):
            self._show_control("max_depth", int(depth))

    def set_enclosure(self, kind: str) -> None:
        """``"parallelepiped"`` or ``"box"`` (axis-aligned interval boxes); rebuilds."""
        self._set_tree(enclosure=kind)
        self._show_control("enclosure", self.tree_options.enclosure)

    def set_reduce(self, on: bool) -> None:
        """Bottom-up reduction of the parents on or off; rebuilds."""
        self._set_tree(reduce=bool(on))
        self._show_control("reduce", self.tree_options.reduce)

    def set_box_if_tighter(self, on: bool) -> None:
        """Nodes keep their axis box where it is tighter (the traversal's enclosures, the
        default) or always their parallelepiped (the paper's, Figs. 6-7); rebuilds."""
        self._set_tree(box_if_tighter=bool(on))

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
        self._show_control("max_iterations", int(n))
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
        self._show_control(f"param:{surface}:{name}", value)
        self._clear_error()
        self._rebuild("surface")
        return None

    def set_formula(self, axis: str, text: str, surface: int = 0) -> bool:
        """Replace the formula of ``x``, ``y`` or ``z``. A bad formula leaves the surface as
        it was and is shown in the error line; returns whether the new formula was taken."""
        if axis not in ("x", "y", "z"):
            self.report(SceneError(f"no formula '{axis}': use x, y or z"))
            return False
        return self.set_surface_fields({axis: str(text)}, surface)

    def set_surface_fields(self, fields: dict, surface: int = 0) -> bool:
        """Replace any of a surface's ``x``, ``y``, ``z`` (formula text), ``u``, ``v``
        (domains: two numbers or constant formulas such as ``"2*pi"``) and ``defs`` (a dict of
        name to formula). The new surface is parsed and compiled (kernels come from the cache
        when seen before) before it replaces the old one: anything bad leaves the surface as
        it was and is shown in the error line. Returns whether the change was taken."""
        from ..core.scene import domain

        try:
            unknown = set(fields) - {"x", "y", "z", "u", "v", "defs"}
            if unknown:
                raise SceneError(f"cannot set {', '.join(sorted(unknown))}: use x, y, z, u, v "
                                 "or defs")
            placed = self.scene.surfaces[surface]
            changes = dict(fields)
            for axis in ("u", "v"):
                if axis in changes:
                    changes[axis] = domain(list(changes[axis]), axis)
            if "defs" in changes:
                changes["defs"] = {str(k): str(t) for k, t in changes["defs"].items()}
            new = replace(placed.surface, **changes)  # parses, may raise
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
            old = (self.scene, self.scene_name, self._scene_color_by)
            self._scene_from(name)
            self.prep = prepare(self.scene, self.tree_options, self.trace_options)
        except (SceneError, FormulaError) as err:
            self.scene, self.scene_name, self._scene_color_by = old
            return self.report(err)
        self._clear_error()
        self.boxes = LevelBoxes(self.prep.trees, [p.transform for p in self.scene.surfaces])
        self.level = self._default_level()
        self._show_control("level", self.level)
        self._show_control("color_by", self.shown_color_by())
        self._show_scene()
        self._redraw(surfaces=True)
        return None

    def surface_choices(self) -> list[str]:
        """What the surface picker offers: the sample surfaces (and the scene shown, if it is
        none of them)."""
        from ..core.scene import sample_names

        names = sample_names()
        return names if self.scene_name in names else [self.scene_name] + names

    def choice_title(self, choice: str) -> str:
        """What the surface picker calls a choice: a sample by its name, the file shown by
        its title (a surface file's ``name``, :attr:`core.scene.Scene.name`), not its path."""
        from ..core.scene import sample_names

        if choice == self.scene_name and choice not in sample_names():
            return self.scene.name
        return choice

    def param_items(self):
        """``(surface index, name, core.scene.Param, current value)`` of every parameter."""
        for k, placed in enumerate(self.scene.surfaces):
            for name, p in placed.surface.params.items():
                yield k, name, p, placed.params.get(name, p.value)

    def set_colour_by(self, what: str) -> None:
        """Colour the enclosures by ``"level"`` or by ``"tightness"``."""
        if what not in ENCLOSURE_COLOURS:
            return self.report(ValueError(f"colour the enclosures by "
                                          f"{' or '.join(ENCLOSURE_COLOURS)}, not {what!r}"))
        self.colour_by = what
        self._show_control("colour_by", what)
        self._show_level()
        self.draw()
        return None

    def set_color_by(self, mode: str | None) -> None:
        """Colour the traced surfaces by ``mode`` (one of :data:`COLOR_BY_CHOICES`:
        constant, uv, normal, Gaussian or mean curvature, area, Newton iterations or tree
        nodes, :mod:`core.coloring`), every surface alike; None gives each surface its own
        back. Traces again (the tree stays)."""
        if mode is not None and mode not in COLOR_BY_CHOICES:
            return self.report(ValueError(f"colour the surfaces by one of "
                                          f"{', '.join(COLOR_BY_CHOICES)}, not {mode!r}"))
        self.color_by = mode
        self._apply_color_by()
        self._show_control("color_by", self.shown_color_by())
        self._retrace()
        return None

    def shown_color_by(self) -> str:
        """The colouring the pickers show: the forced one, else the first surface's."""
        return self.color_by or self.scene.surfaces[0].color_by

    def colour_bar(self, image) -> dict | None:
        """The colour bar of ``image``'s colouring, if a surface's mode maps a number (the
        first such surface's): ``label``, ``range`` (lo, hi), the display colour ``table``
        (:func:`core.coloring.colormap`) and the tick ``fmt``; None for constant, uv and
        normal colourings."""
        for c in image.stats.get("colorings", []):
            if c.get("range") is not None:
                mode = c["color_by"]
                lo, hi = (float(x) for x in c["range"])
                counter = mode in colouring.COUNTERS
                fmt = "%.0f" if counter and hi - lo >= 4 else "%.3g"
                return {"mode": mode, "label": c.get("label", colouring.LABELS[mode]),
                        "range": (lo, hi), "table": colouring.colormap(mode), "fmt": fmt}
        return None

    def set_cover(self, on: bool) -> None:
        """Also show the leaves above the chosen level, so the boxes cover the surface."""
        self.cover = bool(on)
        self.set_level(self.level)

    def set_show_boxes(self, on: bool) -> None:
        self.show_boxes = bool(on)
        self._show_level()
        self.draw()

    def set_show_parallelograms(self, on: bool) -> None:
        """The leaves' approximating parallelograms (Fig. 7), gaps and all."""
        self.show_parallelograms = bool(on)
        self._show_parallelograms()
        self.draw()

    def set_heat_quantity(self, what: str) -> None:
        """The heatmap shows Newton ``"iterations"`` or tree ``"nodes"`` visited per pixel."""
        self.heat_quantity = what
        self._show_image(self.image, False)
        self.draw()

    def heatmap(self, image) -> dict:
        """The heatmap of ``image`` as shown: ``colours`` (H, W, 3) in [0, 1], ``title``
        (``"iterations"`` or ``"nodes"``), ``top`` of the colour scale, the ``mean`` line and
        the panel's ``caption``, which says how many pixels hit a surface (the nodes
        heatmap shows every pixel: a ray that misses visits nodes too)."""
        hit = image.surface_index >= 0
        hits = f"{int(np.count_nonzero(hit))} of {hit.size} pixels hit"
        if self.heat_quantity == "nodes":
            # every ray visits nodes, so every pixel is shown; the caption counts the hits
            values = image.nodes.astype(np.float64)
            title = "nodes"
            top = scale_top(values)
            colours = heatmap_rgb(values, vmax=top)
            mean = f"{values.mean():.1f} per pixel"
        else:
            values = image.iterations.astype(np.float64)
            title = "iterations"
            top = scale_top(values[hit])
            colours = heatmap_rgb(values, vmax=top, mask=hit)
            mean = f"{image.stats['newton_iterations_per_hit']:.2f} per hit"
        what = "tree nodes" if title == "nodes" else "Newton iterations"
        return {"colours": colours, "title": title, "top": top, "mean": mean,
                "caption": f"{what}: {mean} ({hits})"}

    # -- inspector ------------------------------------------------------------------------

    def pick_part(self, node: int, surface: int = 0) -> None:
        """Show the construction of part ``node`` of surface ``surface`` (Figs. 2–5)."""
        from .gui_inspector import part_construction

        k, node = int(surface), int(node)
        tree = self.prep.trees[k]
        placed = self.scene.surfaces[k]
        c = part_construction(placed.surface, tree.domain[node], placed.params or None,
                              placed.transform, self.tree_options.enclosure,
                              label=f"part {node} (level {tree.level[node]})")
        self.selection = ("part", k, node)
        self.construction, self.ray = c, None
        self.selection_bounds = c.line_boxes.bounds if c.parallelepiped is None \
            else c.parallelepiped.bounds
        self._show_selection()
        self.draw()

    def pick_pixel(self, i: int, j: int) -> None:
        """Show the ray of pixel (column i, row j from the top) of the shown image, as the
        tracer traced it (its event log, :func:`core.intersect.trace_logged`): the nodes it
        visited, its Newton paths, the proofs that settled its leaves and its retries
        (Sect. 4)."""
        from ..core.camera import primary_rays
        from ..core.intersect import trace_logged
        from .gui_inspector import ray_geometry

        i, j = int(i), int(j)
        height, width = self.image.surface_index.shape
        if not (0 <= i < width and 0 <= j < height):
            raise ValueError(f"pixel ({i}, {j}) outside the {width}x{height} image")
        origin, dirs = primary_rays(self.traced_camera, width, height)
        d = dirs[j, i, 0]
        paths = []
        for tree, kern, placed in zip(self.prep.trees, self.prep.kernels, self.scene.surfaces,
                                      strict=True):
            # the ray in the surface's frame (same t), as the tracer takes it
            o_s, d_s = placed.transform.to_surface(np.reshape(origin, (1, 3)),
                                                   np.reshape(d, (1, 3)))
            paths.append(trace_logged(tree, kern, o_s[0], d_s[0],
                                      options=self.prep.trace_options))
        surfaces = self.scene.surfaces
        r = ray_geometry(paths, self.boxes.frames, [p.surface for p in surfaces],
                         [p.params or None for p in surfaces],
                         [p.transform for p in surfaces],
                         origin, d, far=2.0 * self.prep.size, label=f"pixel ({i}, {j})")
        self.selection = ("pixel", i, j)
        self.construction, self.ray = None, r
        self.selection_bounds = r.iterated.bounds if r.iterated.n_cells else r.ray.bounds
        self._show_selection()
        self.draw()

    def inspector_text(self) -> str:
        """What the inspector says of the selection ('' if none)."""
        if self.construction is not None:
            return self.construction.summary
        if self.ray is not None:
            return self.ray.summary
        return ""

    def clear_selection(self, draw: bool = True) -> None:
        self.selection = None
        self.construction = self.ray = self.selection_bounds = None
        self._show_selection()
        if draw:
            self.draw()

    # -- tracing ----------------------------------------------------------------------------

    def render_size(self) -> tuple[int, int]:
        """The full pass's size: ``--size``, else the traced panel's own pixels
        (:meth:`panel_pixels`), else RENDER_HEIGHT rows at the view's aspect."""
        if self.size_option:
            return self.size_option
        shown = self.panel_pixels()
        if shown is not None:
            return shown
        return max(1, int(round(RENDER_HEIGHT * self.view_aspect()))), RENDER_HEIGHT

    def _view_state(self):
        return (self.view_camera(), self.render_size())

    def trace(self, width: int, height: int):
        """Ray-trace the scene from the view's camera at ``width × height``."""
        camera = self.view_camera()
        self.prep.camera = camera
        if not self.scene.lights:
            self.prep.lights = [Light(headlight_position(camera, self.prep.size), 1.0, False)]
        return render(self.prep, width, height, samples=1)

    def refresh(self, progressive: bool = True) -> None:
        """Trace again from the current camera: with ``progressive`` a low-resolution pass is
        shown first, then the full pass (deferred by the face when it can)."""
        self._cancel_deferred()
        if progressive:
            self.preview_pass()
            if self._defer(self._full_pass):
                return
        self._full_pass()

    def preview_pass(self) -> None:
        """The low-resolution pass (1/PREVIEW_FACTOR of the full pass's sides), drawn."""
        start = time.perf_counter()
        width, height = self.render_size()
        low = self.trace(max(1, width // PREVIEW_FACTOR), max(1, height // PREVIEW_FACTOR))
        self._show_image(low, True)
        self.draw()
        self.timings["preview"] = time.perf_counter() - start

    def _full_pass(self) -> None:
        start = time.perf_counter()
        width, height = self.render_size()
        self.image = self.trace(width, height)
        self.traced_camera = self.prep.camera
        self._traced_view = self._view_state()
        if self._verify_due:
            # the trade-off, live: a quick certified check of the current knobs
            t0 = time.perf_counter()
            self.quick_verify = verify(self.prep, *QUICK_VERIFY)
            self.timings["verify"] = time.perf_counter() - t0
            self._verify_due = False
        self._show_image(self.image, False)
        self._update_status()
        self.draw()
        self.timings["full"] = time.perf_counter() - start

    def view_moved(self) -> bool:
        """Whether the view's camera (or the render size) differs from the last full pass."""
        return self._view_state() != self._traced_view

    def camera_changed(self) -> None:
        """The camera moved (end of an interaction, a key): trace again if the view differs
        from the one last traced."""
        if self.view_moved():
            self.refresh(progressive=True)

    # -- status and errors --------------------------------------------------------------------

    def report(self, err) -> None:
        """Show an error (one line), keep running."""
        text = str(err).splitlines()[0] if str(err) else type(err).__name__
        if not isinstance(err, (SceneError, FormulaError, ValueError)):
            text = f"{type(err).__name__}: {text}"
        self.error = text
        self._show_error(text)
        self.draw()

    def _clear_error(self) -> None:
        self.error = ""
        self._show_error("")

    def _update_status(self) -> None:
        trees = self.prep.trees
        parts = sum(t.parts for t in trees)
        leaves = sum(t.leaves for t in trees)
        st = self.image.stats
        lv = self.levels()[self.level]
        pp, box = lv["volume_parallelepiped"], lv["volume_box"]
        ratio = f"{box / pp:.3g}" if pp > 0 and math.isfinite(box / pp) else "n/a"
        limits = sum(sum(t.limits.values()) for t in trees)
        self.status = (
            f"{self.prep.scene.name}: {parts} parts ({leaves} leaves), depth "
            f"{max(t.depth for t in trees)}, built {self.prep.build_seconds:.2f} s"
            f"{f', {limits} stopped by a limit' if limits else ''};  traced "
            f"{st['width']}x{st['height']} in {st['trace_seconds']:.3f} s, "
            f"{st['newton_iterations_per_hit']:.2f} iterations/hit;  level {self.level}: "
            f"{lv['nodes']} {self.enclosure_kind()}, box/enclosure volume {ratio}")
        q = self.quick_verify
        if q is not None:
            wrong = q["missed"] + q["false_hits"] + q["wrong_depth"]
            verdict = "exact" if not wrong else f"{wrong} wrong, {q['missed']} missed"
            self.status += f";  verify {q['width']}x{q['height']}: {verdict}"
        self._show_status(self.status)
