"""Image and data files (app/images.py): PNG, EXR, heatmaps, JSON, atomic writes."""

from __future__ import annotations

import json
import os

import matplotlib
import numpy as np
import OpenImageIO as oiio
import pytest
from paratrace.app import images
from paratrace.app.images import (
    NO_HIT_GREY,
    heatmap_rgb,
    read_exr,
    write_exr,
    write_heatmap,
    write_image,
    write_json,
    write_png,
)

DESIGN_CHANNELS = ("R", "G", "B", "A", "Z", "N.x", "N.y", "N.z", "uv.u", "uv.v",
                   "surface.index", "stats.iterations", "stats.nodes")


def read_uint8(path):
    """Pixels as stored (no alpha association) and the file's spec."""
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(str(path), config)
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.UINT8)
    inp.close()
    return pixels, spec


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir())


def render_like(height=5, width=7):
    """Channels as a render writes them: misses with NaN uv/N and inf Z."""
    rng = np.random.default_rng(1)
    hit = rng.random((height, width)) < 0.6
    hit[0, 0], hit[0, 1] = False, True
    nan = np.float32(np.nan)
    ch = {name: rng.random((height, width)).astype(np.float32) for name in DESIGN_CHANNELS}
    ch["A"] = hit.astype(np.float32)
    ch["Z"] = np.where(hit, ch["Z"] * 10, np.float32(np.inf))
    for name in ("N.x", "N.y", "N.z", "uv.u", "uv.v"):
        ch[name] = np.where(hit, ch[name], nan)
    ch["surface.index"] = np.where(hit, 2, -1).astype(np.int32)
    ch["stats.iterations"] = rng.integers(0, 40, (height, width))
    ch["stats.nodes"] = rng.integers(0, 2**24, (height, width))
    ch["Z"][0, 1] = 1e-30
    return ch


# PNG

def test_png_is_8bit_srgb_encoded_exactly(tmp_path):
    # Linear input -> expected byte, from the exact sRGB curve (a 2.2 power gives 11, 19, 186)
    expected = {0.0: 0, 0.001: 3, 0.0031308: 10, 0.01: 25, 0.18: 118, 0.2: 124, 0.5: 188,
                0.9: 243, 1.0: 255, 1.5: 255, -0.25: 0}
    linear = np.array(list(expected), dtype=np.float64)
    rgb = np.stack([linear, linear[::-1], np.full_like(linear, 0.5)], axis=1)[None]  # (1, 11, 3)
    target = tmp_path / "pic.png"
    write_png(target, rgb)
    pixels, spec = read_uint8(target)
    assert (spec.width, spec.height, spec.nchannels) == (11, 1, 3)
    assert spec.format == oiio.TypeDesc("uint8")
    assert pixels.shape == (1, 11, 3) and pixels.dtype == np.uint8
    want = np.array(list(expected.values()))
    assert pixels[0, :, 0].tolist() == want.tolist()
    assert pixels[0, :, 1].tolist() == want[::-1].tolist()
    assert set(pixels[0, :, 2].tolist()) == {188}
    assert leftovers(tmp_path) == ["pic.png"]


def test_png_alpha_is_straight_and_shape_kept(tmp_path):
    rgb = np.full((4, 6, 3), 0.5)
    alpha = np.zeros((4, 6))
    alpha[:, 3:] = 1.0
    alpha[0, 0] = 0.5
    target = tmp_path / "cut.png"
    write_png(target, rgb, alpha=alpha)
    pixels, spec = read_uint8(target)
    assert (spec.height, spec.width, spec.nchannels) == (4, 6, 4)
    assert spec.alpha_channel == 3
    # OIIO would un-premultiply on write without oiio:UnassociatedAlpha; colour stays 188
    assert np.all(pixels[:, :, :3] == 188)
    assert pixels[0, 0, 3] == 128 and pixels[0, 1, 3] == 0 and pixels[0, 5, 3] == 255


def test_png_rejects_bad_shapes(tmp_path):
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        write_png(tmp_path / "x.png", np.zeros((4, 4)))
    with pytest.raises(ValueError, match="alpha"):
        write_png(tmp_path / "x.png", np.zeros((4, 4, 3)), alpha=np.zeros((4, 5)))
    assert leftovers(tmp_path) == []


