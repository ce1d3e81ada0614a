"""Rendering: the camera contract, exact depths, the effects a scene calls for, the AOVs."""

import json
import math

import numpy as np
import pytest
from paratrace.app.cli import main
from paratrace.app.images import read_exr
from paratrace.core.camera import frame, primary_rays, sample_offsets
from paratrace.core.render import add_per_pixel, prepare, render
from paratrace.core.scene import Camera, Light, PlacedSurface, Scene, load_scene, load_surface

SMALL = (64, 48)


def sphere_scene(**kw):
    s = load_surface("sphere")
    cam = Camera((0.0, -5.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 40.0)
    return Scene([PlacedSurface(s, **kw)], [], cam)


def test_camera_rays_follow_the_design_formula():
    cam = Camera((1.0, -4.0, 2.0), (0.5, 0.5, 0.0), (0.0, 0.0, 1.0), 50.0)
    o, d = primary_rays(cam, 7, 5)
    f, r, w = frame(cam)
    t = math.tan(math.radians(25.0))
    i, j = 3, 1
    x = (7 / 5) * (2 * (i + 0.5) / 7 - 1) * t
    y = (1 - 2 * (j + 0.5) / 5) * t
    want = f + x * r + y * w
    np.testing.assert_allclose(d[j, i, 0], want / np.linalg.norm(want), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(o, cam.position)


def test_sample_offsets_are_a_fixed_pattern():
    assert sample_offsets(1).tolist() == [[0.5, 0.5]]
    four = sample_offsets(4)
    assert sorted(map(tuple, four.tolist())) == [(0.25, 0.25), (0.25, 0.75), (0.75, 0.25),
                                                 (0.75, 0.75)]
    three = sample_offsets(3)
    assert three.shape == (3, 2) and np.all((three >= 0) & (three < 1))


def test_depth_of_a_sphere_is_exact():
    img = render(prepare(sphere_scene()), *SMALL)
    o, d = primary_rays(prepare(sphere_scene()).camera, *SMALL)
    d = d[:, :, 0]
    # |o + t d| = 1: t = -o·d - sqrt((o·d)^2 - |o|^2 + 1)
    od = d @ o
    disc = od**2 - o @ o + 1
    exact = np.where(disc >= 0, -od - np.sqrt(np.maximum(disc, 0)), np.inf)
    hit = np.isfinite(img.depth)
    inside = disc > 1e-6                 # away from the silhouette, a hit must be found
    assert np.all(hit[inside])
    assert np.all(~hit[disc < -1e-6])
    assert np.max(np.abs(img.depth[hit] - exact[hit])) < 1e-9


def test_no_nan_in_the_picture_and_misses_marked():
    img = render(prepare(load_scene("raindrop")), *SMALL)
    assert np.all(np.isfinite(img.rgb))
    miss = img.surface_index < 0
    assert np.all(np.isinf(img.depth[miss])) and np.all(np.isnan(img.uv[miss]))
    assert np.all(img.alpha[miss] == 0) and np.all(img.alpha[~miss] == 1)
    n = img.normal[~miss]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)


def test_a_scene_without_effects_traces_only_primary_rays():
    img = render(prepare(sphere_scene()), *SMALL)
    st = img.stats
    assert st["shadow_rays"] == 0 and st["reflection_rays"] == 0
    assert st["primary_rays"] == st["rays"] == SMALL[0] * SMALL[1]
    assert st["effects"] == ["shading"]


def test_shadow_rays_only_for_lights_that_cast_shadows():
    scene = sphere_scene()
    scene.lights = [Light((3.0, -4.0, 3.0), 1.0, False)]
    assert render(prepare(scene), *SMALL).stats["shadow_rays"] == 0
    scene.lights = [Light((3.0, -4.0, 3.0), 1.0, True), Light((-3.0, -4.0, 3.0), 0.5, False)]
    st = render(prepare(scene), *SMALL).stats
    assert 0 < st["shadow_rays"] <= st["hits"]
    assert "shadows" in st["effects"]


def test_reflection_rays_only_from_mirrors_and_up_to_max_bounces():
    st = render(prepare(load_scene("tori")), *SMALL).stats
    assert st["reflection_rays"] > 0 and "reflections" in st["effects"]
    scene = load_scene("tori")
    for s in scene.surfaces:
        s.mirror = 0.0
    assert render(prepare(scene), *SMALL).stats["reflection_rays"] == 0


def test_samples_trace_that_many_primary_rays_per_pixel():
    prep = prepare(sphere_scene())
    st = render(prep, *SMALL, samples=4).stats
    assert st["primary_rays"] == 4 * SMALL[0] * SMALL[1]
    assert "antialiasing" in st["effects"]


def test_back_side_has_its_own_colour():
    # looking into the open Möbius strip shows both sides; with one light, the two colours
    s = load_surface("mobius")
    scene = Scene([PlacedSurface(s, color=(1.0, 0.0, 0.0), back_color=(0.0, 0.0, 1.0))], [],
                  s.camera)
    img = render(prepare(scene), *SMALL)
    hit = img.surface_index >= 0
    red = img.rgb[hit][:, 0] > img.rgb[hit][:, 2]
    assert red.any() and (~red).any()


def test_translate_moves_the_surface():
    a = render(prepare(sphere_scene()), 33, 33)
    b = render(prepare(sphere_scene(translate=(0.0, 1.0, 0.5))), 33, 33)
    o, d = primary_rays(prepare(sphere_scene()).camera, 33, 33)
    d = d[:, :, 0]
    oc = o - np.array([0.0, 1.0, 0.5])
    od = d @ oc
    disc = od**2 - oc @ oc + 1
    exact = np.where(disc >= 0, -od - np.sqrt(np.maximum(disc, 0)), np.inf)
    hit = np.isfinite(b.depth) & (disc > 1e-6)
    assert hit.sum() > 100
    assert np.max(np.abs(b.depth[hit] - exact[hit])) < 1e-9
    assert a.depth[16, 16] == pytest.approx(4.0, abs=1e-12)


def test_render_command_writes_exr_heatmap_and_stats(tmp_path, capsys):
    out, heat, stats = tmp_path / "r.exr", tmp_path / "h.png", tmp_path / "s.json"
    code = main(["render", "torus", "--size", "48x36", "-o", str(out), "--heatmap", str(heat),
                 "--stats", str(stats), "--quiet"])
    assert code == 0
    ch = read_exr(out)
    assert list(ch) == ["R", "G", "B", "A", "Z", "N.x", "N.y", "N.z", "uv.u", "uv.v",
                        "surface.index", "stats.iterations", "stats.nodes"]
    assert ch["R"].dtype == np.float32 and ch["Z"].shape == (36, 48)
    st = json.loads(stats.read_text())
    for key in ("width", "height", "rays", "primary_rays", "shadow_rays", "reflection_rays",
                "hits", "newton_iterations_per_ray", "newton_iterations_per_hit",
                "nodes_visited_per_ray", "newton_failures", "leaves", "tree_depth",
                "compile_seconds", "build_seconds", "trace_seconds", "enclosure", "reduced",
                "effects"):
        assert key in st, key
    assert st["width"] == 48 and st["hits"] == int((ch["A"] > 0).sum())
    assert heat.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.png", "r.exr", "s.json"]


@pytest.mark.parametrize(("argv", "message"), [
    (["--size", "64"], "expected WxH"),
    (["--size", "0x10"], "sides in 1..16384"),
    (["-o", "x.jpg"], "unsupported image format '.jpg'"),
    (["--samples", "0"], "must be >= 1"),
    (["--max-iterations", "0"], "must be >= 1"),
    (["--retry-depth", "9"], "retry_depth must be in 0..8"),
    (["--stats", "/nonexistent/s.json"], "no such directory"),
    (["--param", "R=oops"], "unknown name 'oops'"),
])
def test_bad_render_option_gives_one_line_and_status_2(capsys, argv, message):
    assert main(["render", "torus", "--quiet", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_bad_scene_file_gives_one_line_and_status_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[surface]]\nfile = "torus"\ncolour = [1, 0, 0]\n')
    assert main(["render", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "surface[0].colour" in err[0] and "did you mean 'color'" in err[0]
    bad.write_text('[[surface]]\nfile = "nowhere.toml"\n')
    assert main(["render", str(bad), "--quiet"]) == 2
    assert "no such surface file" in capsys.readouterr().err
    bad.write_text('[[surface]]\nfile = "torus"\nparams = { r = 9.0 }\n')
    assert main(["render", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "surface[0].params.r" in err and "outside [min, max]" in err
    bad.write_text('[[light]]\nposition = [0, 0, 1]\n')
    assert main(["render", str(bad), "--quiet"]) == 2
    assert "at least one [[surface]]" in capsys.readouterr().err


@pytest.mark.parametrize("samples", [1, 4])
@pytest.mark.parametrize("size", [(7, 5), (64, 48), (3, 40)])
def test_primary_rays_are_the_documented_formula_bit_for_bit(size, samples):
    """The compiled ray generator gives exactly the directions of its docstring's formula
    written with numpy (pictures do not move by an ulp when it changed), for cameras of any
    orientation and field of view."""
    rng = np.random.default_rng(7)
    width, height = size
    for _ in range(5):
        position = rng.normal(size=3) * 5
        camera = Camera(tuple(position), tuple(rng.normal(size=3)), (0.0, 0.0, 1.0),
                        float(rng.uniform(10, 120)))
        f, r, w = frame(camera)
        t = math.tan(math.radians(camera.fov) / 2.0)
        off = sample_offsets(samples)
        i = np.arange(width, dtype=np.float64)[None, :, None] + off[None, None, :, 0]
        j = np.arange(height, dtype=np.float64)[:, None, None] + off[None, None, :, 1]
        x, y = np.broadcast_arrays(width / height * (2.0 * i / width - 1.0) * t,
                                   (1.0 - 2.0 * j / height) * t)
        d = f + x[..., None] * r + y[..., None] * w
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        o, got = primary_rays(camera, width, height, samples)
        assert np.array_equal(o, position)
        assert got.shape == (height, width, samples, 3)
        assert np.array_equal(got, d)


@pytest.mark.parametrize("seed", range(6))
def test_per_pixel_counters_add_up_as_np_add_at_does(seed):
    """Rays' counters added to their pixels: one sample per pixel, several (pixels
    repeated), a subset (the shadow rays still to trace), unsorted and empty: the very
    integers of ``np.add.at``."""
    rng = np.random.default_rng(seed)
    n = 500
    samples = 1 + seed % 3
    pixel = np.repeat(np.arange(n), samples)
    cases = [pixel, pixel[rng.random(len(pixel)) < 0.5], rng.permutation(pixel),
             pixel[:1], pixel[:0]]
    for px in cases:
        counts = rng.integers(0, 1000, (len(px), 5))
        want = rng.integers(0, 10, (n, 5))
        got = want.copy()
        np.add.at(want, px, counts)
        add_per_pixel(got, px, counts)
        assert np.array_equal(got, want)
