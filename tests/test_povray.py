"""POV-Ray's ``parametric`` object on the trade-off's axes (app/povray.py).

The tests that run ``povray`` skip where it is not installed — unless
``PARATRACE_REQUIRE_POVRAY`` is set (``.ci/run`` sets it when it installed povray), and then
they fail loudly.
"""

import csv
import math
import os
import shutil

import numpy as np
import pytest
from paratrace.app import povray
from paratrace.app.cli import main
from paratrace.core.expr import Graph
from paratrace.core.render import prepare
from paratrace.core.scene import load_scene

needs_povray = pytest.mark.skipif(
    shutil.which("povray") is None and not os.environ.get("PARATRACE_REQUIRE_POVRAY"),
    reason="povray is not installed (and PARATRACE_REQUIRE_POVRAY is unset)")


def test_formulas_are_translated_to_povray_syntax_with_parameter_values():
    g = Graph(("R", "r"))
    x = g.parse("(R + r*cos(v))*cos(u) + log(u)/exp(-v) + atan2(u, v)**3 - sqrt(abs(u))",
                field="x")
    text = povray.formula(g, x, [1.0, -0.4])
    assert "ln(u)" in text and "log(" not in text          # POV-Ray's log is base 10
    assert "pow(atan2(u, v), 3)" in text
    assert "(-0.4)" in text and "1.0" in text and "R" not in text
    assert "**" not in text and "cos(v)" in text and "sqrt(abs(u))" in text


def test_scene_text_holds_the_surfaces_formulas_and_the_camera():
    prep = prepare(load_scene("torus"))
    text = povray.scene_text(prep, 16, 12, 0.001)
    s, params = prep.scene.surfaces[0].surface, prep.trees[0].params
    x, y, z = (povray.formula(s.graph, s.outputs[i], params) for i in (0, 3, 6))
    # POV-Ray is y-up and left-handed: our (x, y, z) is its <x, z, y>
    assert f"function {{ {x} }}\n  function {{ {z} }}\n  function {{ {y} }}" in text
    assert "(1.0 + (0.4 * cos(v)))" in x                  # R and r by value
    assert f"location {povray.pov_vector(prep.camera.position)}" in text
    assert "accuracy 0.001" in text and "parametric {" in text


def test_the_depth_code_comes_back_to_a_tenth_of_a_billionth_of_its_range():
    rng = np.random.default_rng(1)
    d = rng.uniform(0, 1, 10_000)
    red = povray._RED_OFFSET + (1 - povray._RED_OFFSET) * d
    channels = [red] + [k * d - np.floor(k * d) for k in povray._SCALES[1:]]
    rgb = np.stack([np.round(c * 65535) / 65535 for c in channels], axis=-1)  # 16 bits
    rgb[0] = 0.0                                                              # background
    got = povray.depths(rgb, 7.0)
    assert got[0] == math.inf
    assert np.abs(got[1:] - 7.0 * d[1:]).max() < 1e-9 * 7.0


def _tradeoff(tmp_path, monkeypatch, *extra):
    import paratrace.core.tradeoff as tradeoff
    monkeypatch.setattr(tradeoff, "SWEEP", {})         # the defaults only
    table = tmp_path / "t.csv"
    code = main(["tradeoff", "sphere", "--size", "24x18", "--time-size", "48x36",
                 "--meshes", "--csv", str(table), *extra])
    return code, [r for r in csv.DictReader(table.open()) if r["method"] == "povray"]


@needs_povray
def test_tradeoff_puts_povray_points_judged_against_the_reference(tmp_path, monkeypatch,
                                                                  capsys):
    assert povray.available(), "PARATRACE_REQUIRE_POVRAY is set but povray is not on PATH"
    code, rows = _tradeoff(tmp_path, monkeypatch, "--povray", "0.01", "0.0001",
                           "-o", str(tmp_path / "t.png"))
    assert code == 0
    assert [float(r["value"]) for r in rows] == [0.01, 0.0001]
    for r in rows:
        assert int(r["rays"]) == 24 * 18
        assert int(r["missed"]) + int(r["false_hits"]) < 24 * 18 // 10
        assert 0 < float(r["trace_seconds"]) < 60 and float(r["build_seconds"]) >= 0
        assert math.isfinite(float(r["error"])) and float(r["error"]) > 0
    coarse, fine = (float(r["error"]) for r in rows)
    assert fine < coarse and fine < 1e-3         # the same pixel rays: only POV-Ray's error
    assert "povray" in capsys.readouterr().out


@needs_povray
def test_a_povray_render_past_its_timeout_is_one_warning_and_no_row(tmp_path, monkeypatch,
                                                                     capsys):
    code, rows = _tradeoff(tmp_path, monkeypatch, "--povray", "0.001",
                           "--povray-timeout", "0.001")
    assert code == 0 and rows == []
    err = [ln for ln in capsys.readouterr().err.splitlines() if "POV-Ray" in ln]
    assert len(err) == 1 and "longer than" in err[0]


def test_without_povray_tradeoff_says_so_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))               # no povray on it
    code, rows = _tradeoff(tmp_path, monkeypatch)
    assert code == 0 and rows == []
    err = [ln for ln in capsys.readouterr().err.splitlines() if "povray" in ln.lower()]
    assert err == ["paratrace: note: povray is not installed (Debian: apt-get install "
                   "povray): no POV-Ray points on the axes"]


@needs_povray
def test_a_rotated_and_scaled_surface_stands_in_povray_where_paratrace_traces_it(tmp_path):
    """A torus scaled per axis, rotated and shifted: POV-Ray's picture (its ``matrix``) and
    paratrace's agree pixel by pixel, up to a few silhouette pixels and POV-Ray's accuracy.
    With the shift alone (as before) the two pictures share almost no hit pixels."""
    from paratrace.core.render import render
    from paratrace.core.scene import load_scene
    path = tmp_path / "placed.toml"
    path.write_text('[[surface]]\nfile = "torus"\nscale = [1.0, 2.0, 0.5]\n'
                    'rotate = [60, 1, 0, 0]\ntranslate = [0.5, -0.3, 0.2]\n')
    prep = prepare(load_scene(path))
    w, h = 40, 30
    got = povray.run(povray.scene_text(prep, w, h, 1e-3), w, h)
    pov = povray.depths(got.rgb, povray.depth_range(prep))
    ours = render(prep, w, h).depth
    a, b = np.isfinite(pov), np.isfinite(ours)
    assert b.sum() > 0.08 * w * h
    assert (a != b).sum() <= 0.03 * w * h, ((a != b).sum(), a.sum(), b.sum())
    both = a & b
    assert np.median(np.abs(pov[both] - ours[both])) < 1e-2 * prep.size