# EXR

def test_exr_round_trip_keeps_design_channels_order_float32_nan_and_inf(tmp_path):
    channels = render_like()
    target = tmp_path / "render.exr"
    write_exr(target, channels)
    back = read_exr(target)
    assert tuple(back) == DESIGN_CHANNELS
    for name, values in channels.items():
        assert back[name].dtype == np.float32, name
        assert back[name].shape == values.shape
        assert np.array_equal(back[name], np.asarray(values, dtype=np.float32), equal_nan=True)
    hit = channels["A"] > 0
    assert np.all(np.isinf(back["Z"][~hit])) and np.all(back["Z"][~hit] > 0)
    assert np.all(np.isnan(back["uv.u"][~hit])) and np.all(np.isnan(back["N.z"][~hit]))
    assert back["stats.nodes"].max() == channels["stats.nodes"].max()  # counts stay counts

    # The file itself: float channels (never uint), zip, the DESIGN names
    inp = oiio.ImageInput.open(str(target))
    spec = inp.spec()
    inp.close()
    assert spec.format == oiio.TypeDesc("float")
    assert all(f == oiio.TypeDesc("float") for f in spec.channelformats) \
        or not spec.channelformats
    assert spec.getattribute("compression") == "zip"
    assert sorted(spec.channelnames) == sorted(DESIGN_CHANNELS)


def test_exr_keeps_any_channel_order(tmp_path):
    order = ("Z", "stats.iterations", "B", "uv.v", "A", "R")
    channels = {name: np.full((2, 3), i, dtype=np.float32) for i, name in enumerate(order)}
    write_exr(tmp_path / "o.exr", channels)
    back = read_exr(tmp_path / "o.exr")
    assert tuple(back) == order
    assert [float(back[name][0, 0]) for name in order] == list(range(len(order)))


def test_exr_rejects_bad_channels(tmp_path):
    with pytest.raises(ValueError, match="non-empty"):
        write_exr(tmp_path / "x.exr", {})
    with pytest.raises(ValueError, match="shape"):
        write_exr(tmp_path / "x.exr", {"Z": np.zeros((2, 3)), "A": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="2\\*\\*24"):
        write_exr(tmp_path / "x.exr", {"stats.nodes": np.array([[2**24 + 1]])})
    assert leftovers(tmp_path) == []


def test_read_exr_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="cannot read"):
        read_exr(tmp_path / "none.exr")


# Format by suffix

def test_write_image_dispatches_by_suffix(tmp_path):
    channels = render_like(3, 4)
    rgb = np.stack([channels.pop(c) for c in ("R", "G", "B")], axis=2)
    write_image(tmp_path / "a.exr", rgb, channels)
    back = read_exr(tmp_path / "a.exr")
    assert tuple(back) == DESIGN_CHANNELS
    assert np.array_equal(back["G"], rgb[:, :, 1])
    write_image(tmp_path / "a.png", rgb, channels)
    pixels, spec = read_uint8(tmp_path / "a.png")
    assert spec.nchannels == 3 and pixels.shape == (3, 4, 3)


@pytest.mark.parametrize("name", ["a.jpg", "a.tiff", "noext"])
def test_write_image_rejects_other_formats(tmp_path, name):
    with pytest.raises(ValueError, match=r"unsupported image format '.*' \(use .png or .exr\)"):
        write_image(tmp_path / name, np.zeros((2, 2, 3)))
    assert leftovers(tmp_path) == []


def test_write_image_message_names_the_suffix(tmp_path):
    with pytest.raises(ValueError) as err:
        write_image(tmp_path / "a.jpg", np.zeros((2, 2, 3)))
    assert str(err.value) == "unsupported image format '.jpg' (use .png or .exr)"


# Heatmaps

