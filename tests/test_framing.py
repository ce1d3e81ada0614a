"""The automatic camera (docs/formats.rst, "Camera"; issue 11: "the automatic camera must
frame the finite part of the surface"): a surface with a pole or an overflow is framed at
its core, a needle at a stretch, and every sample surface exactly as before, whole.

The four hard surfaces are the issue's: ``z = exp(exp(u))`` (a needle 3e307 long at every
quantile), the ribbon ``x = 1e300*u``, and the poles of ``0.05/(u - v)`` and ``0.1*tan(u)``.
Before the core and the needle rule the first two rendered blank ("no primary ray hit"),
and the picture of the poles was their spikes, the bulk of the surface a few pixels.
"""

import json

import numpy as np
import pytest
from paratrace.app.cli import main
from paratrace.core.camera import diagonal, framing_camera, tree_samples
from paratrace.core.render import prepare, render
from paratrace.core.scene import (
    PlacedSurface,
    Scene,
    Surface,
    load_scene,
    load_surface,
    sample_names,
    sample_scene_names,
)
from paratrace.core.tree import surface_scale

#: name: (x, y, z, u, v)
HARD = {
    "exp(exp(u))": ("u", "v", "exp(exp(u))", (0, 10), (-1, 1)),
    "x = 1e300*u": ("1e300*u", "v", "u*v", (-1, 1), (-1, 1)),
    "0.05/(u - v)": ("u", "v", "0.05/(u - v)", (0, 3), (0, 3)),
    "0.1*tan(u)": ("u", "v", "0.1*tan(u)", (0, 3), (0, 3)),
}
SIZE = (64, 48)
#: A meaningful picture: at least this share of its pixels show the surface (and verify
#: certifies at least this share of the rays as hits).
SHOWN = 0.05
#: The bulk of a surface with a pole: the points between these quantiles of z (by parameter
#: area), and the share of the picture that must show them.
BULK = (0.05, 0.95)
BULK_SHOWN = 0.03
FRAMING_LINE = "the automatic camera frames part of the surface"


def toml_file(tmp_path, name, x, y, z, u, v) -> str:
    """A surface file without a ``[camera]`` table."""
    path = tmp_path / "surface.toml"
    path.write_text(f'name = "{name}"\nx = "{x}"\ny = "{y}"\nz = "{z}"\n'
                    f"u = [{u[0]}, {u[1]}]\nv = [{v[0]}, {v[1]}]\n")
    return str(path)


@pytest.mark.parametrize("name", HARD)
def test_the_automatic_camera_shows_each_hard_surface_and_verify_agrees(name, tmp_path,
                                                                        capsys):
    """``paratrace render`` at 64x48 shows the surface (at least 5 % of the pixels hit),
    warns in exactly one line that the camera frames part of it and how to set one, and
    not that no ray hit; ``paratrace verify`` at that size certifies at least 5 % of the
    rays as hits and finds 0 missed, 0 false hits, 0 wrong depths (undecided rays counted,
    not judged: the verdict is "passed" or "inconclusive")."""
    path = toml_file(tmp_path, name, *HARD[name])
    stats = tmp_path / "stats.json"
    assert main(["render", path, "-o", str(tmp_path / "s.png"), "--size", "64x48",
                 "--stats", str(stats), "--quiet"]) == 0
    err = capsys.readouterr().err.splitlines()
    st = json.loads(stats.read_text())
    pixels = SIZE[0] * SIZE[1]
    assert st["hits"] >= SHOWN * pixels, "the automatic camera shows (almost) nothing"
    said = [line for line in err if FRAMING_LINE in line]
    assert len(said) == 1 and "[camera]" in said[0], err
    assert st["framing"]["whole"] is False and st["framing"]["note"] in said[0]
    assert not [line for line in err if "no primary ray" in line], err
    main(["verify", path, "--size", "64x48", "--json"])
    out = capsys.readouterr()
    r = json.loads(out.out)
    print(name, "hits", st["hits"], st["framing"],
          {k: r[k] for k in ("hits", "missed", "false_hits", "wrong_depth", "undecided",
                             "verdict")})
    assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0), r["pixels"]
    assert r["hits"] >= SHOWN * pixels
    assert len([line for line in out.err.splitlines() if FRAMING_LINE in line]) == 1


