"""``paratrace web``: the application in a browser (and in a Jupyter cell), through trame.

The web face of :class:`app.model.Model`, beside the desktop window of :mod:`app.gui`: the
same three linked views — (a) the enclosures of a tree level over the surface's preview
(rendered on the server, :class:`trame_pyvista.PyVistaRemoteView`; drag to turn it, and the
render follows), (b) the exact ray-traced image and (c) its Newton-iteration (or tree-node)
heatmap (Figs. 6–7 and Sect. 5 of Barth, Lieger and Schindler 1994) — with the same controls
(the traced image's colouring too, :data:`app.model.COLOR_BY_CHOICES`, with its colour bar
where the mode maps a number), plus what a browser does well: text fields for x, y, z,
the u and v domains and ``[defs]``, a slider and a number box for each of the surface's
``[params]``, a surface picker, and downloads of the render (PNG, EXR) and of the surface
file (TOML). Clicking a pixel of (b)
or (c) shows its ray's way through the tree and its Newton path; clicking a box in (a) shows
the part's construction (Figs. 2–5).

A formula is taken when its field loses focus or on Enter: it is parsed and compiled (the
kernels come from the cache when seen before) and the views are redrawn; a bad formula's
one-line error shows under the field in red and the previous surface stays.

Every change that traces again is progressive: a pass at 1/:data:`app.model.PREVIEW_FACTOR`
of the sides goes to the page first, the full pass follows.

One server holds one model: every tab connected to it shows (and drives) the same state.
A teacher runs one server per student (``paratrace web --port 8081``, ``--port 8082``, ...).

Entry points: :func:`run` (``paratrace web``), :func:`show` (Jupyter) and :func:`build`.
"""

from __future__ import annotations

import asyncio
import base64
import io
import itertools
import math
import tempfile
from pathlib import Path

import numpy as np
import pyvista as pv

from .gui_panels import VIEW_BOTTOM, VIEW_TOP, SceneView
from .gui_views import camera_from_view, set_view_camera
from .model import (
    COLOR_BY_CHOICES,
    DEFAULT_SCENE,
    ITERATIONS_RANGE,
    MAX_DEPTH_RANGE,
    TOLERANCE_RANGE,
    Model,
    color_by_title,
    param_range,
    split_options,
)

#: Size of view (a) on the server until the browser tells its own.
VIEW_SIZE = (520, 390)
#: Seconds the full pass waits after the preview, so that the preview reaches the page.
PREVIEW_LEAD = 0.03
#: The formula fields of the page, in order.
FIELDS = ("x", "y", "z", "u_lo", "u_hi", "v_lo", "v_hi", "defs")
#: Steps of the parameter sliders between [min, max].
PARAM_STEPS = 200
#: Size in pixels of the colour bar's picture under image (b).
COLOUR_BAR_SIZE = (256, 12)

_servers = itertools.count()


def png_bytes(colours) -> bytes:
    """An 8-bit PNG of display colours ``(H, W, 3)`` in [0, 1] (row 0 on top)."""
    from PIL import Image

    data = np.round(np.clip(colours, 0.0, 1.0) * 255).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(data), "RGB").save(buf, format="PNG")
    return buf.getvalue()


