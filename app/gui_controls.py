"""The GUI's controls: sliders and check boxes laid out in the control strip below the views.

Thin helpers over pyvista's widgets (ECOSYSTEM.md (a), "Widgets") that fix their traps:

- a slider fires its callback once at creation; :class:`Controls` swallows that call;
- a slider's value is a float: integer and choice sliders snap to whole numbers and say the
  choice in their title;
- a logarithmic slider (the subdivision tolerance) shows the real value in its title;
- positions are fractions of the strip, so the layout scales with the window;
- a title longer than its slider (a file's path, a long name) is cut short with "…"
  (:func:`app.gui_text.elide`), so that it never runs into its neighbours' titles.

Every widget is kept under a name in :attr:`Controls.widgets`; tests drive them as a user
does, through VTK events (``rep.SetValue(x); widget.InvokeEvent("EndInteractionEvent")``,
``rep.SetState(s); widget.InvokeEvent("StateChangedEvent")``).
"""

from __future__ import annotations

import math

from vtkmodules.vtkRenderingCore import vtkTextProperty

from ..core.config import Enclosure
from .gui_text import elide, text_scale

#: Font size of the sliders' titles and values at the design size (app.gui_text): VTK sizes
#: them as a share of the strip's height (``SetTitleHeight``), so every slider's text has
#: this size and a longer slider has room for a longer title.
TITLE_FONT = 16.0

#: Colours of the controls (on the light strip).
INK = (0.15, 0.15, 0.2)
TUBE = (0.72, 0.74, 0.78)
KNOB = (0.22, 0.42, 0.72)
CHECK_ON = (0.22, 0.42, 0.72)
CHECK_OFF = (0.8, 0.81, 0.84)


