"""Legible views: no two texts of the window overlap, and every text lies inside the window,
at 1200 x 500 and at 1920 x 1080, for a surface file with a 60-character name in a deep
folder — captions, slider titles and values, check box labels, the status line and the
colour bars (their whole drawn extent), measured by VTK (app/gui_text.py)."""

from __future__ import annotations

import pytest
from paratrace.app.gui_text import overlaps, text_boxes

#: A name of 60 characters, in a file whose path is longer still.
NAME = "A torus whose name is sixty characters long, to test elision"
SIZES = [(1200, 500), (1920, 1080)]
#: Two states between them showing every kind of text: the level legend, the iterations
#: heatmap; then the tightness legend, a curvature colour bar, the nodes heatmap, the cover.
STATES = {
    "defaults": {},
    "bars": {"colour_by": "tightness", "color_by": "mean_curvature", "heat_quantity": "nodes",
             "cover": True},
}


@pytest.fixture(scope="module")
def long_named_surface(tmp_path_factory):
    from paratrace.core.scene import SAMPLE_DIR

    assert len(NAME) == 60
    folder = tmp_path_factory.mktemp("a_folder_with_a_rather_long_name") / "and_another_one"
    folder.mkdir()
    text = (SAMPLE_DIR / "torus.toml").read_text().replace('name = "Torus"',
                                                            f'name = "{NAME}"')
    path = folder / "torus_in_a_file_whose_name_is_long_as_well.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("state", list(STATES))
@pytest.mark.parametrize("window", SIZES, ids=[f"{w}x{h}" for w, h in SIZES])
def test_no_two_texts_overlap(make_app, long_named_surface, window, state):
    app = make_app(long_named_surface, window_size=window, size=None, level=9,
                   **STATES[state])
    boxes = text_boxes(app.plotter)
    texts = [t for t, _ in boxes]
    # what must be there: the panels' captions (the surface by its name, not its file),
    # the sliders' titles, the legends
    assert any(t.startswith(NAME[:20]) and "level 9" in t for t in texts), texts
    assert any(t.startswith("surface: A torus") for t in texts), texts
    assert not any("a_folder_with" in t or ".toml" in t for t in texts), texts
    legend = "box / enclosure volume" if state == "bars" else "tree level"
    assert legend in texts and "colour bar: " in texts     # the legend: its title, its bar
    if state == "bars":
        assert "colour bar: H" in texts and "colour bar: nodes" in texts
    assert overlaps(boxes) == []
    width, height = window
    outside = [t for t, (x0, x1, y0, y1) in boxes
               if x0 < 0 or y0 < 0 or x1 > width or y1 > height]
    assert outside == []


def test_a_caption_keeps_its_numbers_and_loses_the_end_of_the_name(make_app,
                                                                    long_named_surface):
    app = make_app(long_named_surface, window_size=(1200, 500), size=None, level=9)
    caption = app.plotter.renderers[0].actors["caption:view"]
    text = caption.GetInput()
    assert text.endswith(": 512 parallelepipeds, level 9")
    assert "…" in text and text.startswith("A torus whose name")
