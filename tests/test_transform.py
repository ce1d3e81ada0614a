"""Placed surfaces (scale, rotate, translate, matrix): the tracer judged by the certified
reference on every sample under rotations and scales from 1e-6 to 1e6, the scene keys and
their errors, and the transform's own algebra."""

import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paratrace.app.cli import main
from paratrace.core.render import prepare
from paratrace.core.scene import (
    PlacedSurface,
    Scene,
    SceneError,
    load_scene,
    load_surface,
    sample_names,
)
from paratrace.core.transform import Transform, apply, axis_angle, euler
from paratrace.core.verify import verify

#: Small images keep the suite fast: every sample, three placements each.
SIZE = (24, 18)


def random_rotation(rng) -> np.ndarray:
    axis = rng.normal(size=3)
    return axis_angle(float(rng.uniform(0.0, 360.0)), axis)


def placements(name: str) -> list[Transform]:
    """Three fixed-seed placements: uniform scales 1e-6 and 1e6 and a per-axis scale, each
    with a random rotation and a translation of the surface's scale."""
    rng = np.random.default_rng([14, zlib.crc32(name.encode())])
    out = []
    for scale in (1e-6, 1e6, None):
        s = (scale,) * 3 if scale is not None else tuple(rng.uniform(0.3, 3.0, 3))
        shift = rng.uniform(-1.0, 1.0, 3) * max(s)
        out.append(Transform.compose(s, random_rotation(rng), shift))
    return out


@pytest.mark.parametrize("name", sample_names())
def test_every_sample_verifies_under_random_rotations_and_scales(name):
    surface = load_surface(name)
    for k, t in enumerate(placements(name)):
        scene = Scene([PlacedSurface(surface, transform=t)], [], None)
        r = verify(prepare(scene), *SIZE)
        assert r["hits"] > 0, (name, k)
        assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0), \
            (name, k, r["pixels"])
        assert r["passed"], (name, k, r["verdict"], r["undecided"])
        assert r["normal_error_deg_max"] < 1e-3, (name, k)


def test_a_scene_with_a_matrix_transform_verifies(tmp_path):
    path = tmp_path / "sheared.toml"
    path.write_text("""
[[surface]]
file = "torus"
matrix = [[1.0, 0.4, 0.0, 2.0], [0.0, 0.8, 0.3, -1.0], [0.2, 0.0, 1.5, 0.5], [0, 0, 0, 1]]
""")
    scene = load_scene(path)
    t = scene.surfaces[0].transform
    assert np.array_equal(t.linear, [[1.0, 0.4, 0.0], [0.0, 0.8, 0.3], [0.2, 0.0, 1.5]])
    assert np.array_equal(t.offset, [2.0, -1.0, 0.5])
    r = verify(prepare(scene), 40, 30)
    assert r["hits"] > 0
    assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0), r["pixels"]
    assert r["passed"]


def test_scene_keys_compose_scale_rotate_translate_in_that_order(tmp_path):
    path = tmp_path / "placed.toml"
    path.write_text("""
[[surface]]
file = "sphere"
scale = [2, 1, 1]
rotate = [90, 0, 0, 1]
translate = [0, 0, 5]
[[surface]]
file = "sphere"
rotate = { x = 90, z = 90 }
scale = 3
""")
    a, b = load_scene(path).surfaces
    # (1, 0, 0) -> scale (2, 0, 0) -> rotate about z (0, 2, 0) -> translate (0, 2, 5)
    assert np.allclose(a.transform.point([[1.0, 0.0, 0.0]]), [[0.0, 2.0, 5.0]])
    assert a.translate == (0.0, 0.0, 5.0)
    # (0, 1, 0) -> scale 3 -> x by 90: (0, 0, 3) -> z by 90: (0, 0, 3)
    assert np.allclose(b.transform.point([[0.0, 1.0, 0.0]]), [[0.0, 0.0, 3.0]])
    assert np.allclose(b.transform.linear, 3 * euler(90.0, 0.0, 90.0))


@pytest.mark.parametrize("key, value, words", [
    ("matrix", "[[1, 0, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0]]", "singular"),
    ("matrix", "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]", "last row"),
    ("matrix", "[[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "rows of 4"),
    ("scale", "0", "not be 0"),
    ("scale", "[1, 1e-20, 1]", "singular"),
    ("rotate", "[30, 0, 0, 0]", "axis"),
    ("rotate", "[30, 1, 0]", "angle_degrees"),
    ("rotate", "{ x = 1, w = 2 }", "unknown key"),
])
def test_bad_transforms_are_one_line_errors_with_exit_2(tmp_path, capsys, key, value, words):
    path = tmp_path / "bad.toml"
    path.write_text(f'[[surface]]\nfile = "sphere"\n{key} = {value}\n')
    with pytest.raises(SceneError) as err:
        load_scene(path)
    line = str(err.value)
    assert "\n" not in line and f"surface[0].{key}" in line and words in line, line
    assert main(["render", str(path), "-o", str(tmp_path / "x.png"), "--size", "8x6"]) == 2
    assert not (tmp_path / "x.png").exists()
    assert words in capsys.readouterr().err


def test_matrix_and_the_three_transforms_are_exclusive(tmp_path):
    path = tmp_path / "both.toml"
    path.write_text('[[surface]]\nfile = "sphere"\nscale = 2\n'
                    'matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]\n')
    with pytest.raises(SceneError, match="either matrix or scale"):
        load_scene(path)


finite = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(finite, min_size=9, max_size=9), st.lists(finite, min_size=3, max_size=3),
       st.lists(finite, min_size=6, max_size=6))