class Controls:
    """The widgets of one control strip (a pyvista subplot), by name.

    Parameters
    ----------
    plotter : pyvista.Plotter
    subplot : (row, col) of the strip
    on_error : callable(Exception) -> None, told of any exception a callback raised
    """

    def __init__(self, plotter, subplot, on_error):
        self.plotter = plotter
        self.subplot = subplot
        self.on_error = on_error
        self.widgets: dict[str, object] = {}
        self.labels: dict[str, object] = {}
        self._boxes: dict[str, tuple[float, float]] = {}
        self._last: dict[str, int] = {}  # the whole number an integer slider last reported
        self.titles: dict[str, str] = {}   # each slider's whole title (before eliding)
        self._options: dict[str, list] = {}  # the choices of a choice slider
        self._muted = False

    # -- helpers ----------------------------------------------------------------------

    def _scale(self) -> float:
        """Text size relative to the design size (:func:`app.gui_text.text_scale`)."""
        return text_scale(self.plotter.window_size)

    def title(self, name, text) -> None:
        """Set slider ``name``'s title, cut short with "…" where it is wider than the
        slider."""
        self.titles[name] = text
        rep = self.widgets[name].GetRepresentation()
        rep.SetTitleText(self._fit(rep, text))

    def _length(self, rep) -> float:
        """Length in pixels of slider ``rep``."""
        win_w, win_h = self.plotter.window_size
        vp = self.plotter.renderers[self.plotter.renderers.loc_to_index(self.subplot)] \
            .GetViewport()
        p1, p2 = rep.GetPoint1Coordinate().GetValue(), rep.GetPoint2Coordinate().GetValue()
        return max(1.0, math.hypot((p2[0] - p1[0]) * (vp[2] - vp[0]) * win_w,
                                   (p2[1] - p1[1]) * (vp[3] - vp[1]) * win_h))

    def _strip_height(self) -> float:
        vp = self.plotter.renderers[self.plotter.renderers.loc_to_index(self.subplot)] \
            .GetViewport()
        return max(1.0, (vp[3] - vp[1]) * self.plotter.window_size[1])

    def _text_height(self, rep) -> None:
        """Title and value of slider ``rep`` at TITLE_FONT (scaled to the window)."""
        share = TITLE_FONT * self._scale() / self._strip_height()
        rep.SetTitleHeight(share)
        rep.SetLabelHeight(share)

    def _fit(self, rep, text) -> str:
        """``text`` elided to the length of slider ``rep`` at the font size VTK will draw
        its title in."""
        prop = vtkTextProperty()
        prop.ShallowCopy(rep.GetTitleProperty())
        prop.SetFontSize(max(1, int(math.ceil(rep.GetTitleHeight() * self._strip_height()))))
        return elide(text, self._length(rep), prop)

    def _guard(self, callback):
        """Ignore calls while muted (creation, programmatic updates); report exceptions."""
        def call(*args):
            if self._muted:
                return
            try:
                callback(*args)
            except Exception as err:  # noqa: BLE001 - shown in the window, never a crash
                self.on_error(err)
        return call

    def _style(self, rep) -> None:
        self._text_height(rep)
        for prop in (rep.GetTitleProperty(), rep.GetLabelProperty()):
            prop.SetColor(*INK)
            prop.SetBold(False)
            prop.SetShadow(False)
        rep.GetTubeProperty().SetColor(*TUBE)
        rep.GetSliderProperty().SetColor(*KNOB)
        rep.GetSelectedProperty().SetColor(0.9, 0.45, 0.1)
        rep.GetCapProperty().SetColor(*TUBE)

    def _add(self, name, callback, rng, value, title, box, interaction_event="end",
             fmt=None):
        x0, x1, y = box
        self.plotter.subplot(*self.subplot)
        self._muted = True
        try:
            widget = self.plotter.add_slider_widget(
                self._guard(callback), rng, value=value, title=title, pointa=(x0, y),
                pointb=(x1, y), style="modern", interaction_event=interaction_event,
                fmt=fmt)
        finally:
            self._muted = False
        rep = widget.GetRepresentation()
        self._style(rep)
        rep.SetSliderLength(0.035)
        rep.SetSliderWidth(0.05)
        rep.SetTubeWidth(0.012)
        rep.SetEndCapLength(0.0)
        self.widgets[name] = widget
        if title:
            self.title(name, title)
        return widget

    # -- slider kinds -----------------------------------------------------------------

    def integer(self, name, callback, rng, value, title, box, live=False):
        """An integer slider: snaps to whole numbers; ``callback(int)`` on release (or
        while dragging with ``live``, only when the whole number changes)."""
        self._last[name] = int(value)

        def on_value(x, widget):
            n = int(round(x))
            widget.GetRepresentation().SetValue(n)
            if n != self._last.get(name):
                self._last[name] = n
                callback(n)

        w = self._add(name, lambda x, widget=None: None, rng, value, title, box,
                      "always" if live else "end", fmt="%.0f")
        self._rebind(w, on_value, "end")
        if live:
            self._rebind(w, on_value, "always")
        return w

    def logarithmic(self, name, callback, rng, value, title, box, digits=3):
        """A slider over ``log10`` of ``rng``, whose title shows the value; ``callback(x)``
        on release."""
        lo, hi = math.log10(rng[0]), math.log10(rng[1])

        def show(x):
            return f"{title} {10 ** x:.{digits}g}"

        def on_value(x, widget):
            self.title(name, show(x))
            callback(float(f"{10 ** x:.{digits}g}"))

        w = self._add(name, lambda x: None, (lo, hi), math.log10(value), show(math.log10(value)),
                      box)
        w.GetRepresentation().ShowSliderLabelOff()
        self._rebind(w, on_value, "end")
        return w

    def choice(self, name, callback, options, value, title, box, label=str):
        """A slider over a list of strings; the title names the choice (``label(choice)``);
        ``callback(str)`` on release."""
        options = list(options)
        self._options[name] = (options, label)

        def show(k):
            return f"{title}: {label(options[k])}"

        def on_value(x, widget):
            k = min(len(options) - 1, max(0, int(round(x))))
            widget.GetRepresentation().SetValue(k)
            self.title(name, show(k))
            callback(options[k])

        k = options.index(value)
        w = self._add(name, lambda x: None, (0, max(1, len(options) - 1)), k, show(k), box)
        w.GetRepresentation().ShowSliderLabelOff()
        self._rebind(w, on_value, "end")
        return w

    def real(self, name, callback, rng, value, title, box, fmt="%.3g"):
        """A plain slider; ``callback(float)`` on release."""
        w = self._add(name, lambda x: None, rng, value, title, box, fmt=fmt)
        self._rebind(w, lambda x, widget: callback(float(x)), "end")
        return w

    def _rebind(self, widget, on_value, event):
        """Observe the slider with ``on_value(value, widget)`` (pyvista's callback takes the
        value only)."""
        event_name = {"end": "EndInteractionEvent", "always": "InteractionEvent",
                      "start": "StartInteractionEvent"}[event]
        guarded = self._guard(on_value)
        widget.AddObserver(event_name,
                           lambda w, _e: guarded(w.GetRepresentation().GetValue(), w))

    def set_value(self, name, value, title=None, rng=None) -> None:
        """Move a slider without calling back (after a programmatic change)."""
        rep = self.widgets[name].GetRepresentation()
        if rng is not None:
            rep.SetMinimumValue(rng[0])
            rep.SetMaximumValue(rng[1])
        rep.SetValue(value)
        if name in self._last:
            self._last[name] = int(round(value))
        if title is not None:
            self.title(name, title)

    def set_choice(self, name, choice, title=None) -> None:
        """Move a choice slider to ``choice`` without calling back; its title says
        ``title: choice`` (the title's head kept)."""
        head = self.titles.get(name, "").split(":", 1)[0]
        options, label = self._options[name]
        self.set_value(name, options.index(choice),
                       title if title is not None else f"{head}: {label(choice)}")

    # -- check boxes ------------------------------------------------------------------

    def checkbox(self, name, callback, value, label, box):
        """A check box with its label to the right; ``callback(bool)`` on a click. ``box`` is
        the (x, y) of its centre-left in fractions of the strip."""
        pl = self.plotter
        pl.subplot(*self.subplot)
        bounds = self._button_bounds(box)
        size = int(round(bounds[1] - bounds[0]))
        widget = pl.add_checkbox_button_widget(
            self._guard(callback), value=value, position=(bounds[0], bounds[2]), size=size,
            border_size=max(2, int(size) // 6), color_on=CHECK_ON, color_off=CHECK_OFF,
            background_color=(1.0, 1.0, 1.0))
        vp = pl.renderer.GetViewport()
        win_w = pl.window_size[0]
        dx = 1.45 * size / max(1.0, (vp[2] - vp[0]) * win_w)
        text = pl.add_text(label, position=(box[0] + dx, box[1] - 0.08), viewport=True,
                           font_size=self._label_font(), color=INK,
                           name=f"label:{name}", render=False)
        self.widgets[name] = widget
        self.labels[name] = text
        self._boxes[name] = box
        return widget

    def _button_bounds(self, box):
        """Display bounds ``(x0, x1, y0, y1, 0, 0)`` of a check box at ``box``."""
        pl = self.plotter
        vp = pl.renderers[pl.renderers.loc_to_index(self.subplot)].GetViewport()
        win_w, win_h = pl.window_size
        size = max(8, int(round(17 * self._scale())))
        px = (vp[0] + box[0] * (vp[2] - vp[0])) * win_w
        py = (vp[1] + box[1] * (vp[3] - vp[1])) * win_h - size / 2
        return [px, px + size, py, py + size, 0.0, 0.0]

    def relayout(self) -> None:
        """Put the check boxes back in place after the window changed size (sliders and
        labels are placed in fractions and follow by themselves) and fit the titles and
        labels to the new size."""
        for name, box in self._boxes.items():
            self.widgets[name].GetRepresentation().PlaceWidget(self._button_bounds(box))
            label = self.labels.get(name)
            if label is not None:
                label.prop.font_size = self._label_font()
        for name, text in self.titles.items():
            if name in self.widgets:
                self._text_height(self.widgets[name].GetRepresentation())
                self.title(name, text)

    def _label_font(self) -> int:
        return max(4, int(round(9 * self._scale())))

    def set_state(self, name, state: bool) -> None:
        """Tick or untick a check box without calling back."""
        self.widgets[name].GetRepresentation().SetState(int(bool(state)))

    def remove(self, name) -> None:
        """Switch a widget off and forget it (for the parameter sliders of a surface)."""
        widget = self.widgets.pop(name, None)
        if widget is None:
            return
        widget.Off()
        owner = getattr(self.plotter, "widgets", self.plotter)  # pyvista >= 0.49: .widgets
        for group in (owner.slider_widgets, owner.button_widgets):
            if widget in group:
                group.remove(widget)
        self._boxes.pop(name, None)
        self.titles.pop(name, None)
        self._options.pop(name, None)
        label = self.labels.pop(name, None)
        if label is not None:
            self.plotter.subplot(*self.subplot)
            self.plotter.remove_actor(label, render=False)


# -- the app's controls ------------------------------------------------------------------

#: Slider places in the strip: the six fixed sliders (level, tolerance, max depth, Newton
#: iterations, surface, traced colour), then room for at least PARAM_SLOTS of the surface's
#: parameters; each slider's share of the width (the pickers' titles are the longest).
FIXED_SLIDERS = 6
FIXED_WEIGHTS = (1.0, 1.0, 1.0, 1.2, 1.7, 1.7)
PARAM_SLOTS = 2
PARAM_WEIGHT = 0.8


def slider_row(n, y: float = 0.75, left: float = 0.012, right: float = 0.988):
    """Slider places ``(x0, x1, y)`` side by side across the strip: ``n`` alike, or one per
    weight of the list ``n`` (its share of the width)."""
    weights = [1.0] * n if isinstance(n, int) else list(n)
    unit = (right - left) / sum(weights)
    places, x = [], left
    for w in weights:
        places.append((x + 0.012, x + w * unit - 0.012, y))
        x += w * unit
    return places


def checkbox_row(n: int, y: float = 0.38, left: float = 0.012, right: float = 0.9):
    """``n`` check box places ``(x, y)``."""
    step = (right - left) / n
    return [(left + k * step, y) for k in range(n)]


def surface_choices(app) -> list[str]:
    """What the surface slider offers (:meth:`app.model.Model.surface_choices`)."""
    return app.surface_choices()


def slots(app) -> list:
    """The strip's slider places (room for at least PARAM_SLOTS parameters)."""
    n = max(PARAM_SLOTS, sum(1 for _ in app.param_items()))
    return slider_row(list(FIXED_WEIGHTS) + [PARAM_WEIGHT] * n)


def param_sliders(app) -> None:
    """One slider per parameter of the scene's surfaces (``param:NAME``, or
    ``param:K:NAME`` in a scene of several surfaces); replaces the previous ones."""
    from .model import param_range

    c = app.controls
    for name in [n for n in c.widgets if n.startswith("param:")]:
        c.remove(name)
    multi = len(app.scene.surfaces) > 1
    for (k, name, p, value), box in zip(app.param_items(), app.slider_slots[FIXED_SLIDERS:],
                                        strict=False):
        lo, hi = param_range(p, value)
        title = f"{app.scene.surfaces[k].surface.name}: {name}" if multi else name
        c.real(f"param:{k}:{name}" if multi else f"param:{name}",
               lambda x, k=k, name=name: app.set_param(name, x, surface=k),
               (lo, hi), value, title, box)


def layout(app) -> None:
    """Every control of the strip, wired to the app's ``set_*`` methods."""
    from . import gui
    from .model import COLOR_BY_CHOICES, color_by_title

    c = app.controls
    app.slider_slots = slots(app)
    b = iter(app.slider_slots)
    tol = min(max(app.tree_options.tolerance, gui.TOLERANCE_RANGE[0]), gui.TOLERANCE_RANGE[1])
    c.integer("level", app.set_level, (0, max(1, app.boxes.depth)), app.level,
              "tree level", next(b), live=True)
    c.logarithmic("tolerance", app.set_tolerance, gui.TOLERANCE_RANGE, tol, "tolerance",
                  next(b))
    c.integer("max_depth", app.set_max_depth, gui.MAX_DEPTH_RANGE,
              min(app.tree_options.max_depth, gui.MAX_DEPTH_RANGE[1]), "max depth", next(b))
    c.integer("max_iterations", app.set_max_iterations, gui.ITERATIONS_RANGE,
              min(app.trace_options.max_iterations, gui.ITERATIONS_RANGE[1]),
              "Newton iterations", next(b))
    c.choice("surface", app.set_surface, surface_choices(app), app.scene_name, "surface",
             next(b), label=app.choice_title)
    c.choice("color_by", app.set_color_by, COLOR_BY_CHOICES, app.shown_color_by(),
             "colour", next(b), label=color_by_title)
    param_sliders(app)
    checks = iter(checkbox_row(7))
    # the paper's parallelepipeds, or ticked the axis boxes it argues against (Sect. 2)
    c.checkbox("enclosure", lambda on: app.set_enclosure(
        (Enclosure.BOX if on else Enclosure.PARALLELEPIPED).value),
        app.tree_options.enclosure == Enclosure.BOX, Enclosure.BOX.plural, next(checks))
    c.checkbox("reduce", app.set_reduce, app.tree_options.reduce, "reduction", next(checks))
    c.checkbox("tightness", lambda on: app.set_colour_by("tightness" if on else "level"),
               app.colour_by == "tightness", "colour: tightness", next(checks))
    c.checkbox("cover", app.set_cover, app.cover, "leaves above", next(checks))
    c.checkbox("boxes", app.set_show_boxes, app.show_boxes, "enclosures", next(checks))
    c.checkbox("parallelograms", app.set_show_parallelograms, app.show_parallelograms,
               "parallelograms", next(checks))
    c.checkbox("nodes", lambda on: app.set_heat_quantity("nodes" if on else "iterations"),
               app.heat_quantity == "nodes", "heatmap: nodes", next(checks))
