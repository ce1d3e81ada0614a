"""Colouring modes, materials and lights as ``paratrace render`` writes them, judged by an
independent computation from the EXR's own channels (the torus's known normal, curvature
and area element at the pixel's (u, v); matplotlib's colour maps), and the EXR's metadata
read back with OpenImageIO."""

import hashlib
import json

import matplotlib
import numpy as np
import pytest
from paratrace.app.cli import main
from paratrace.app.images import read_attributes, read_exr
from paratrace.core import coloring
from paratrace.core.render import AMBIENT
from paratrace.core.scene import default_back, load_scene
from paratrace.core.transform import euler

SIZE = "96x72"
ROTATE = {"x": 30.0, "y": -10.0, "z": 20.0}
R, RR = 1.0, 0.4       # the sample torus: major radius R, tube radius r


def scene_text(extra: str = "", light: str = "color = [1, 1, 1]") -> str:
    return f"""
[camera]
position = [0.5, -3.2, 2.4]
look_at = [0, 0, 0]
fov = 40
[[surface]]
file = "torus"
rotate = {{ x = {ROTATE['x']}, y = {ROTATE['y']}, z = {ROTATE['z']} }}
specular = 0.0
{extra}
[[light]]
position = [3, -4, 5]
{light}
"""


def rendered(tmp_path, name: str, text: str, *args) -> dict:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    out = tmp_path / f"{name}.exr"
    assert main(["render", str(path), "-o", str(out), "--size", SIZE, "--quiet", *args]) == 0
    return read_exr(out)


def rgb(ch):
    return np.stack([ch["R"], ch["G"], ch["B"]], axis=-1).astype(np.float64)


@pytest.fixture(scope="module")
def white(tmp_path_factory):
    """The torus in white on both sides without highlights: the shading alone."""
    tmp = tmp_path_factory.mktemp("white")
    return rendered(tmp, "white", scene_text('color = [1, 1, 1]\nback_color = [1, 1, 1]'))


def ratio(ch, white):
    """Each mode's colour divided by the shading (both traced along the same rays)."""
    hit = (white["A"] > 0) & (white["R"] > 0.03)
    assert hit.sum() > 500
    with np.errstate(invalid="ignore", divide="ignore"):
        return rgb(ch)[hit] / rgb(white)[hit], hit


def display_to_linear(c):
    return coloring.srgb_decode(c)


def torus_normal(u, v):
    """The outward normal s_u x s_v / |.| of the rotated torus."""
    n = np.stack([np.cos(u) * np.cos(v), np.sin(u) * np.cos(v), np.sin(v)], axis=-1)
    return n @ euler(ROTATE["x"], ROTATE["y"], ROTATE["z"]).T


def test_uv_checker_darkens_every_other_cell(tmp_path, white):
    ch = rendered(tmp_path, "uv", scene_text('color = [1, 1, 1]\nback_color = [1, 1, 1]\n'
                                             'color_by = "uv"\nuv_period = [0.5, 0.25]'))
    got, hit = ratio(ch, white)
    u = white["uv.u"][hit].astype(np.float64)
    v = white["uv.v"][hit].astype(np.float64)
    a, b = u / 0.5, v / 0.25
    away = (np.abs(a - np.round(a)) > 1e-4) & (np.abs(b - np.round(b)) > 1e-4)
    dark = (np.floor(a) + np.floor(b)) % 2 == 1
    want = np.where(dark, coloring.PATTERN_DARK, 1.0)
    assert np.allclose(got[away], want[away, None], atol=1e-3)
    assert 0.3 < dark[away].mean() < 0.7


@pytest.mark.parametrize("mode, value, lo, hi, cmap", [
    ("gaussian_curvature", lambda u, v: np.cos(v) / (RR * (R + RR * np.cos(v))), -3.0, 3.0,
     "coolwarm"),
    ("mean_curvature", lambda u, v: -(R + 2 * RR * np.cos(v))
     / (2 * RR * (R + RR * np.cos(v))), -2.0, 2.0, "coolwarm"),
    ("area", lambda u, v: RR * (R + RR * np.cos(v)), 0.0, 0.6, "viridis"),
])
def test_mapped_modes_follow_the_torus_formulas(tmp_path, white, mode, value, lo, hi, cmap):
    ch = rendered(tmp_path, mode, scene_text(f'color_by = "{mode}"\n'
                                             f'color_range = [{lo}, {hi}]'))
    got, hit = ratio(ch, white)
    u = white["uv.u"][hit].astype(np.float64)
    v = white["uv.v"][hit].astype(np.float64)
    x = np.clip((value(u, v) - lo) / (hi - lo), 0, 1)
    want = display_to_linear(matplotlib.colormaps[cmap](x)[:, :3])
    assert np.abs(got - want).max() < 0.02, np.abs(got - want).max()