def test_heatmap_rgb_maps_through_viridis_and_greys_misses():
    cmap = matplotlib.colormaps["viridis"]
    rgb = heatmap_rgb(np.array([[0, 5, 10, 20, 3]]), vmax=10,
                      mask=np.array([[True, True, True, True, False]]))
    assert rgb.shape == (1, 5, 3) and rgb.dtype == np.float64
    assert np.allclose(rgb[0, 0], cmap(0.0)[:3])
    assert np.allclose(rgb[0, 1], cmap(0.5)[:3])
    assert np.allclose(rgb[0, 2], cmap(1.0)[:3])
    assert np.allclose(rgb[0, 3], cmap(1.0)[:3])  # beyond vmax saturates
    assert rgb[0, 4].tolist() == list(NO_HIT_GREY)
    assert heatmap_rgb([[np.nan, 1.0]])[0, 0].tolist() == list(NO_HIT_GREY)


def test_heatmap_png_has_exact_pixels_grey_misses_and_a_colour_bar(tmp_path):
    height, width = 30, 40
    yy, xx = np.mgrid[0:height, 0:width]
    hit = np.hypot(xx - 20, yy - 15) < 11
    iterations = np.where(hit, 2 + (xx % 7), 0)
    target = tmp_path / "heat.png"
    write_heatmap(target, iterations, mask=hit)
    assert leftovers(tmp_path) == ["heat.png"]
    pixels, spec = read_uint8(target)
    lay = images._heatmap_layout(height, width)
    assert (spec.width, spec.height) == (lay["fig_w"], lay["fig_h"])
    s, top, left = lay["scale"], lay["top"], lay["left"]
    assert s > 1  # small renders are magnified by a whole factor

    # The image area is the render's pixels as they are, magnified by s
    area = pixels[top:top + height * s, left:left + width * s, :3]
    want = np.floor(heatmap_rgb(iterations, mask=hit) * 255 + 0.5).astype(np.uint8)
    assert np.array_equal(area, np.repeat(np.repeat(want, s, axis=0), s, axis=1))
    assert np.all(area[:s, :s] == 128)  # a miss: neutral grey
    viridis = np.floor(matplotlib.colormaps["viridis"](np.linspace(0, 1, 256))[:, :3] * 255
                       + 0.5)
    assert np.abs(viridis - 128).max(axis=1).min() > 20  # grey is far from every map colour

    # Colour bar: right of the image, a column running from the top colour to the bottom one
    right = pixels[top:top + height * s, left + width * s:, :3].astype(int)
    top_colour, bottom_colour = viridis[-1], viridis[0]
    columns = [c for c in range(right.shape[1])
               if np.abs(right[4, c] - top_colour).max() <= 12
               and np.abs(right[-5, c] - bottom_colour).max() <= 12]
    assert len(columns) >= 10


def test_heatmap_without_hits_and_bad_input(tmp_path):
    write_heatmap(tmp_path / "none.png", np.zeros((3, 4)), mask=np.zeros((3, 4), bool))
    pixels, _ = read_uint8(tmp_path / "none.png")
    lay = images._heatmap_layout(3, 4)
    area = pixels[lay["top"]:lay["top"] + lay["img_h"], lay["left"]:lay["left"] + lay["img_w"]]
    assert np.all(area[:, :, :3] == 128)
    with pytest.raises(ValueError, match="mask"):
        write_heatmap(tmp_path / "bad.png", np.zeros((3, 4)), mask=np.zeros((4, 3), bool))
    assert leftovers(tmp_path) == ["none.png"]


# Atomic writes and errors

def _fail(*args, **kwargs):
    raise RuntimeError("simulated failure inside the writer")


@pytest.mark.parametrize("kind", ["png", "exr", "heatmap", "json"])
def test_failed_write_leaves_no_file_and_keeps_an_existing_one(tmp_path, monkeypatch, kind):
    writers = {
        "png": (lambda p: write_png(p, np.zeros((2, 2, 3))), ".png"),
        "exr": (lambda p: write_exr(p, {"Z": np.zeros((2, 2))}), ".exr"),
        "heatmap": (lambda p: write_heatmap(p, np.ones((2, 2))), ".png"),
        "json": (lambda p: write_json(p, {"a": 1}), ".json"),
    }
    write, suffix = writers[kind]
    if kind in ("png", "exr"):
        monkeypatch.setattr(oiio.ImageOutput, "write_image", _fail)
    elif kind == "heatmap":
        from matplotlib.figure import Figure
        monkeypatch.setattr(Figure, "savefig", _fail)
    else:
        import paratrace.app.files
        monkeypatch.setattr(paratrace.app.files.os, "fsync", _fail)

    fresh = tmp_path / f"fresh{suffix}"
    with pytest.raises(RuntimeError, match="simulated"):
        write(fresh)
    assert leftovers(tmp_path) == []

    old = tmp_path / f"old{suffix}"
    old.write_bytes(b"previous content")
    with pytest.raises(RuntimeError, match="simulated"):
        write(old)
    assert old.read_bytes() == b"previous content"
    assert leftovers(tmp_path) == [old.name]


