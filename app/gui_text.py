"""Text that fits its place in the window: measuring, eliding, and the display box of every
text the window shows.

VTK draws a line of text at a font size in points (at its 72 dpi one point is one pixel);
how wide the line comes out depends on the font's glyphs, so :func:`text_width` asks VTK's
own text renderer (``vtkTextRenderer.GetBoundingBox``), and :func:`elide` shortens a line
with "…" until it fits its place. Sizes follow the window (:func:`text_scale`): the design
is 1500 × 600 pixels, and text shrinks with the narrower of the two ratios, so that a tall
window does not widen its labels into their neighbours.

:func:`text_boxes` lists the display box of every text of a window — captions, the status
and error lines, check box labels, slider titles and value labels, colour bars — which the
layout test (tests/gui/test_layout.py) checks for overlaps.

Examples
--------
>>> from vtkmodules.vtkRenderingCore import vtkTextProperty
>>> prop = vtkTextProperty(); prop.SetFontSize(12)
>>> text = "a surface with a long name, sixty characters long, or longer"
>>> short = elide(text, 120, prop)
>>> short.endswith(ELLIPSIS), text_width(short, prop) <= 120 < text_width(text, prop)
(True, True)
"""

from __future__ import annotations

import numpy as np
from vtkmodules.vtkRenderingCore import (
    vtkActor2D,
    vtkPropCollection,
    vtkTextActor,
    vtkTextMapper,
    vtkTextRenderer,
)

#: The window size the fonts are designed for (app.gui.WINDOW_SIZE).
DESIGN_SIZE = (1500, 600)
#: What an elided line ends with.
ELLIPSIS = "…"

_renderer = None


def text_scale(window_size) -> float:
    """Text size relative to the design: the narrower of width / 1500 and height / 600."""
    w, h = window_size
    return max(0.3, min(w / DESIGN_SIZE[0], h / DESIGN_SIZE[1]))


def _text_renderer():
    global _renderer
    if _renderer is None:
        _renderer = vtkTextRenderer()
    return _renderer


def text_box(text: str, prop, dpi: int = 72) -> tuple[int, int, int, int]:
    """``(x0, x1, y0, y1)`` in pixels of ``text`` drawn with text property ``prop``,
    relative to its anchor (justification included)."""
    bbox = [0, 0, 0, 0]
    if text:
        _text_renderer().GetBoundingBox(prop, text, bbox, dpi)
    return tuple(bbox)


def text_width(text: str, prop, dpi: int = 72) -> int:
    """Width in pixels of the longest line of ``text`` drawn with ``prop``."""
    x0, x1, _, _ = text_box(text, prop, dpi)
    return x1 - x0


def elide(text: str, width: float, prop, dpi: int = 72, tail: str = "") -> str:
    """``text + tail`` if it fits ``width`` pixels; else the longest start of ``text``
    followed by "…" and ``tail`` that fits (``tail`` is kept whole where it fits alone:
    a caption keeps its numbers and loses the end of the surface's name)."""
    if text_width(text + tail, prop, dpi) <= width:
        return text + tail
    if tail and text_width(ELLIPSIS + tail, prop, dpi) > width:
        return elide(text + tail, width, prop, dpi)
    lo, hi = 0, len(text)          # the longest start that fits: lo fits, hi does not
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if text_width(text[:mid].rstrip() + ELLIPSIS + tail, prop, dpi) <= width:
            lo = mid
        else:
            hi = mid
    return text[:lo].rstrip() + ELLIPSIS + tail


def elide_lines(text: str, width: float, prop, dpi: int = 72) -> str:
    """Every line of ``text`` elided to ``width`` pixels."""
    return "\n".join(elide(line, width, prop, dpi) for line in text.split("\n"))


# -- every text of a window -----------------------------------------------------------------

def _props(renderer):
    props = renderer.GetViewProps()
    props.InitTraversal()
    for _ in range(props.GetNumberOfItems()):
        yield props.GetNextProp()