def data_url(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def colour_bar_colours(table, size=COLOUR_BAR_SIZE) -> np.ndarray:
    """A horizontal colour bar ``(height, width, 3)`` of a display colour table (rows of
    :func:`core.coloring.colormap`), low values on the left, drawn as the render maps them
    (linearly between the table's rows).

    >>> colour_bar_colours(np.array([[0.0, 0, 0], [1.0, 1, 1]]), (3, 1))[0, :, 0].tolist()
    [0.0, 0.5, 1.0]
    """
    width, height = size
    table = np.asarray(table, dtype=np.float64)
    s = np.linspace(0.0, 1.0, width)
    knots = np.linspace(0.0, 1.0, len(table))
    row = np.stack([np.interp(s, knots, table[:, c]) for c in range(3)], axis=-1)
    return np.repeat(row[None], height, axis=0)


def defs_text(defs: dict) -> str:
    """``[defs]`` as the page's text: one ``name = formula`` a line."""
    return "\n".join(f"{k} = {t}" for k, t in defs.items())


def parse_defs(text: str) -> dict:
    """The page's ``[defs]`` text back to a dict; a bad line is a one-line
    :class:`core.scene.SceneError` naming it."""
    from ..core.scene import SceneError

    defs = {}
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        name, eq, formula = line.partition("=")
        if not eq or not name.strip().isidentifier() or not formula.strip():
            raise SceneError(f"defs line {n}: expected 'name = formula', got {line.strip()!r}")
        defs[name.strip()] = formula.strip()
    return defs


def _number(x: float) -> str:
    return repr(float(x))


class WebApp(Model):
    """The model's web face: a trame page on ``server`` (see the module's docstring).

    The page's state variables (``server.state``) mirror the model: ``level``, ``box_count``,
    ``render_src``/``heat_src`` (PNG data URLs), ``render_caption``, ``image_serial`` (one
    more per full pass), ``status``, ``error``, ``field_errors``, ``inspector``, ...
    """

    def __init__(self, server, scene_name, level=None, tree_options=None, trace_options=None,
                 size=None, view_size=VIEW_SIZE, view=None):
        self.server = server
        self.state = server.state
        self.plotter = None
        self._pending = None
        self._press = None            # where the button went down in view (a)
        self._serial = 0
        self._view_dirty = True       # view (a) changed since it was last rendered
        self.progressive_knobs = True
        super().__init__(scene_name, level=level, tree_options=tree_options,
                         trace_options=trace_options, size=size, view=view)
        self.plotter = pv.Plotter(off_screen=True, window_size=list(view_size))
        self.plotter.render_window.SetMultiSamples(0)
        self.plotter.set_background(VIEW_BOTTOM, top=VIEW_TOP)
        self.scene_view = SceneView(self, self.plotter)
        self.state.update({
            "error": "", "field_errors": {f: "" for f in FIELDS}, "status": "",
            "inspector": "", "render_src": "", "heat_src": "", "render_caption": "",
            "heat_caption": "", "heat_top": "", "image_serial": 0, "box_count": 0,
            "view_caption": "", "surfaces": self._surface_items(),
            "level_max": max(1, self.boxes.depth),
            "tolerance_range": [math.log10(t) for t in TOLERANCE_RANGE],
            "max_depth_range": list(MAX_DEPTH_RANGE),
            "iterations_range": list(ITERATIONS_RANGE),
            "level": self.level, "log_tolerance": 0.0, "tolerance_text": "",
            "max_depth": min(self.tree_options.max_depth, MAX_DEPTH_RANGE[1]),
            "max_iterations": min(self.trace_options.max_iterations, ITERATIONS_RANGE[1]),
            "axis_boxes": self.tree_options.enclosure == "box",
            "reduce": self.tree_options.reduce, "tightness": self.colour_by == "tightness",
            "cover": self.cover, "show_boxes": self.show_boxes,
            "parallelograms": self.show_parallelograms,
            "heat_nodes": self.heat_quantity == "nodes", "marker": "",
            "color_by": self.shown_color_by(),
            "color_modes": [{"title": color_by_title(m), "value": m} for m in COLOR_BY_CHOICES],
            "color_bar_src": "", "color_bar_low": "", "color_bar_high": "",
            "color_bar_label": "",
        })
        self._show_control("tolerance", self.tree_options.tolerance)
        self._show_scene()
        self.scene_view.show_level()
        self.scene_view.show_surfaces()
        self._set_level_state()
        self.refresh(progressive=False)
        self._listen()

    # -- what the model asks of the page ------------------------------------------------

    def view_camera(self):
        return camera_from_view(self.scene_view.view.camera)

    def view_aspect(self) -> float:
        return self.scene_view.view_aspect()

    # -- what the page shows of the model ---------------------------------------------

    def _show_control(self, name: str, value) -> None:
        s = self.state
        if name == "level":
            s.level = int(value)
            s.level_max = max(1, self.boxes.depth)
        elif name == "tolerance":
            shown = min(max(value, TOLERANCE_RANGE[0]), TOLERANCE_RANGE[1])
            s.log_tolerance = math.log10(shown)
            s.tolerance_text = f"{value:.3g}"
        elif name in ("max_depth", "max_iterations"):
            s[name] = int(value)
        elif name == "enclosure":
            s.axis_boxes = value == "box"
        elif name == "reduce":
            s.reduce = bool(value)
        elif name == "colour_by":
            s.tightness = value == "tightness"
        elif name == "color_by":
            s.color_by = value
        elif name.startswith("param:"):
            s.params = self._param_rows()

    def _param_rows(self) -> list[dict]:
        rows = []
        multi = len(self.scene.surfaces) > 1
        for k, name, p, value in self.param_items():
            lo, hi = param_range(p, value)
            label = f"{self.scene.surfaces[k].surface.name}: {name}" if multi else name
            rows.append({"key": f"{k}:{name}", "label": label, "value": float(value),
                         "min": lo, "max": hi, "step": (hi - lo) / PARAM_STEPS,
                         "text": f"{value:.6g}"})
        return rows

    def _show_scene(self) -> None:
        s = self.state
        surface = self.scene.surfaces[0].surface
        s.surface = self.scene_name
        s.surfaces = self._surface_items()
        s.formula_note = "" if len(self.scene.surfaces) == 1 else \
            f"the formulas of {surface.name}, the first of {len(self.scene.surfaces)} surfaces"
        self._fields = {"x": surface.x, "y": surface.y, "z": surface.z,
                        "u_lo": _number(surface.u[0]), "u_hi": _number(surface.u[1]),
                        "v_lo": _number(surface.v[0]), "v_hi": _number(surface.v[1]),
                        "defs": defs_text(surface.defs)}
        for f, text in self._fields.items():
            s[f"field_{f}"] = text
        s.field_errors = {f: "" for f in FIELDS}
        s.params = self._param_rows()
        set_view_camera(self.scene_view.view.camera, self.prep.camera)
        self.scene_view.view.reset_camera_clipping_range()
        self._view_dirty = True

    def _surface_items(self) -> list[dict]:
        """The surface picker's items: each choice by its title (a file by its ``name``)."""
        return [{"title": self.choice_title(c), "value": c} for c in self.surface_choices()]

    def _show_surfaces(self) -> None:
        self.scene_view.show_surfaces()
        self._view_dirty = True

    def _set_level_state(self) -> None:
        grid = self.boxes.grid(self.level, self.cover)
        self.state.box_count = int(grid.n_cells)
        level = f"level {self.level}" + (" and leaves above" if self.cover else "")
        self.state.view_caption = f"{grid.n_cells} {self.enclosure_kind()}, {level}"

    def _show_level(self) -> None:
        self.scene_view.show_level()
        self._set_level_state()
        self._view_dirty = True

    def _show_parallelograms(self) -> None:
        self.scene_view.show_parallelograms()
        self._view_dirty = True

    def _show_image(self, image, preview: bool) -> None:
        from .images import srgb_encode

        s = self.state
        heat = self.heatmap(image)
        s.render_src = data_url(png_bytes(srgb_encode(image.rgb)))
        s.heat_src = data_url(png_bytes(heat["colours"]))
        height, width = image.surface_index.shape
        what = "preview" if preview else "ray traced"
        ms = image.stats["trace_seconds"] * 1e3
        s.render_caption = f"{what} {width}x{height}, {ms:.0f} ms"
        bar = self.colour_bar(image)
        if bar is None:
            s.color_bar_src = s.color_bar_low = s.color_bar_high = s.color_bar_label = ""
        else:
            s.color_bar_src = data_url(png_bytes(colour_bar_colours(bar["table"])))
            lo, hi = bar["range"]
            s.color_bar_low, s.color_bar_high = bar["fmt"] % lo, bar["fmt"] % hi
            s.color_bar_label = bar["label"]
        s.heat_caption = heat["caption"]
        s.heat_top = f"colour scale 0 to {heat['top']:.0f} {heat['title']}"
        if not preview:
            self._serial += 1
            s.image_serial = self._serial
            if self.selection and self.selection[0] == "pixel":
                s.marker = ""          # a new image: the ray shown is of the old one

    def _show_selection(self) -> None:
        if self.plotter is not None:
            self.scene_view.show_selection()
            self._view_dirty = True
        self.state.inspector = self.inspector_text()
        self.state.marker = self._marker_style()

    def _marker_style(self) -> str:
        """CSS of the ring around the selected pixel over images (b) and (c) ('' if none),
        in percent of the image (as the desktop's marker, a pixel and a half around)."""
        if self.selection is None or self.selection[0] != "pixel" or self.image is None:
            return ""
        _, i, j = self.selection
        height, width = self.image.surface_index.shape
        pad = 1.5
        return (f"position: absolute; pointer-events: none; border: 2px solid #cc0d8c; "
                f"left: {100 * (i - pad) / width:.3f}%; top: {100 * (j - pad) / height:.3f}%; "
                f"width: {100 * (1 + 2 * pad) / width:.3f}%; "
                f"height: {100 * (1 + 2 * pad) / height:.3f}%;")

    def _show_status(self, text: str) -> None:
        self.state.status = text

    def _show_error(self, text: str) -> None:
        self.state.error = text

    def draw(self) -> None:
        """Render view (a) if it changed (the remote view pushes the new frame); the images
        and texts go with the state."""
        if self.plotter is not None and self._view_dirty:
            self._view_dirty = False
            self.plotter.render()

    def _defer(self, fn) -> bool:
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return False
        self._pending = loop.create_task(self._later(fn))
        return True

    async def _later(self, fn) -> None:
        await asyncio.sleep(PREVIEW_LEAD)   # the preview goes out to the page first
        self._pending = None
        with self.state:
            try:
                fn()
            except Exception as err:  # noqa: BLE001 - shown in the page, never a crash
                self.report(err)

    async def settled(self) -> None:
        """Wait until the deferred full pass, if any, is done (in a notebook: ``await
        app.settled()`` after a change, before reading the image)."""
        while self._pending is not None:
            await asyncio.wait({self._pending})

    def _cancel_deferred(self) -> None:
        if self._pending is not None:
            self._pending.cancel()
            self._pending = None

    def _retrace(self) -> None:
        # knobs trace progressively in the page (a preview, then the full pass)
        self._traced_view = None
        self._verify_due = True
        self.refresh(progressive=True)

    def close(self) -> None:
        """Give the server's render window back (the server itself stops with its loop)."""
        self._cancel_deferred()
        self.plotter.close()

    # -- what the page's controls do ------------------------------------------------------

    def _guard(self, fn, *args):
        try:
            return fn(*args)
        except Exception as err:  # noqa: BLE001 - shown in the page, never a crash
            self.report(err)
            return None

    def _listen(self) -> None:
        s, ctrl = self.state, self.server.controller

        def on(name, action):
            s.change(name)(lambda **kw: self._guard(action, kw[name]))

        on("level", lambda v: int(v) != self.level and self.set_level(int(v)))
        on("log_tolerance", self._on_tolerance)
        on("max_depth", lambda v: int(v) != self.tree_options.max_depth
           and self.set_max_depth(int(v)))
        on("max_iterations", lambda v: int(v) != self.trace_options.max_iterations
           and self.set_max_iterations(int(v)))
        on("axis_boxes", lambda v: (self.tree_options.enclosure == "box") != bool(v)
           and self.set_enclosure("box" if v else "parallelepiped"))
        on("reduce", lambda v: self.tree_options.reduce != bool(v)
           and self.set_reduce(bool(v)))
        on("tightness", lambda v: (self.colour_by == "tightness") != bool(v)
           and self.set_colour_by("tightness" if v else "level"))
        on("cover", lambda v: self.cover != bool(v) and self.set_cover(bool(v)))
        on("show_boxes", lambda v: self.show_boxes != bool(v) and self.set_show_boxes(bool(v)))
        on("parallelograms", lambda v: self.show_parallelograms != bool(v)
           and self.set_show_parallelograms(bool(v)))
        on("heat_nodes", lambda v: (self.heat_quantity == "nodes") != bool(v)
           and self.set_heat_quantity("nodes" if v else "iterations"))
        on("surface", lambda v: v and v != self.scene_name and self.set_surface(v))
        on("color_by", lambda v: v and v != self.shown_color_by() and self.set_color_by(v))
        ctrl.trigger("apply_fields")(lambda texts=None: self._guard(self.apply_fields, texts))
        ctrl.trigger("set_param")(lambda key, value: self._guard(self._on_param, key, value))
        ctrl.trigger("pick_pixel")(lambda *a: self._guard(self.pick_at_image, *a))
        ctrl.trigger("view_press")(lambda x, y: setattr(self, "_press", (x, y)))
        ctrl.trigger("view_release")(lambda *a: self._guard(self.view_released, *a))
        ctrl.trigger("clear_selection")(lambda: self._guard(self.clear_selection))
        ctrl.trigger("download")(lambda what: self._guard(self.download, what))
        ctrl.trigger("camera_moved")(lambda *_: self._guard(self.camera_changed))

    def _on_tolerance(self, x) -> None:
        tolerance = float(f"{10 ** float(x):.3g}")
        if tolerance != self.tree_options.tolerance:
            self.set_tolerance(tolerance)

    def _on_param(self, key: str, value) -> None:
        k, name = key.split(":", 1)
        self.set_param(name, value, surface=int(k))
        if self.error:   # the slider and the box go back to the value in force
            self.state.params = self._param_rows()
            self.state.dirty("params")

    def apply_fields(self, texts: dict | None = None) -> bool:
        """Take the page's formula fields (``texts`` by field name, else the state's): those
        that differ from the surface in force go to :meth:`Model.set_surface_fields`
        together; an error is shown under the fields that changed (and the surface stays).
        Returns whether a change was taken."""
        from ..core.scene import SceneError

        s = self.state
        texts = {f: str((texts or {}).get(f, s[f"field_{f}"]) or "").strip() for f in FIELDS}
        changed = [f for f in FIELDS if texts[f] != self._fields[f].strip()]
        errors = {f: "" for f in FIELDS}
        if not changed:
            s.field_errors = errors
            if self.error:
                self._clear_error()
            return False
        changes = {f: texts[f] for f in changed if f in ("x", "y", "z")}
        for axis in ("u", "v"):
            if f"{axis}_lo" in changed or f"{axis}_hi" in changed:
                changes[axis] = [texts[f"{axis}_lo"], texts[f"{axis}_hi"]]
        try:
            if "defs" in changed:
                changes["defs"] = parse_defs(texts["defs"])
        except SceneError as err:
            self.report(err)
            ok = False
        else:
            ok = self.set_surface_fields(changes)
        if ok:
            self._fields.update({f: texts[f] for f in changed})
        else:
            for f in changed:
                errors[f] = self.error
        s.field_errors = errors
        return ok

    def pick_at_image(self, x, y, shown_width, shown_height) -> None:
        """A click at (x, y) CSS pixels of the image (b) or (c), shown ``shown_width ×
        shown_height``: the ray of that pixel of the full image."""
        height, width = self.image.surface_index.shape
        i = int(math.floor(float(x) / max(1e-9, float(shown_width)) * width))
        j = int(math.floor(float(y) / max(1e-9, float(shown_height)) * height))
        self.pick_pixel(min(max(i, 0), width - 1), min(max(j, 0), height - 1))

    def view_released(self, x, y) -> None:
        """The mouse button came up at (x, y) in view (a): a click (a press there, within
        :data:`app.gui_events.CLICK_SLOP` pixels) picks; the end of a drag does not."""
        from .gui_events import CLICK_SLOP

        press, self._press = self._press, None
        if press is not None and max(abs(float(x) - float(press[0])),
                                     abs(float(y) - float(press[1]))) <= CLICK_SLOP:
            self.pick_at_view(x, y)

    def pick_at_view(self, x, y) -> None:
        """A click at display position (x, y) of view (a) (origin lower left): the part of
        the box there, if any."""
        if not self.scene_view.pick_box(int(round(float(x))), int(round(float(y)))):
            self.clear_selection()

    def download(self, what: str):
        """The bytes of a download (as a trame attachment): the render as ``png`` or ``exr``
        (every channel), or the surface file as ``toml``."""
        return self.server.protocol.addAttachment(self.download_bytes(what))

    def download_bytes(self, what: str) -> bytes:
        if what == "toml":
            return surface_toml(self)
        if what not in ("png", "exr"):
            raise ValueError(f"no download '{what}' (use png, exr or toml)")
        from .images import write_image

        image = self.image
        data = {k: v for k, v in image.channels().items() if k not in ("R", "G", "B")}
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"render.{what}"
            write_image(path, image.rgb, data)
            return path.read_bytes()


def surface_toml(app) -> bytes:
    """The first surface in force as a surface file (docs/formats.rst): its formulas,
    domains, ``[defs]``, ``[params]`` at their current values and the view's camera."""
    import tomli_w

    placed = app.scene.surfaces[0]
    s = placed.surface
    data = {"name": s.name}
    if s.description:
        data["description"] = s.description
    data.update({"x": s.x, "y": s.y, "z": s.z, "u": list(s.u), "v": list(s.v)})
    if s.params:
        data["params"] = {}
        for name, p in s.params.items():
            entry = {"value": float(placed.params.get(name, p.value))}
            if math.isfinite(p.min):
                entry["min"] = p.min
            if math.isfinite(p.max):
                entry["max"] = p.max
            data["params"][name] = entry
    if s.defs:
        data["defs"] = dict(s.defs)
    cam = app.view_camera()
    data["camera"] = {"position": list(cam.position), "look_at": list(cam.look_at),
                      "up": list(cam.up), "fov": cam.fov}
    return tomli_w.dumps(data).encode("utf-8")


# -- the page ------------------------------------------------------------------------------

_IMG_STYLE = "width: 100%; image-rendering: pixelated; cursor: crosshair; display: block;"
_PICK = ("trigger('pick_pixel', [$event.offsetX, $event.offsetY, $event.target.clientWidth, "
         "$event.target.clientHeight])")


def _view_click(what: str) -> str:
    """A press or release in view (a), with its display position (origin lower left)."""
    return (f"$event.position && trigger('view_{what}', [$event.position.x, "
            "$event.position.y])")


def _download(what: str, mime: str) -> str:
    return f"utils.download(surface + '.{what}', trigger('download', ['{what}']), '{mime}')"


def _page(app: WebApp):
    """The page's layout (vuetify 3) for ``app``."""
    from trame.ui.vuetify3 import SinglePageLayout
    from trame.widgets import html
    from trame.widgets import vuetify3 as v3
    from trame_pyvista import PyVistaRemoteView

    server = app.server
    # the fields' texts go with the trigger (their v-model updates may come after it)
    apply = ("trigger('apply_fields', [{" + ", ".join(f"{f}: field_{f}" for f in FIELDS)
             + "}])")
    enter = {"__events": [("keydown_enter", "keydown.enter")], "keydown_enter": apply}
    with SinglePageLayout(server, full_height=True) as layout:
        layout.title.set_text("paratrace")
        with layout.toolbar:
            v3.VSpacer()
            v3.VSelect(v_model=("surface", app.scene_name), items=("surfaces",),
                       item_title="title", item_value="value", label="surface",
                       density="compact", hide_details=True,
                       style="max-width: 220px", classes="mx-2", id="surface")
            for what, mime in (("png", "image/png"), ("exr", "image/x-exr"),
                               ("toml", "application/toml")):
                v3.VBtn(f"{what.upper()}", prepend_icon="mdi-download", variant="text",
                        click=_download(what, mime), id=f"download-{what}")
        with layout.content:
            with v3.VContainer(fluid=True, classes="pa-2"):
                with v3.VRow(dense=True):
                    with v3.VCol(cols=3):
                        html.Div("{{ formula_note }}", v_if="formula_note",
                                 classes="text-caption")
                        for axis in ("x", "y", "z"):
                            v3.VTextField(v_model=(f"field_{axis}",), label=f"{axis}(u, v)",
                                          density="compact", blur=apply, **enter,
                                          id=f"field-{axis}",
                                          error_messages=(f"field_errors.{axis} ? "
                                                          f"[field_errors.{axis}] : []",))
                        for axis in ("u", "v"):
                            with v3.VRow(dense=True):
                                for end in ("lo", "hi"):
                                    with v3.VCol():
                                        v3.VTextField(
                                            v_model=(f"field_{axis}_{end}",),
                                            label=f"{axis} {'from' if end == 'lo' else 'to'}",
                                            density="compact", blur=apply, **enter,
                                            id=f"field-{axis}-{end}",
                                            error_messages=(
                                                f"field_errors.{axis}_{end} ? "
                                                f"[field_errors.{axis}_{end}] : []",))
                        v3.VTextarea(v_model=("field_defs",), label="defs (name = formula)",
                                     rows=2, auto_grow=True, density="compact", blur=apply,
                                     id="field-defs",
                                     error_messages=("field_errors.defs ? "
                                                     "[field_errors.defs] : []",))
                        html.Div("{{ error }}", v_show="error", id="error",
                                 style="color: #c62828; font-size: 0.85rem;")
                        html.Div("parameters", v_if="params.length",
                                 classes="text-subtitle-2 mt-2")
                        with v3.VRow(v_for="p in params", key="p.key", dense=True,
                                     align="center"):
                            with v3.VCol(cols=8):
                                v3.VSlider(model_value=("p.value",), min=("p.min",),
                                           max=("p.max",), step=("p.step",),
                                           label=("p.label",), density="compact",
                                           hide_details=True,
                                           end="trigger('set_param', [p.key, $event])")
                            with v3.VCol(cols=4):
                                v3.VTextField(model_value=("p.text",), density="compact",
                                              hide_details=True,
                                              change="trigger('set_param', "
                                                     "[p.key, $event.target.value])")
                    with v3.VCol(cols=9):
                        with v3.VRow(dense=True):
                            with v3.VCol(cols=4):
                                html.Div("(a) {{ view_caption }}", id="view-caption",
                                         classes="text-caption")
                                # the images' aspect (VIEW_SIZE), so that the render frames
                                # what the view shows
                                with html.Div(style="width: 100%; aspect-ratio: 4 / 3; "
                                                    "position: relative;", id="view"):
                                    view = PyVistaRemoteView(
                                        app.plotter, interactive_ratio=1, still_ratio=1,
                                        interactor_events=("view_events",
                                                           ["EndAnimation",
                                                            "LeftButtonPress",
                                                            "LeftButtonRelease"]),
                                        EndAnimation="trigger('camera_moved')",
                                        LeftButtonPress=_view_click("press"),
                                        LeftButtonRelease=_view_click("release"))
                            with v3.VCol(cols=4):
                                html.Div("(b) {{ render_caption }}", id="render-caption",
                                         classes="text-caption")
                                with html.Div(style="position: relative;"):
                                    html.Img(src=("render_src",), id="render",
                                             style=_IMG_STYLE, click=_PICK)
                                    html.Div(v_if="marker", style=("marker",),
                                             classes="pixel-marker")
                                html.Span("{{ image_serial }}", id="image-serial",
                                          style="display: none;")
                                v3.VSelect(v_model=("color_by",), items=("color_modes",),
                                           item_title="title", item_value="value",
                                           label="colour by", density="compact",
                                           hide_details=True, classes="mt-1", id="color-by")
                                with html.Div(v_show="color_bar_src", id="color-bar",
                                              classes="text-caption"):
                                    html.Img(src=("color_bar_src",),
                                             style="width: 100%; height: 12px; "
                                                   "display: block;")
                                    with html.Div(style="display: flex; justify-content: "
                                                        "space-between;"):
                                        html.Span("{{ color_bar_low }}")
                                        html.Span("{{ color_bar_label }}")
                                        html.Span("{{ color_bar_high }}")
                            with v3.VCol(cols=4):
                                html.Div("(c) {{ heat_caption }}", id="heat-caption",
                                         classes="text-caption")
                                with html.Div(style="position: relative;"):
                                    html.Img(src=("heat_src",), id="heat",
                                             style=_IMG_STYLE, click=_PICK)
                                    html.Div(v_if="marker", style=("marker",),
                                             classes="pixel-marker")
                                html.Div("{{ heat_top }}", classes="text-caption")
                        with v3.VRow(dense=True):
                            with v3.VCol(cols=3):
                                v3.VSlider(v_model=("level",), min=0, max=("level_max",),
                                           step=1, label="level", thumb_label=True,
                                           hide_details=True, density="compact",
                                           id="level")
                            with v3.VCol(cols=3):
                                v3.VSlider(v_model=("log_tolerance",),
                                           min=("tolerance_range[0]",),
                                           max=("tolerance_range[1]",), step=0.01,
                                           label=("'tolerance ' + tolerance_text",),
                                           hide_details=True, density="compact",
                                           id="tolerance")
                            with v3.VCol(cols=3):
                                v3.VSlider(v_model=("max_depth",),
                                           min=("max_depth_range[0]",),
                                           max=("max_depth_range[1]",), step=1,
                                           label="max depth", thumb_label=True,
                                           hide_details=True, density="compact",
                                           id="max-depth")
                            with v3.VCol(cols=3):
                                v3.VSlider(v_model=("max_iterations",),
                                           min=("iterations_range[0]",),
                                           max=("iterations_range[1]",), step=1,
                                           label="Newton iterations", thumb_label=True,
                                           hide_details=True, density="compact",
                                           id="max-iterations")
                        with v3.VRow(dense=True):
                            for name, label in (("axis_boxes", "axis boxes"),
                                                ("reduce", "reduction"),
                                                ("tightness", "colour: tightness"),
                                                ("cover", "leaves above"),
                                                ("show_boxes", "enclosures"),
                                                ("parallelograms", "parallelograms"),
                                                ("heat_nodes", "heatmap: nodes")):
                                v3.VCheckbox(v_model=(name,), label=label, density="compact",
                                             hide_details=True, classes="mr-2")
                        html.Div("{{ status }}", id="status", classes="text-caption")
                        with html.Div(v_show="inspector", classes="mt-2"):
                            html.Pre("{{ inspector }}", id="inspector",
                                     style="white-space: pre-wrap; font-size: 0.8rem;")
                            v3.VBtn("clear", size="small", variant="text",
                                    click="trigger('clear_selection')")
    app.view = view
    return layout


def build(scene: str | None = None, server=None, level: int | None = None, **options):
    """The web application for ``scene`` (a scene or surface file, or a sample's name;
    default the goblet) on a trame ``server`` (a new one if None): returns
    ``(app, layout)``. ``options`` as :func:`app.gui.build_app`'s.

    Raises :class:`core.scene.SceneError` or :class:`core.expr.FormulaError` for bad input.
    """
    import os

    from trame.app import get_server

    if not os.environ.get("DISPLAY"):
        # view (a) renders off-screen on the server: without a display, Mesa's EGL at once
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    tree, trace, size, view = split_options(options, "web")
    if server is None:
        server = get_server(f"paratrace_{next(_servers)}", client_type="vue3")
    app = WebApp(server, scene or DEFAULT_SCENE, level=level, tree_options=tree,
                 trace_options=trace, size=size, view=view)
    layout = _page(app)
    return app, layout


def run(scene: str | None, port: int = 8080, host: str = "localhost", level=None,
        **options) -> int:
    """``paratrace web [SCENE] [--port N] [--host H]``: serve the application until
    interrupted. Returns 0."""
    app, _ = build(scene, level=level, **options)
    app.server.start(port=port, host=host, open_browser=False, show_connection_info=True)
    return 0


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` now."""
    import socket

    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


class Shown:
    """The application started in a Jupyter kernel by :func:`show`: displayed as an
    ``<iframe>`` of its page. ``app`` is the :class:`WebApp`, ``url`` the page's address;
    ``await shown.ready`` waits until the server listens."""

    def __init__(self, app, layout, url: str, height: int):
        self.app, self.layout, self.url, self.height = app, layout, url, height

    @property
    def ready(self):
        return self.app.server.ready

    def _repr_html_(self) -> str:
        return (f'<iframe src="{self.url}" style="border: none; width: 100%; '
                f'height: {self.height}px;" title="paratrace"></iframe>')


def show(scene: str | None = None, height: int = 900, port: int | None = None,
         host: str = "127.0.0.1", **options) -> Shown:
    """In Jupyter: ``show("cycloid")`` as a cell's last line displays the application in
    the cell's output. Its server runs in the kernel's event loop (it starts when the cell
    ends) on ``port`` (a free one if None). ``options`` as :func:`build`'s."""
    app, layout = build(scene, **options)
    port = free_port(host) if port is None else int(port)
    app.server.start(exec_mode="task", port=port, host=host, open_browser=False,
                     show_connection_info=False, disable_logging=True, timeout=0)
    return Shown(app, layout, f"http://{host}:{port}/index.html", height)
