"""The web face (app/web.py) without a browser: its fields, parameters, downloads and the
``paratrace web`` command line's errors. The page itself is driven in
tests/test_web_browser.py."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import numpy as np
import pytest
from paratrace.app import web
from paratrace.core.scene import surface_from_dict


@pytest.fixture(scope="module")
def app():
    app, _layout = web.build("torus", size=(40, 30))
    app.state.ready()                # as when the server runs: changes flush to listeners
    yield app
    app.close()


def _reset(app):
    app.set_color_by(None)
    app.set_surface("torus")
    assert app.error == "" and app.state.field_z == "r*sin(v)"


def test_page_state_mirrors_the_model(app):
    _reset(app)
    s = app.state
    assert s.level == app.level and s.box_count == app.boxes.grid(app.level).n_cells
    assert s.render_src.startswith("data:image/png;base64,")
    assert s.render_caption.startswith("ray traced 40x30") and s.status == app.status
    assert [p["label"] for p in s.params] == ["R", "r"]
    app.set_level(4)
    assert s.level == 4 and s.box_count == app.boxes.count(4)
    s.level = 6                      # the page's slider: the change listener drives the model
    s.flush()
    assert app.level == 6 and s.box_count == app.boxes.count(6)


def test_a_bad_formula_keeps_the_surface_and_says_why_beside_its_field(app):
    _reset(app)
    before, serial = app.scene.surfaces[0].surface, app.state.image_serial
    app.state.field_z = "r*sinn(v)"
    assert not app.apply_fields()
    assert "did you mean 'sin'" in app.state.field_errors["z"] == app.error
    assert app.state.field_errors["x"] == ""
    assert app.scene.surfaces[0].surface is before and app.state.image_serial == serial
    app.state.field_z = "0.5*r*sin(v)"
    assert app.apply_fields()
    assert app.error == "" and app.state.field_errors["z"] == ""
    assert app.scene.surfaces[0].surface.z == "0.5*r*sin(v)"
    assert app.state.image_serial == serial + 1          # traced again (preview, then full)


def test_domains_and_defs_from_their_fields(app):
    _reset(app)
    s = app.state
    s.field_u_lo, s.field_u_hi = "0", "pi"
    s.field_defs = "w = R + r*cos(v)"
    s.field_x, s.field_y = "w*cos(u)", "w*sin(u)"
    assert app.apply_fields(), app.error
    surface = app.scene.surfaces[0].surface
    assert surface.u[0] == 0.0 and surface.u[1] >= np.pi and surface.defs == {
        "w": "R + r*cos(v)"}
    s.field_defs = "w R + r"
    assert not app.apply_fields() and "defs line 1: expected 'name = formula'" in app.error
    s.field_defs = "w = R + r*cos(v)"
    s.field_v_lo = "1"
    s.field_v_hi = "1"
    assert not app.apply_fields() and "empty interval" in app.state.field_errors["v_hi"]
    assert app.scene.surfaces[0].surface is surface


def test_parameter_rows_take_numbers_and_formulas_and_refuse_outside_values(app):
    _reset(app)
    app._on_param("0:r", "pi/8")
    assert np.isclose(app.scene.surfaces[0].params["r"], np.pi / 8) and app.error == ""
    assert app.state.params[1]["text"] == f"{np.pi / 8:.6g}"
    app._on_param("0:r", 9.0)
    assert "outside" in app.error
    assert np.isclose(app.state.params[1]["value"], np.pi / 8)   # the row shows the old value


def test_downloads_are_the_render_and_the_surface_file(app, tmp_path):
    from paratrace.app.images import read_exr

    _reset(app)
    app._on_param("0:r", 0.3)
    png = app.download_bytes("png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    exr = tmp_path / "render.exr"
    exr.write_bytes(app.download_bytes("exr"))
    channels = read_exr(exr)
    assert {"R", "G", "B", "Z", "stats.iterations"} <= set(channels)
    assert np.array_equal(channels["stats.iterations"], app.image.iterations)
    data = tomllib.loads(app.download_bytes("toml").decode())
    surface = surface_from_dict(data, source="download")
    assert (surface.x, surface.y, surface.z) == ("(R + r*cos(v))*cos(u)",
                                                 "(R + r*cos(v))*sin(u)", "r*sin(v)")
    assert surface.params["r"].value == 0.3 and data["camera"]["fov"] > 0
    with pytest.raises(ValueError, match="no download 'gif'"):
        app.download_bytes("gif")


def test_picking_a_pixel_of_the_shown_image(app):
    _reset(app)
    app.pick_at_image(20.0, 15.0, 400.0, 300.0)          # the image shown 10x: pixel (2, 1)
    assert app.selection == ("pixel", 2, 1)
    assert app.state.inspector.startswith("pixel (2, 1):")
    app.pick_at_image(200.0, 150.0, 400.0, 300.0)
    assert app.selection == ("pixel", 20, 15) and "hit t = " in app.state.inspector
    app.clear_selection()
    assert app.state.inspector == ""


def test_colour_picker_recolours_the_traced_image_with_its_colour_bar(app):
    from paratrace.app.model import COLOR_BY_CHOICES

    _reset(app)
    s = app.state
    assert [m["value"] for m in s.color_modes] == list(COLOR_BY_CHOICES)
    assert s.color_by == "constant" and s.color_bar_src == ""
    constant, serial = app.image.rgb.copy(), s.image_serial
    s.color_by = "mean_curvature"    # the page's picker: the change listener drives the model
    s.flush()
    assert app.color_by == "mean_curvature" and app.error == ""
    assert app.scene.surfaces[0].color_by == "mean_curvature"
    assert s.image_serial > serial and not np.allclose(app.image.rgb, constant)
    assert s.color_bar_src.startswith("data:image/png;base64,")
    assert s.color_bar_label == "mean curvature H"
    assert float(s.color_bar_low) == -float(s.color_bar_high) < 0     # 0 in the middle
    app.set_color_by("uv")           # a mode that maps no number: no colour bar
    assert s.color_by == "uv" and s.color_bar_src == "" and s.color_bar_label == ""
    app.set_color_by("curvature")
    assert "colour the surfaces by one of" in app.error and app.color_by == "uv"
    app.set_surface("sphere")        # the choice stays with the next surface
    assert app.scene.surfaces[0].color_by == "uv" and s.color_by == "uv"


def test_the_page_starts_with_the_view_options_and_titles_files_by_name(tmp_path):
    from paratrace.core.scene import SAMPLE_DIR

    path = tmp_path / "my_torus_file.toml"
    path.write_text((SAMPLE_DIR / "torus.toml").read_text().replace(
        'name = "Torus"', 'name = "Ring"'))
    app, _ = web.build(str(path), size=(20, 15), colour_by="tightness", cover=True,
                       heat_quantity="nodes", color_by="area")
    try:
        s = app.state
        assert (s.tightness, s.cover, s.heat_nodes, s.color_by) == (True, True, True, "area")
        assert s.color_bar_label == "area element |s_u x s_v|"
        assert {"title": "Ring", "value": str(path)} in s.surfaces
        assert {"title": "sphere", "value": "sphere"} in s.surfaces
        assert s.heat_caption.startswith("tree nodes: ") and "of 300 pixels hit" in \
            s.heat_caption
    finally:
        app.close()


def test_web_command_line_errors_are_one_line_and_serve_nothing():
    cmd = [sys.executable, "-m", "paratrace.app.cli", "web"]
    bad = subprocess.run(cmd + ["spher", "--port", "8799"], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2 and "did you mean 'sphere'" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    port = subprocess.run(cmd + ["sphere", "--port", "0"], capture_output=True, text=True,
                          timeout=300)
    assert port.returncode == 2 and "--port" in port.stderr and "1-65535" in port.stderr
