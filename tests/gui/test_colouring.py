"""The traced panel's colouring modes (core/coloring.py), picked with the window's colour
slider as a user does: one screenshot per mode (constant is every other screenshot), and
the state the picture should show — the model's choice on every surface, and a colour bar
exactly where the mode maps a number."""

from __future__ import annotations

import numpy as np
import pytest
from paratrace.app.gui_panels import SHORT_TITLES
from paratrace.app.model import COLOR_BY_CHOICES, color_by_title
from paratrace.core.coloring import LABELS, MAPPED

from tests.gui.drive import slide

MODES = [m for m in COLOR_BY_CHOICES if m != "constant"]
#: The colouring screenshots are smaller than the others (seven of them; PNGs stay small).
SMALL_WINDOW = (600, 240)


def test_the_picker_offers_every_colouring_of_the_core():
    from paratrace.core.scene import COLOR_MODES

    assert tuple(COLOR_BY_CHOICES) == tuple(COLOR_MODES)


@pytest.mark.parametrize("mode", MODES)
def test_traced_colour(make_app, snap, verify_image_cache, mode):
    verify_image_cache.test_name = f"test_traced_colour_{mode}"   # traced_colour_uv.png, ...
    app = make_app("torus", level=5, window_size=SMALL_WINDOW)
    constant = app.image.rgb.copy()
    slide(app, "color_by", COLOR_BY_CHOICES.index(mode))
    assert app.color_by == mode
    assert [p.color_by for p in app.scene.surfaces] == [mode]
    assert app.controls.titles["color_by"] == f"colour: {color_by_title(mode)}"
    assert not np.allclose(app.image.rgb, constant)          # traced again, coloured anew
    bar = app.colour_bar(app.image)
    if mode in MAPPED:
        assert bar["label"] == LABELS[mode]
        assert SHORT_TITLES[mode] in app.plotter.scalar_bars
        assert app.panels.captions["caption:beauty"][1].endswith(bar["label"])
        lo, hi = bar["range"]
        if mode.endswith("curvature"):
            assert lo == -hi and hi > 0                    # 0 in the middle of the map
        else:
            assert lo == 0.0 and hi > 0
    else:
        assert bar is None
        assert not set(SHORT_TITLES.values()) & set(app.plotter.scalar_bars.keys())
    snap(app)


def test_back_to_the_scenes_own_colouring(make_app):
    app = make_app("torus", level=5, color_by="normal")
    assert app.scene.surfaces[0].color_by == "normal"
    assert app.controls.titles["color_by"] == "colour: normal"
    app.set_color_by(None)                             # each surface its own again
    assert app.color_by is None and app.scene.surfaces[0].color_by == "constant"
    app.set_color_by("curvature")
    assert "colour the surfaces by one of" in app.error and app.color_by is None


def test_the_choice_survives_a_surface_switch(make_app):
    app = make_app("torus", level=5, color_by="area")
    app.set_surface("sphere")
    assert app.scene.surfaces[0].color_by == "area"
    assert app.colour_bar(app.image)["label"] == LABELS["area"]
