"""``paratrace gui``'s view switches: each one, with ``--screenshot``, draws the window that
the matching control draws — the same picture as that control's cached screenshot
(tests/gui/image_cache, made by ticking the box in test_views.py and test_colouring.py) —
and bad values are one line and exit status 2."""

from __future__ import annotations

from pathlib import Path

import pytest
import pyvista as pv
from paratrace.app import model
from paratrace.app.cli import build_parser, main

from tests.gui.conftest import RENDER, WINDOW
from tests.gui.test_colouring import SMALL_WINDOW

CACHE = Path(__file__).parent / "image_cache"
#: As the snaps' own limit (tests/gui/conftest.py); the captions' timings differ a little.
ERROR = 500

#: (the switches, the scene and level, the cached image of the same view made by a control;
#: the window's size is that of the cached image)
SWITCHES = [
    (["--axis-boxes"], ["torus", "--level", "8"], "axis_boxes_instead_of_parallelepipeds"),
    (["--colour", "tightness"], ["torus", "--level", "8"], "colour_by_tightness"),
    (["--parallelograms", "--no-enclosures"], ["goblet", "--level", "9"],
     "parallelograms_of_the_leaves"),
    (["--cover"], ["goblet", "--level", "13"], "leaves_above_cover_the_surface"),
    (["--heatmap", "nodes"], ["sphere"], "nodes_heatmap"),
    (["--color-by", "uv"], ["torus", "--level", "5"], "traced_colour_uv"),
    (["--color-by", "gaussian_curvature"], ["torus", "--level", "5"],
     "traced_colour_gaussian_curvature"),
]


@pytest.mark.parametrize(("switches", "scene", "cached"), SWITCHES,
                         ids=[s[2] for s in SWITCHES])
def test_a_switch_draws_what_its_control_draws(tmp_path, capsys, switches, scene, cached):
    out = tmp_path / "window.png"
    window = SMALL_WINDOW if cached.startswith("traced_colour") else WINDOW
    argv = ["gui", *scene, *switches, "--window", f"{window[0]}x{window[1]}",
            "--size", f"{RENDER[0]}x{RENDER[1]}", "--screenshot", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    shot = pv.read(str(out))
    assert shot.dimensions[:2] == window
    error = pv.compare_images(str(CACHE / f"{cached}.png"), str(out))
    assert error < ERROR, f"{cached}: image error {error:.0f}"


def test_window_switch_sizes_the_window_and_the_traced_panel_follows(tmp_path):
    from paratrace.app.gui import build_app

    out = tmp_path / "window.png"
    assert main(["gui", "sphere", "--window", "1200x500", "--screenshot", str(out)]) == 0
    assert pv.read(str(out)).dimensions[:2] == (1200, 500)
    # without --size, the full pass has one ray per pixel of panel (b) as it is shown
    app = build_app("sphere", window_size=(1200, 500))
    try:
        height, width = app.image.rgb.shape[:2]
        assert (width, height) == app.panels.image_pixels(app.view_aspect()) == (277, 260)
    finally:
        app.close()


def test_the_switches_choices_are_the_models():
    parser = build_parser()
    gui = parser._subparsers._group_actions[0].choices["gui"]
    actions = {a.dest: a for a in gui._actions}
    assert tuple(actions["colour"].choices) == model.ENCLOSURE_COLOURS
    assert tuple(actions["heatmap"].choices) == model.HEAT_QUANTITIES
    assert tuple(actions["color_by"].choices) == model.COLOR_BY_CHOICES


@pytest.mark.parametrize(("argv", "message"), [
    (["--colour", "red"], "argument --colour: invalid choice: 'red'"),
    (["--heatmap", "time"], "argument --heatmap: invalid choice: 'time'"),
    (["--color-by", "curvature"], "argument --color-by: invalid choice: 'curvature'"),
    (["--window", "10x10"], "expected a window of at least 320x200, got '10x10'"),
    (["--window", "wide"], "expected WxH such as 640x480, got 'wide'"),
])
def test_bad_view_values_give_one_line_and_status_2(capsys, tmp_path, argv, message):
    rc = main(["gui", "sphere", *argv, "--screenshot", str(tmp_path / "a.png")])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err and err.count("\n") == 1, err
    assert not (tmp_path / "a.png").exists()