def _mapped_texts(prop):
    """The text actors inside a widget's representation (a slider's title and value)."""
    inner = vtkPropCollection()
    prop.GetActors2D(inner)
    inner.InitTraversal()
    for _ in range(inner.GetNumberOfItems()):
        actor = inner.GetNextProp()
        if isinstance(actor, vtkActor2D) and isinstance(actor.GetMapper(), vtkTextMapper):
            yield actor


def _scalar_bar_box(plotter, renderer, bar):
    """The drawn extent of a colour bar (title, bar and labels): the pixels that change when
    only it is drawn in its renderer (VTK does not tell where it put its texts)."""
    shown = [p for p in _props(renderer) if p.GetVisibility()]
    try:
        for p in shown:
            p.SetVisibility(p is bar)
        plotter.render()
        with_bar = plotter.screenshot(None, return_img=True).astype(int)
        bar.SetVisibility(False)
        plotter.render()
        without = plotter.screenshot(None, return_img=True).astype(int)
    finally:
        for p in shown:
            p.SetVisibility(True)
        plotter.render()
    changed = np.any(with_bar != without, axis=2)
    rows, cols = np.nonzero(changed)
    if rows.size == 0:
        return None
    height = changed.shape[0]
    # the screenshot's row 0 is the top; display y counts from the bottom
    return (float(cols.min()), float(cols.max() + 1), float(height - rows.max() - 1),
            float(height - rows.min()))


def text_boxes(plotter) -> list[tuple[str, tuple[float, float, float, float]]]:
    """``(text, (x0, x1, y0, y1))`` in display pixels (origin lower left) of every visible,
    non-empty text of ``plotter``'s window after a render: text actors (captions, status and
    error lines, check box labels), the titles and value labels of sliders, and colour bars
    (their whole drawn extent, named ``colour bar: TITLE``)."""
    plotter.render()
    dpi = plotter.render_window.GetDPI()
    out = []
    bars = []
    for renderer in plotter.renderers:
        for prop in _props(renderer):
            if not prop.GetVisibility():
                continue
            if isinstance(prop, vtkTextActor):
                text = prop.GetInput() or ""
                if not text.strip():
                    continue
                bbox = [0.0] * 4
                prop.GetBoundingBox(renderer, bbox)
                x, y = prop.GetPositionCoordinate().GetComputedDisplayValue(renderer)[:2]
                out.append((text, (x + bbox[0], x + bbox[1], y + bbox[2], y + bbox[3])))
            elif prop.IsA("vtkScalarBarActor"):
                bars.append((renderer, prop))
            elif prop.IsA("vtkWidgetRepresentation"):
                for actor in _mapped_texts(prop):
                    mapper = actor.GetMapper()
                    text = mapper.GetInput() or ""
                    if not actor.GetVisibility() or not text.strip():
                        continue
                    x0, x1, y0, y1 = text_box(text, mapper.GetTextProperty(), dpi)
                    x, y = actor.GetPositionCoordinate().GetComputedDisplayValue(renderer)[:2]
                    out.append((text, (x + x0, x + x1, y + y0, y + y1)))
    for renderer, bar in bars:
        box = _scalar_bar_box(plotter, renderer, bar)
        if box is not None:
            out.append((f"colour bar: {bar.GetTitle()}", box))
    return out


def overlaps(boxes, slack: float = 0.0) -> list[tuple[str, str]]:
    """The pairs of :func:`text_boxes` entries whose boxes overlap by more than ``slack``
    pixels in both directions."""
    found = []
    for k, (a, (ax0, ax1, ay0, ay1)) in enumerate(boxes):
        for b, (bx0, bx1, by0, by1) in boxes[k + 1:]:
            if min(ax1, bx1) - max(ax0, bx0) > slack and min(ay1, by1) - max(ay0, by0) > slack:
                found.append((a, b))
    return found