def test_normals_map_by_the_inverse_transpose(m, b, uv):
    a = np.array(m).reshape(3, 3) + 4.0 * np.eye(3)
    if abs(np.linalg.det(a)) < 1e-3 or np.linalg.cond(a) > 1e6:
        return
    t = Transform(a, b)
    su, sv = np.array(uv[:3])[None], np.array(uv[3:])[None]
    placed = np.cross(t.vector(su), t.vector(sv))       # the placed surface's s_u x s_v
    mapped = t.normal(np.cross(su, sv))
    scale = max(1.0, float(np.abs(placed).max()))
    # the same direction and orientation: A su x A sv = det(A) A^-T (su x sv)
    assert np.allclose(placed, abs(np.linalg.det(a)) * mapped, atol=1e-9 * scale)


def test_a_ray_transformed_alone_or_with_others_is_the_same_float_ray():
    rng = np.random.default_rng(3)
    t = Transform.compose(rng.uniform(0.5, 2, 3), random_rotation(rng), rng.normal(size=3))
    o = rng.normal(size=(50, 3))
    d = rng.normal(size=(50, 3))
    bo, bd = t.to_surface(o, d)
    for k in range(50):
        so, sd = t.to_surface(o[k:k + 1], d[k:k + 1])
        assert np.array_equal(so[0], bo[k]) and np.array_equal(sd[0], bd[k])
    # the ray parameter is kept: o + t d maps to o' + t d' (up to rounding)
    assert np.allclose(t.point(bo + 0.7 * bd), o + 0.7 * d)
    assert np.allclose(apply(t.linear, bd), d)


def test_identity_and_translation_leave_directions_untouched():
    t = Transform.compose(translate=(1.0, 2.0, 3.0))
    d = np.array([[0.1, 0.2, 0.3]])
    o, sd = t.to_surface(np.zeros((1, 3)), d)
    assert sd is d or np.array_equal(sd, d)
    assert o.tolist() == [[-1.0, -2.0, -3.0]]


def test_a_rotated_surface_looks_as_the_surface_seen_by_the_counter_rotated_camera():
    from paratrace.core.render import render
    from paratrace.core.scene import Camera, Light
    rot = axis_angle(37.0, (1.0, -2.0, 0.5))
    shift = np.array([0.3, -0.2, 0.1])
    cam = Camera((0.5, -3.5, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 40.0)
    light = np.array([2.0, -3.0, 4.0])
    torus = load_surface("torus")
    placed = Scene([PlacedSurface(torus, transform=Transform.compose(rotation=rot,
                                                                     translate=shift))],
                   [Light(tuple(light), 1.0, True)], cam)

    def back(p):      # the scene's point p in the surface's frame
        return tuple(rot.T @ (np.asarray(p) - shift))

    seen = Scene([PlacedSurface(torus)], [Light(back(light), 1.0, True)],
                 Camera(back(cam.position), back(cam.look_at), tuple(rot.T @ cam.up), 40.0))
    a, b = render(prepare(placed), 48, 36), render(prepare(seen), 48, 36)
    both = np.isfinite(a.depth) & np.isfinite(b.depth)
    assert both.sum() > 200
    assert (np.isfinite(a.depth) != np.isfinite(b.depth)).sum() <= 3     # silhouette pixels
    assert np.allclose(a.depth[both], b.depth[both], rtol=1e-9)
    assert np.allclose(a.rgb[both], b.rgb[both], atol=1e-6)
    assert np.allclose(a.uv[both], b.uv[both], atol=1e-6)
    assert a.stats["shadow_rays"] > 0 and a.stats["reflection_rays"] == 0
    na = a.normal[both]
    nb = b.normal[both] @ rot.T            # the surface frame's normals, rotated into the scene
    assert np.allclose(na, nb, atol=1e-6)


def test_a_rotated_mirror_reflects_only_when_asked():
    from paratrace.core.render import render
    t = Transform.compose((1.0, 1.0, 0.5), euler(20.0, 10.0, 0.0), (0.0, 0.0, 0.0))
    torus = load_surface("torus")
    plain = render(prepare(Scene([PlacedSurface(torus, transform=t)], [], None)), 32, 24)
    shiny = render(prepare(Scene([PlacedSurface(torus, transform=t, mirror=0.6)], [], None)),
                   32, 24)
    assert plain.stats["reflection_rays"] == 0 < shiny.stats["reflection_rays"]
    assert np.all(np.isfinite(shiny.rgb))
