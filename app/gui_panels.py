"""The GUI's panels: view (a) with the surface, the enclosures and the inspector; the image
panels (b) and (c); the control strip's status and error lines; picking.

:class:`SceneView` draws view (a) of a model (:class:`app.model.Model`) in one renderer of a
plotter — the desktop window's and the web page's alike; :class:`Panels` adds the desktop
window's image panels, control strip and picking. They own the actors and swap their
datasets; the model owns the state and the inspector's geometry, and calls them. Actors are
replaced by name (``add_mesh(..., name=...)``), all with ``render=False``: the app draws once
per change.
"""

from __future__ import annotations

import math

import numpy as np
import pyvista as pv
from vtkmodules.vtkRenderingCore import vtkCellPicker

from .gui_text import elide, elide_lines, text_scale
from .gui_views import (
    fit_image_camera,
    image_pixels,
    image_quad,
    image_texture,
    level_ticks,
    parallelograms,
    surface_preview,
)
from .images import HEATMAP_CMAP, srgb_encode

#: Backgrounds: view (a) a soft gradient, the image panels and the strip plain.
VIEW_TOP, VIEW_BOTTOM = (0.97, 0.97, 0.99), (0.80, 0.83, 0.88)
PANEL_BG = (0.93, 0.93, 0.95)
STRIP_BG = (0.985, 0.985, 0.99)
INK = (0.12, 0.12, 0.16)
ERROR_RED = (0.78, 0.08, 0.08)
#: Colours of the construction, as the paper's figures: yellow end boxes of the u- and
#: v-lines (Fig. 2), red corner boxes (Fig. 3), and the parallelepiped (Fig. 5).
LINE_BOX = (0.98, 0.80, 0.10)
CORNER_BOX = (0.86, 0.12, 0.12)
PARALLELEPIPED = (0.10, 0.35, 0.80)
PATCH = (0.95, 0.45, 0.15)
#: The ray inspector: tested, entered and iterated nodes; the ray; Newton's iterates; the
#: sub-parts a retry enclosed afresh (a grazing ray's leaf that no proof settled).
TESTED, ENTERED, ITERATED = (0.55, 0.55, 0.6), (0.2, 0.55, 0.9), (0.95, 0.5, 0.05)
RETRIED = (0.1, 0.65, 0.3)
RAY, ITERATE = (0.8, 0.05, 0.55), (0.05, 0.05, 0.05)
BOX_OPACITY = 0.35
BOX_EDGE = (0.1, 0.1, 0.15)
BOX_EDGE_OPACITY = 0.9
FADED_BOX_OPACITY = 0.06
FADED_SURFACE_OPACITY = 0.35
#: The image panels' content is this much wider than the image (room for the colour bar).
HEAT_ROOM = 1.24
#: ... and framed with this margin around it (room for the caption).
IMAGE_MARGIN = 1.16
#: Font sizes at the design size (app.gui_text.DESIGN_SIZE): captions, colour bars' titles
#: and tick labels.
CAPTION_FONT = 8.0
BAR_TITLE_FONT = 15.0
BAR_LABEL_FONT = 15.0
#: Colour bars: the level or tightness legend of view (a), horizontal at its bottom right;
#: the image panels' colour bars, vertical at their right.
LEGEND_BAR = {"vertical": False, "position_x": 0.55, "position_y": 0.02, "width": 0.42,
              "height": 0.1}
PANEL_BAR = {"vertical": True, "position_x": 0.8, "position_y": 0.1, "width": 0.12,
             "height": 0.68}
#: The titles of view (a)'s legends.
LEVEL_LEGEND, TIGHTNESS_LEGEND = "tree level", "box / enclosure volume"
#: The vertical colour bar of panel (b) is titled by the mapped quantity's symbol (its full
#: name is in the caption); its titles differ from the heatmap's ("iterations", "nodes"):
#: pyvista keeps colour bars by title.
SHORT_TITLES = {"gaussian_curvature": "K", "mean_curvature": "H", "area": "area",
                "iterations": "iterations ", "nodes": "nodes "}

VIEW, BEAUTY, HEAT, STRIP = (0, 0), (0, 1), (0, 2), (1, 0)
_INSPECT = ("patch", "lines", "line_boxes", "corners", "pp", "tested", "entered",
            "iterated", "retried", "ray", "iterates", "hit")