def test_oiio_error_becomes_oserror_and_nothing_is_left(tmp_path, monkeypatch):
    monkeypatch.setattr(oiio.ImageOutput, "write_image", lambda self, px: False)
    with pytest.raises(OSError, match="cannot write"):
        write_exr(tmp_path / "a.exr", {"Z": np.zeros((2, 2))})
    assert leftovers(tmp_path) == []


def test_existing_file_is_replaced_by_a_complete_one(tmp_path):
    target = tmp_path / "a.exr"
    target.write_bytes(b"old")
    write_exr(target, {"Z": np.full((2, 2), 3.0)})
    assert read_exr(target)["Z"].tolist() == [[3.0, 3.0], [3.0, 3.0]]
    assert leftovers(tmp_path) == ["a.exr"]


@pytest.mark.parametrize("write", [
    lambda p: write_png(p.with_suffix(".png"), np.zeros((2, 2, 3))),
    lambda p: write_exr(p.with_suffix(".exr"), {"Z": np.zeros((2, 2))}),
    lambda p: write_heatmap(p.with_suffix(".png"), np.zeros((2, 2))),
    lambda p: write_json(p.with_suffix(".json"), {}),
])
def test_missing_directory_is_a_clear_oserror(tmp_path, write):
    with pytest.raises(OSError, match="cannot write .*: no such directory") as err:
        write(tmp_path / "missing" / "out")
    assert "\n" not in str(err.value) and "Errno" not in str(err.value)
    assert leftovers(tmp_path) == []


def test_directory_or_unwritable_target_is_an_oserror(tmp_path, monkeypatch):
    (tmp_path / "dir.png").mkdir()
    with pytest.raises(IsADirectoryError, match="is a directory"):
        write_png(tmp_path / "dir.png", np.zeros((2, 2, 3)))
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # root writes anywhere: pretend the folder is locked
            monkeypatch.setattr(images.os, "access", lambda path, mode: False)
        with pytest.raises(PermissionError, match="not writable"):
            write_json(locked / "s.json", {})
    finally:
        locked.chmod(0o700)
    assert leftovers(locked) == []


# JSON

def _refuse(constant):
    raise ValueError(f"non-standard JSON constant {constant}")


def test_json_is_strict_with_infinities_as_strings_and_nan_as_null(tmp_path):
    stats = {"width": 4, "hits": np.int64(3), "newton_iterations_per_ray": np.float32(2.5),
             "depth_error_max": float("inf"), "low": -np.inf, "normal_error_deg_max": np.nan,
             "reduced": np.bool_(True), "effects": ("shadows",), "levels": np.array([1.0, np.inf]),
             "scene": tmp_path / "s.toml", "none": None}
    target = tmp_path / "stats.json"
    write_json(target, stats)
    text = target.read_text()
    assert text.endswith("\n")
    back = json.loads(text, parse_constant=_refuse)
    assert back == {"width": 4, "hits": 3, "newton_iterations_per_ray": 2.5,
                    "depth_error_max": "inf", "low": "-inf", "normal_error_deg_max": None,
                    "reduced": True, "effects": ["shadows"], "levels": [1.0, "inf"],
                    "scene": str(tmp_path / "s.toml"), "none": None}
    assert leftovers(tmp_path) == ["stats.json"]


def test_json_refuses_unknown_objects_before_writing(tmp_path):
    with pytest.raises(TypeError, match="object"):
        write_json(tmp_path / "s.json", {"x": object()})
    assert leftovers(tmp_path) == []