def test_normal_mode_shows_the_placed_outward_normal(tmp_path, white):
    ch = rendered(tmp_path, "normal", scene_text('color_by = "normal"'))
    got, hit = ratio(ch, white)
    u = white["uv.u"][hit].astype(np.float64)
    v = white["uv.v"][hit].astype(np.float64)
    want = display_to_linear(0.5 + 0.5 * torus_normal(u, v))
    assert np.abs(got - want).max() < 2e-3
    # and the EXR's normal is that normal turned to face the camera
    n = np.stack([white["N.x"], white["N.y"], white["N.z"]], axis=-1)[hit]
    assert np.allclose(np.abs(np.einsum("ij,ij->i", n, torus_normal(u, v))), 1.0, atol=1e-5)


def test_iterations_overlay_maps_the_pixels_counts(tmp_path, white):
    ch = rendered(tmp_path, "iterations", scene_text('color_by = "iterations"\n'
                                                     'color_range = [0, 8]'))
    got, hit = ratio(ch, white)
    x = np.clip(ch["stats.iterations"][hit].astype(np.float64) / 8.0, 0, 1)
    want = display_to_linear(matplotlib.colormaps["viridis"](x)[:, :3])
    assert np.abs(got - want).max() < 0.02
    assert np.array_equal(ch["stats.iterations"], white["stats.iterations"])


def test_light_colour_scales_the_diffuse_light(tmp_path, white):
    c = np.array([1.0, 0.5, 0.25])
    ch = rendered(tmp_path, "tinted", scene_text('color = [1, 1, 1]\nback_color = [1, 1, 1]',
                                                 light="color = [1.0, 0.5, 0.25]"))
    hit = white["A"] > 0
    w, t = rgb(white)[hit], rgb(ch)[hit]
    assert np.allclose(t, AMBIENT + c * (w - AMBIENT), atol=1e-6)


def test_specular_highlight_only_adds_light(tmp_path, white):
    text = scene_text('color = [1, 1, 1]\nback_color = [1, 1, 1]').replace(
        "specular = 0.0", "specular = 0.6\nshininess = 12")
    ch = rendered(tmp_path, "shiny", text)
    hit = white["A"] > 0
    extra = rgb(ch)[hit] - rgb(white)[hit]
    assert extra.min() > -1e-6
    assert 0.3 < extra.max() <= 0.6 + 1e-6
    assert np.allclose(extra[:, 0], extra[:, 2])        # white light: a grey highlight


def test_colour_tables_are_matplotlibs_maps():
    x = np.linspace(0, 1, 201)
    for name, table in (("coolwarm", coloring.DIVERGING), ("viridis", coloring.SEQUENTIAL)):
        ours = np.stack([np.interp(x, np.linspace(0, 1, len(table)), table[:, c])
                         for c in range(3)], axis=-1)
        assert np.abs(ours - matplotlib.colormaps[name](x)[:, :3]).max() < 0.015, name


def test_default_back_colour_differs_clearly_from_the_front():
    for front in [(0.9, 0.6, 0.3), (0.2, 0.8, 0.2), (1, 1, 1), (0.5, 0.5, 0.5), (0, 0, 1)]:
        back = np.array(default_back(front))
        assert np.all((0 <= back) & (back <= 1))
        if np.ptp(front) > 0:    # a coloured front gets the opposite hue
            assert np.dot(back - back.mean(), np.subtract(front, np.mean(front))) < 0