@pytest.mark.parametrize("name", ["0.05/(u - v)", "0.1*tan(u)"])
def test_the_picture_of_a_pole_shows_the_bulk_of_the_surface(name):
    """Of the automatic picture at 64x48, at least 3 % of the pixels show the bulk of the
    surface: points whose z lies between the 5 % and 95 % quantiles of z over the parameter
    domain (a fine grid, independent of the tree). Before, the camera framed the poles'
    spikes up to z = +-7 or +-10 and the bulk covered 22 and 11 pixels (0.7 and 0.4 %)."""
    x, y, z, u, v = HARD[name]
    s = Surface.from_formulas(x, y, z, u=u, v=v, name=name)
    img = render(prepare(Scene([PlacedSurface(s)], [], None)), *SIZE)
    gu = np.linspace(u[0], u[1], 601)[:-1] + 0.5 * (u[1] - u[0]) / 600
    gv = np.linspace(v[0], v[1], 601)[:-1] + 0.5 * (v[1] - v[0]) / 600
    uu, vv = np.meshgrid(gu, gv)
    with np.errstate(all="ignore"):
        zz = s.evaluate(uu.ravel(), vv.ravel())[0][:, 2]
        lo, hi = np.quantile(zz[np.isfinite(zz)], BULK)
        hit = img.surface_index >= 0
        zh = s.evaluate(img.uv[hit][:, 0], img.uv[hit][:, 1])[0][:, 2]
    bulk = int(((zh >= lo) & (zh <= hi)).sum())
    print(name, "hits", int(hit.sum()), "bulk", bulk, (lo, hi))
    assert bulk >= BULK_SHOWN * hit.size


def _box_of_samples(tree):
    p, _ = tree_samples(tree)
    p = p[np.all(np.isfinite(p), axis=1)]
    return p.min(axis=0), p.max(axis=0)


@pytest.mark.parametrize("name", sample_names())
def test_a_sample_surface_keeps_its_automatic_camera_bit_for_bit(name):
    """Every sample surface is bounded and no needle: without its ``[camera]`` the camera
    is exactly the framing camera of the bounding box of its leaves' samples (bit for bit,
    the rule before the core and the needle rule), the framing says "whole", the scene's
    size is that box's diagonal, and the tracer's scale is the tree's own."""
    s = load_surface(name)
    prep = prepare(Scene([PlacedSurface(s)], [], None))
    lo, hi = _box_of_samples(prep.trees[0])
    assert prep.camera == framing_camera(lo, hi)
    assert prep.framing.whole and prep.framing.note == ""
    assert prep.size == diagonal(lo, hi)
    k = s.kernels()
    assert prep.trees[0].scale == surface_scale(k, s.u, s.v, prep.trees[0].params)


@pytest.mark.parametrize("name", sample_scene_names())
def test_a_sample_scene_keeps_its_automatic_camera_bit_for_bit(name):
    """The same for the sample scenes without their ``[camera]``: the framing camera of the
    hull of their placed surfaces' sample boxes."""
    scene = load_scene(name)
    scene.camera = None
    prep = prepare(scene)
    boxes = [placed.transform.box(*_box_of_samples(tree))
             for placed, tree in zip(scene.surfaces, prep.trees, strict=True)]
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    assert prep.camera == framing_camera(lo, hi)
    assert prep.framing.whole


def test_a_needle_too_far_out_is_framed_whole_and_render_says_no_ray_hit(tmp_path, capsys):
    """x = 4e299*u + 5e299 on [-1, 1]: a ribbon 2 wide from x = 1e299 to 9e299. No stretch
    of it as short as 1e5 times its width is resolved by doubles that far out, so the camera
    frames it whole (no framing warning), ``render`` warns in one line that no ray hit, and
    verify proves every ray a miss."""
    path = toml_file(tmp_path, "far needle", "4e299*u + 5e299", "v", "u*v", (-1, 1), (-1, 1))
    stats = tmp_path / "stats.json"
    assert main(["render", path, "-o", str(tmp_path / "s.png"), "--size", "24x18",
                 "--stats", str(stats), "--quiet"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert json.loads(stats.read_text())["framing"] == {"whole": True, "note": ""}
    assert not [line for line in err if FRAMING_LINE in line], err
    assert len([line for line in err if "no primary ray" in line]) == 1, err
    assert main(["verify", path, "--size", "24x18", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["verdict"] == "passed" and (r["hits"], r["undecided"]) == (0, 0)