class SceneView:
    """Actors and datasets of view (a): the surfaces, the enclosures of the level, the
    parallelograms and the inspector's construction or ray, in subplot (0, 0) of
    ``plotter`` (default: the model's ``plotter``)."""

    def __init__(self, app, plotter=None):
        self.app = app
        self.pl = app.plotter if plotter is None else plotter
        self._picker = vtkCellPicker()
        self._picker.SetTolerance(0.0005)
        self._picker.PickFromListOn()
        self.captions = {}

    def _font(self, size: float) -> int:
        return max(4, int(round(size * text_scale(self.pl.window_size))))

    def _panel_width(self, where) -> float:
        """Width in pixels of a subplot."""
        x0, _, x1, _ = self.pl.renderers[self.pl.renderers.loc_to_index(where)].GetViewport()
        return (x1 - x0) * self.pl.window_size[0]

    def colour_bar(self, title, mapper, place, n_labels=5, fmt="%.3g"):
        """A colour bar of ``mapper``'s lookup table at ``place`` (a dict such as
        :data:`LEGEND_BAR`), with readable tick labels."""
        return self.pl.add_scalar_bar(title, mapper=mapper, n_labels=n_labels, fmt=fmt,
                                      title_font_size=self._font(BAR_TITLE_FONT),
                                      label_font_size=self._font(BAR_LABEL_FONT), color=INK,
                                      unconstrained_font_size=True, render=False, **place)

    def remove_bars(self, *titles) -> None:
        for title in titles:
            if title in self.pl.scalar_bars:
                self.pl.remove_scalar_bar(title, render=False)

    def renderer(self, where):
        self.pl.subplot(*where)
        return self.pl.renderer

    @property
    def view(self):
        return self.pl.renderers[self.pl.renderers.loc_to_index(VIEW)]

    def view_aspect(self) -> float:
        x0, y0, x1, y1 = self.view.GetViewport()
        w, h = self.pl.window_size
        return max(1e-3, (x1 - x0) * w) / max(1e-3, (y1 - y0) * h)

    # -- view (a) ---------------------------------------------------------------------------

    def caption(self, where, text, name, position=(0.01, 0.945), size=CAPTION_FONT,
                color=INK, backdrop=False, tail="", width=None):
        """Text in a panel, at a position in the panel's fractions (on a light backdrop where
        it lies over the scene), each line elided with "…" to fit ``width`` (a fraction of
        the panel; default: up to its right edge). With ``tail``, the caption is ``text +
        tail`` and ``text`` (a surface's name) is shortened first."""
        self.captions[name] = (where, text, name, position, size, color, backdrop, tail,
                                width)
        self.renderer(where)
        actor = self.pl.add_text(text + tail, position=position, viewport=True,
                                 font_size=self._font(size), color=color, name=name,
                                 render=False)
        room = self._panel_width(where) * ((1.0 - 2 * position[0]) if width is None
                                           else width)
        prop = actor.GetTextProperty()
        if tail and "\n" not in text + tail:
            actor.SetInput(elide(text, room, prop, tail=tail))
        else:
            actor.SetInput(elide_lines(text + tail, room, prop))
        if backdrop:
            actor.prop.background_color = (1.0, 1.0, 1.0)
            actor.prop.background_opacity = 0.75
        return actor

    def recaption(self) -> None:
        """Every caption again, elided to the window's new size."""
        for args in list(self.captions.values()):
            self.caption(*args)

    def remove_caption(self, where, name) -> None:
        self.captions.pop(name, None)
        self.renderer(where)
        self.pl.remove_actor(name, render=False)

    def show_surfaces(self) -> None:
        """The tessellated previews (one actor per placed surface)."""
        self.renderer(VIEW)
        self.surface_actors = []
        for k in range(getattr(self, "_n_surfaces", 0)):
            self.pl.remove_actor(f"surface:{k}", render=False)
        scene = self.app.scene
        for k, placed in enumerate(scene.surfaces):
            mesh = surface_preview(placed.surface, placed.params or None, placed.transform)
            actor = self.pl.add_mesh(mesh, color=placed.color, smooth_shading=True,
                                     specular=0.25, name=f"surface:{k}", reset_camera=False,
                                     pickable=False, render=False,
                                     backface_params={"color": placed.back})
            self.surface_actors.append(actor)
        self._n_surfaces = len(scene.surfaces)
        self._surface_visibility()

    def _surface_visibility(self) -> None:
        for actor in getattr(self, "surface_actors", []):
            actor.visibility = not self.app.show_parallelograms

    def show_level(self) -> None:
        """The enclosures of the chosen level, one grid of hexahedra."""
        app = self.app
        start_grid = app.boxes.grid(app.level, app.cover)
        self.renderer(VIEW)
        self.remove_bars(LEVEL_LEGEND, TIGHTNESS_LEGEND)
        if app.colour_by == "tightness":
            lo, hi = app.boxes.tightness_range
            kw = {"scalars": "tightness", "cmap": "plasma", "clim": (lo, hi),
                  "log_scale": True, "nan_color": (0.6, 0.6, 0.6)}
        else:
            kw = {"scalars": "level", "cmap": "turbo", "clim": (0, max(1, app.boxes.depth))}
        faded = app.selection is not None
        if start_grid.n_cells == 0:
            self.pl.remove_actor("boxes", render=False)
            self.box_actor = None
        else:
            self.box_actor = self.pl.add_mesh(
                start_grid, opacity=FADED_BOX_OPACITY if faded else BOX_OPACITY, show_edges=True,
                edge_color=BOX_EDGE, edge_opacity=BOX_EDGE_OPACITY, line_width=1,
                lighting=True,
                show_scalar_bar=False, name="boxes", reset_camera=False, render=False, **kw)
            self.box_actor.visibility = app.show_boxes
            if app.show_boxes:
                self._legend(TIGHTNESS_LEGEND if app.colour_by == "tightness"
                             else LEVEL_LEGEND, faded)
        if self.box_actor is None or not app.show_boxes:
            self.remove_caption(VIEW, "legend:title")
        n = start_grid.n_cells
        kind = app.enclosure_kind()
        level = f"level {app.level}" + (" and leaves above" if app.cover else "")
        self.caption(VIEW, app.prep.scene.name, "caption:view", tail=f": {n} {kind}, {level}")

    def _legend(self, title: str, faded: bool) -> None:
        """The legend of the boxes' colours at the bottom right of view (a): the bar with
        its ticks below it, its title above it (VTK would draw the title into the ticks);
        hidden while the inspector fades the boxes."""
        tightness = title == TIGHTNESS_LEGEND
        bar = self.colour_bar(title, self.box_actor.mapper, LEGEND_BAR,
                              n_labels=3 if tightness else level_ticks(self.app.boxes.depth),
                              fmt="%.3g" if tightness else "%.0f")
        bar.SetTextPositionToPrecedeScalarBar()      # ticks below the bar
        bar.SetTitle("")
        bar.SetVisibility(not faded)
        top = LEGEND_BAR["position_y"] + LEGEND_BAR["height"] + 0.01
        label = self.caption(VIEW, title, "legend:title",
                             position=(LEGEND_BAR["position_x"], top),
                             width=LEGEND_BAR["width"])
        label.SetVisibility(not faded)

    def show_parallelograms(self) -> None:
        """The leaves' parallelograms (Fig. 7); the preview surface hides while they show."""
        self.renderer(VIEW)
        if not self.app.show_parallelograms:
            self.pl.remove_actor("parallelograms", render=False)
        else:
            meshes = [parallelograms(t, p.transform)
                      for t, p in zip(self.app.prep.trees, self.app.scene.surfaces,
                                      strict=True)]
            mesh = meshes[0] if len(meshes) == 1 else pv.merge(meshes)
            self.pl.add_mesh(mesh, color=(0.55, 0.78, 0.45), show_edges=True,
                             edge_color=(0.2, 0.35, 0.15), line_width=1, name="parallelograms",
                             reset_camera=False, pickable=False, render=False)
        self._surface_visibility()

    # -- inspector -------------------------------------------------------------------------

    def _fade(self, faded: bool) -> None:
        """Fade the level's boxes and the surface while the inspector shows a construction
        (and hide the boxes' legend, which the inspector's text needs the room of)."""
        if getattr(self, "box_actor", None) is not None:
            self.box_actor.prop.opacity = FADED_BOX_OPACITY if faded else BOX_OPACITY
        for title in (LEVEL_LEGEND, TIGHTNESS_LEGEND):
            if title in self.pl.scalar_bars:
                self.pl.scalar_bars[title].SetVisibility(not faded)
        label = self.renderer(VIEW).actors.get("legend:title")
        if label is not None:
            label.SetVisibility(not faded)
        for actor in getattr(self, "surface_actors", []):
            actor.prop.opacity = FADED_SURFACE_OPACITY if faded else 1.0

    def clear_inspector(self) -> None:
        self.renderer(VIEW)
        for name in _INSPECT:
            self.pl.remove_actor(f"inspect:{name}", render=False)
        self.remove_caption(VIEW, "inspect:text")
        self.clear_pixel_marker()
        self._fade(False)

    def clear_pixel_marker(self) -> None:
        """The marker of the selected pixel (none in view (a))."""

    def _pixel_marker(self, i, j, width, height) -> None:
        """Mark the selected pixel (none in view (a))."""

    def show_selection(self) -> None:
        """The model's selection: a part's construction, a ray, or nothing."""
        app = self.app
        if app.construction is not None:
            self.show_part(app.construction)
        elif app.ray is not None:
            self.show_ray(app.ray)
        else:
            self.clear_inspector()

    def show_part(self, c) -> None:
        """A part's :class:`app.gui_inspector.PartConstruction`: its patch, u- and v-lines,
        their end boxes, the corner boxes and the parallelepiped (Figs. 2–5)."""
        self.clear_inspector()
        self.construction = c        # what the view shows
        pl = self.pl
        self.renderer(VIEW)
        self._fade(True)
        add = {"reset_camera": False, "pickable": False, "render": False}
        if c.patch.n_points:
            pl.add_mesh(c.patch, color=PATCH, name="inspect:patch", **add)
        if c.lines.n_points:
            pl.add_mesh(c.lines, color=(0.05, 0.05, 0.05), line_width=3,
                        name="inspect:lines", **add)
        pl.add_mesh(c.line_boxes, color=LINE_BOX, opacity=0.45, show_edges=True,
                    edge_color=(0.55, 0.42, 0.0), edge_opacity=1.0, line_width=2,
                    name="inspect:line_boxes", **add)
        pl.add_mesh(c.corner_boxes, color=CORNER_BOX, opacity=0.4, show_edges=True,
                    edge_color=(0.5, 0.0, 0.0), edge_opacity=1.0, line_width=2,
                    name="inspect:corners", **add)
        if c.parallelepiped is not None:
            pl.add_mesh(c.parallelepiped, color=PARALLELEPIPED, opacity=0.12,
                        show_edges=True, edge_color=PARALLELEPIPED, edge_opacity=1.0,
                        line_width=3, name="inspect:pp", **add)
        self.caption(VIEW, c.summary, "inspect:text", position=(0.01, 0.015), size=6.5,
                     backdrop=True)

    def show_ray(self, r) -> None:
        """A ray's :class:`app.gui_inspector.RayGeometry` (the model's selected pixel): the
        nodes it was tested against and entered, the leaves iterated, the sub-parts its
        retries enclosed, the Newton iterates; a marker on the pixel."""
        self.clear_inspector()
        self.ray = r                 # what the view shows
        _, i, j = self.app.selection
        height, width = self.app.image.surface_index.shape
        pl = self.pl
        self.renderer(VIEW)
        self._fade(True)
        add = {"reset_camera": False, "pickable": False, "render": False}
        if r.tested.n_cells:
            pl.add_mesh(r.tested, style="wireframe", color=TESTED, line_width=1, opacity=0.5,
                        name="inspect:tested", **add)
        if r.entered.n_cells:
            pl.add_mesh(r.entered, style="wireframe", color=ENTERED, line_width=2,
                        name="inspect:entered", **add)
        if r.iterated.n_cells:
            pl.add_mesh(r.iterated, color=ITERATED, opacity=0.6, show_edges=True,
                        edge_color=ITERATED, edge_opacity=1.0, line_width=2,
                        name="inspect:iterated", **add)
        if r.retried.n_cells:
            pl.add_mesh(r.retried, color=RETRIED, opacity=0.45, show_edges=True,
                        edge_color=RETRIED, edge_opacity=1.0, line_width=2,
                        name="inspect:retried", **add)
        pl.add_mesh(r.ray, color=RAY, line_width=3, name="inspect:ray", **add)
        if r.iterates.n_points:
            pl.add_mesh(r.iterates, color=ITERATE, point_size=10, line_width=2,
                        render_points_as_spheres=True, style="points" if not
                        r.iterates.n_lines else None, name="inspect:iterates", **add)
        if r.hit is not None:
            pl.add_mesh(pv.PolyData(r.hit[None]), color=RAY, point_size=13,
                        render_points_as_spheres=True, name="inspect:hit", **add)
        self.caption(VIEW, r.summary, "inspect:text", position=(0.01, 0.015), size=6.5,
                     backdrop=True)
        self._pixel_marker(i, j, width, height)

    def pick_box(self, x, y) -> bool:
        """Pick the enclosure under display position (x, y) of view (a): the model shows
        that part's construction; True if there was one."""
        actor = getattr(self, "box_actor", None)
        if actor is None or not actor.visibility:
            return False
        self._picker.InitializePickList()
        self._picker.AddPickList(actor)
        self._picker.Pick(x, y, 0, self.view)
        cell = self._picker.GetCellId()
        if cell < 0:
            return False
        data = pv.wrap(self._picker.GetDataSet()).cell_data
        self.app.pick_part(int(data["node_id"][cell]), int(data["surface"][cell]))
        return True