def test_exr_metadata_describes_the_camera_surfaces_and_options(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(scene_text('color_by = "area"') + """
[[surface]]
file = "sphere"
scale = 0.3
translate = [0, 0, 1.2]
""")
    out = tmp_path / "two.exr"
    assert main(["render", str(path), "-o", str(out), "--size", SIZE, "--quiet",
                 "--max-iterations", "7"]) == 0
    attrs = read_attributes(out)
    ch = read_exr(out)
    assert list(ch) == ["R", "G", "B", "A", "Z", "N.x", "N.y", "N.z", "uv.u", "uv.v",
                        "surface.index", "stats.iterations", "stats.nodes"]
    assert json.loads(attrs["paratrace:channels"]) == list(ch)
    assert json.loads(attrs["paratrace:surfaces"]) == ["Torus", "Sphere"]
    assert set(np.unique(ch["surface.index"])) == {-1.0, 0.0, 1.0}
    assert attrs["paratrace:scene_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert json.loads(attrs["paratrace:trace_options"])["max_iterations"] == 7
    assert "tolerance" in json.loads(attrs["paratrace:tree_options"])
    from paratrace import __version__
    assert attrs["paratrace:version"] == __version__
    assert attrs["paratrace:fov"] == 40.0
    assert json.loads(attrs["paratrace:colorings"])[0]["color_by"] == "area"
    raw = out.read_bytes()
    assert b"worldToCamera" in raw and b"worldToNDC" in raw   # OpenEXR's standard names
    assert attrs["worldToCamera"].shape == attrs["worldToNDC"].shape == (4, 4)
    # every hit point, from its depth along its pixel's ray, projects into its pixel
    cam = load_scene(path).camera
    w2ndc, w2c = attrs["worldToNDC"], attrs["worldToCamera"]
    hgt, wid = ch["Z"].shape
    j, i = np.nonzero(np.isfinite(ch["Z"]))
    from paratrace.core.camera import primary_rays
    origin, dirs = primary_rays(cam, wid, hgt)
    p = origin + ch["Z"][j, i, None].astype(np.float64) * dirs[j, i, 0]
    h = np.c_[p, np.ones(len(p))] @ w2ndc
    assert np.allclose(h[:, 0] / h[:, 3] * wid, i + 0.5, atol=1e-3)
    assert np.allclose(h[:, 1] / h[:, 3] * hgt, j + 0.5, atol=1e-3)
    c = np.c_[p, np.ones(len(p))] @ w2c        # camera space: z is the depth along f
    f = np.subtract(cam.look_at, cam.position) / np.linalg.norm(
        np.subtract(cam.look_at, cam.position))
    assert np.allclose(c[:, 2], (p - cam.position) @ f, rtol=1e-5)


def test_legend_draws_a_bar_per_mapped_surface_and_refuses_without_one(tmp_path, capsys):
    path = tmp_path / "k.toml"
    path.write_text(scene_text('color_by = "gaussian_curvature"'))
    legend = tmp_path / "legend.png"
    stats = tmp_path / "stats.json"
    assert main(["render", str(path), "-o", str(tmp_path / "k.png"), "--size", "32x24",
                 "--quiet", "--legend", str(legend), "--stats", str(stats)]) == 0
    assert legend.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    c = json.loads(stats.read_text())["colorings"][0]
    assert c["label"] == "Gaussian curvature K" and c["range"][0] == -c["range"][1] < 0
    plain = tmp_path / "plain.toml"
    plain.write_text(scene_text())
    assert main(["render", str(plain), "-o", str(tmp_path / "p.png"), "--size", "8x6",
                 "--legend", str(tmp_path / "l.png")]) == 2
    assert "no surface is coloured by a number" in capsys.readouterr().err
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "l.png").exists()


@pytest.mark.parametrize("key, value, words", [
    ("color_by", '"curvature"', "did you mean"),
    ("uv_pattern", '"dots"', "checker, stripes"),
    ("uv_period", "[1, 0]", "> 0"),
    ("color_range", "[1, 1]", "low < high"),
    ("shininess", "0", "not in [1, 10000]"),
    ("specular", "2", "not in [0, 1]"),
])
def test_bad_material_keys_are_one_line_errors(tmp_path, capsys, key, value, words):
    path = tmp_path / "bad.toml"
    path.write_text(f'[[surface]]\nfile = "torus"\n{key} = {value}\n')
    assert main(["render", str(path), "-o", str(tmp_path / "x.png"), "--size", "8x6"]) == 2
    err = capsys.readouterr().err
    assert f"surface[0].{key}" in err and words in err and err.count("\n") == 1, err


def _grid(s, n=60):
    u = np.linspace(*s.u, n)[1:-1]
    v = np.linspace(*s.v, n + 1)[:-1]
    return np.meshgrid(u, v, indexing="ij")


@pytest.mark.parametrize("name", ["sphere", "raindrop", "goblet"])
def test_surfaces_of_revolution_face_outward(name):
    from paratrace.core.scene import load_surface
    s = load_surface(name)
    p, su, sv = s.evaluate(*_grid(s))
    radial = p * np.array([1.0, 1.0, 0.0])           # away from the z axis
    d = np.einsum("ijk,ijk->ij", np.cross(su, sv), radial)
    assert np.mean(d > 0) > 0.95 and not (d < 0).any(), name   # 0 only at the poles


@pytest.mark.parametrize("name", ["torus", "seashell"])
def test_tubes_face_out_of_the_tube(name):
    from paratrace.core.scene import load_surface
    s = load_surface(name)
    p, su, sv = s.evaluate(*_grid(s))
    centre = p.mean(axis=1, keepdims=True)           # of each cross-section u = const
    d = np.einsum("ijk,ijk->ij", np.cross(su, sv), p - centre)
    assert np.mean(d > 0) > 0.99, name