class Panels(SceneView):
    """Actors and datasets of the desktop window's four subplots."""

    def __init__(self, app):
        super().__init__(app)
        self.image_shown = None      # (width, height) of the image in the panels

    def build(self) -> None:
        pl = self.pl
        self.renderer(VIEW)
        pl.set_background(VIEW_BOTTOM, top=VIEW_TOP, all_renderers=False)
        for where in (BEAUTY, HEAT):
            ren = self.renderer(where)
            pl.set_background(PANEL_BG, all_renderers=False)
            ren.SetInteractive(False)
        ren = self.renderer(STRIP)
        pl.set_background(STRIP_BG, all_renderers=False)
        ren.SetInteractive(False)
        self.show_error("")

    # -- image panels ------------------------------------------------------------------------

    def show_image(self, image, preview: bool = False) -> None:
        """The traced image in (b), with a colour bar where its colouring maps a number; the
        heatmap with its colour bar in (c)."""
        height, width = image.surface_index.shape
        quad = image_quad(width, height)
        add = {"lighting": False, "reset_camera": False, "pickable": False, "render": False}
        self.renderer(BEAUTY)
        self.pl.add_mesh(quad, texture=image_texture(srgb_encode(image.rgb)), name="beauty",
                         **add)
        self.remove_bars(*SHORT_TITLES.values())
        bar = self.app.colour_bar(image)
        if bar is None:
            self.pl.remove_actor("beauty:scale", render=False)
        else:
            from matplotlib.colors import LinearSegmentedColormap

            cmap = LinearSegmentedColormap.from_list("paratrace", bar["table"], N=256)
            keeper = self._scale_keeper("beauty:scale", bar["range"], cmap, add)
            self.colour_bar(SHORT_TITLES[bar["mode"]], keeper.mapper, PANEL_BAR,
                            fmt=bar["fmt"])
        heat = self.app.heatmap(image)
        title, top, colours = heat["title"], heat["top"], heat["colours"]
        self.renderer(HEAT)
        self.remove_bars("iterations", "nodes")
        self.pl.add_mesh(quad, texture=image_texture(colours), name="heat", **add)
        keeper = self._scale_keeper("heat:scale", (0.0, top), HEATMAP_CMAP, add)
        self.colour_bar(title, keeper.mapper, PANEL_BAR, fmt="%.0f")
        aspect = width / height
        for where in (BEAUTY, HEAT):
            # the same framing in both panels; room for the colour bar and the captions
            ren = self.renderer(where)
            fit_image_camera(ren, aspect * HEAT_ROOM, margin=IMAGE_MARGIN)
            centre = 0.5 * aspect * HEAT_ROOM
            ren.camera.focal_point = (centre, 0.53, 0.0)
            ren.camera.position = (centre, 0.53, 10.0)
        st = image.stats
        what = "preview" if preview else "ray traced"
        colour = f", {bar['label']}" if bar is not None else ""
        self.caption(BEAUTY, f"{what} {width}x{height}, {st['trace_seconds'] * 1e3:.0f} ms"
                     f"{colour}", "caption:beauty")
        self.caption(HEAT, heat["caption"], "caption:heat")
        if not preview:
            self.image_shown = (width, height)

    def _scale_keeper(self, name, clim, cmap, add):
        """An invisible actor whose lookup table a colour bar reads (the image panels show
        textures, which have none)."""
        scale = pv.PolyData(np.zeros((2, 3)))
        scale.point_data["value"] = [float(clim[0]), float(clim[1])]
        keeper = self.pl.add_mesh(scale, scalars="value", cmap=cmap, clim=clim,
                                  show_scalar_bar=False, name=name, **add)
        keeper.visibility = False
        return keeper

    def image_pixels(self, aspect: float) -> tuple[int, int]:
        """Width and height in screen pixels of an image of ``aspect`` as panel (b) shows
        it (:func:`app.gui_views.image_pixels` of the panel's size and framing)."""
        x0, y0, x1, y1 = self.pl.renderers[self.pl.renderers.loc_to_index(BEAUTY)] \
            .GetViewport()
        w, h = self.pl.window_size
        return image_pixels((x1 - x0) * w, (y1 - y0) * h, aspect, HEAT_ROOM, IMAGE_MARGIN)

    def clear_pixel_marker(self) -> None:
        for where in (BEAUTY, HEAT):
            self.renderer(where)
            self.pl.remove_actor("marker", render=False)

    def _pixel_marker(self, i, j, width, height) -> None:
        aspect = width / height
        px, py = aspect / width, 1.0 / height
        pad = max(px, py) * 1.5
        x0, x1 = i * px - pad, (i + 1) * px + pad
        y0, y1 = 1.0 - (j + 1) * py - pad, 1.0 - j * py + pad
        ring = pv.MultipleLines(np.array([[x0, y0, 0.01], [x1, y0, 0.01], [x1, y1, 0.01],
                                          [x0, y1, 0.01], [x0, y0, 0.01]]))
        for where in (BEAUTY, HEAT):
            self.renderer(where)
            self.pl.add_mesh(ring, color=RAY, line_width=3, name="marker", lighting=False,
                             reset_camera=False, pickable=False, render=False)

    # -- picking ---------------------------------------------------------------------------

    def _where(self, x, y):
        w, h = self.pl.window_size
        for where in (VIEW, BEAUTY, HEAT):
            x0, y0, x1, y1 = self.pl.renderers[self.pl.renderers.loc_to_index(where)].GetViewport()
            if x0 * w <= x < x1 * w and y0 * h <= y < y1 * h:
                return where
        return None

    def pick_at(self, x, y) -> bool:
        """Pick what lies under display position (x, y); True if something was picked."""
        where = self._where(x, y)
        if where == VIEW:
            return self.pick_box(x, y)
        if where in (BEAUTY, HEAT) and self.image_shown is not None:
            ren = self.pl.renderers[self.pl.renderers.loc_to_index(where)]
            ren.SetDisplayPoint(x, y, 0)
            ren.DisplayToWorld()
            wx, wy, _, ww = ren.GetWorldPoint()
            wx, wy = wx / ww, wy / ww
            width, height = self.image_shown
            aspect = width / height
            i = int(math.floor(wx / aspect * width))
            j = int(math.floor((1.0 - wy) * height))
            if 0 <= i < width and 0 <= j < height:
                self.app.pick_pixel(i, j)
                return True
        return False

    # -- status ------------------------------------------------------------------------------

    def show_status(self, text: str) -> None:
        self.caption(STRIP, text, "status", position=(0.008, 0.04), size=8.0)

    def show_error(self, text: str) -> None:
        self.caption(STRIP, text, "error", position=(0.008, 0.19), size=9.0, color=ERROR_RED)
