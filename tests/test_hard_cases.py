"""Hard cases that must stay numerically stable: a named suite (issue 6; DESIGN.md "Rules
that keep it honest").

Each test is one hard case and its docstring states the expectation: what the picture and the
statistics must show. Every rendered case goes through :func:`rendered` (no NaN or infinite
pixel, a unit normal facing the camera on every hit, misses marked as DESIGN.md's image
contract says) and, at a modest size, through :func:`core.verify.verify`, which judges every
primary ray by the certified reference: 0 missed, 0 false hits and 0 wrong depths at default
settings — or the test documents exactly why not and what the user sees. Single rays (grazing,
tangent to a fold, through a pinch point or a pole, leaving the surface) are compared with the
reference directly by :func:`assert_consistent`, and with analytic answers where there are any.

The suite found eight bugs in ``core/`` (an axial ray through a pole, re-hits of a secondary
ray in its own leaf, surfaces far from the origin, infinite residuals taken for converged,
framing a flat surface, a vanishing normal in the image, depth near a tangency, a crack at a
seam whose bound is ``pi``); each test still asserts the right behaviour, and all pass.
"""

import dataclasses
import math

import numpy as np
import pytest
from paratrace.core.camera import framing_camera, primary_rays
from paratrace.core.intersect import trace
from paratrace.core.reference import HIT, MISS, UNDECIDED, reference_trace
from paratrace.core.render import SECONDARY_TMIN, prepare, render
from paratrace.core.scene import (
    Camera,
    Light,
    PlacedSurface,
    Scene,
    Surface,
    load_scene,
    load_surface,
)
from paratrace.core.tree import build_tree
from paratrace.core.verify import verify

#: The verify size of most cases (the reference costs 0.1-1.5 ms per ray).
SIZE = (48, 36)
#: For formulas with a singular line: every ray enters the unbounded parts there and pays for
#: a failed Newton run and its retries in each (about 3 ms per ray).
SINGULAR_SIZE = (24, 18)
RED, BLUE = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
TWO_PI = 2.0 * math.pi
TORUS = ("(1 + 0.4*cos(v))*cos(u)", "(1 + 0.4*cos(v))*sin(u)", "0.4*sin(v)")


# -- helpers -----------------------------------------------------------------------------

def scene(surface, camera, lights=(), **placed) -> Scene:
    """One placed surface, its lights (none: the default headlight) and a camera."""
    return Scene([PlacedSurface(surface, **placed)], list(lights), camera)


def with_camera(prep, camera):
    """The same prepared scene (trees and kernels) seen through another camera."""
    return dataclasses.replace(prep, camera=camera)


def directions(prep, width, height) -> np.ndarray:
    """The unit primary ray directions, (height, width, 3)."""
    return primary_rays(prep.camera, width, height)[1][:, :, 0]


def rendered(prep, width=SIZE[0], height=SIZE[1]):
    """Render and check the image contract: finite colours everywhere; on a hit a finite
    depth and a unit normal facing the camera; on a miss depth inf and NaN uv."""
    img = render(prep, width, height)
    assert np.all(np.isfinite(img.rgb)), "NaN or infinite pixel"
    hit = img.surface_index >= 0
    assert np.array_equal(hit, np.isfinite(img.depth))
    assert np.all(np.isnan(img.uv[~hit])) and np.all(np.isnan(img.normal[~hit]))
    n = img.normal[hit]
    assert np.all(np.isfinite(n)), "a hit pixel without a normal"
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    d = directions(prep, width, height)[hit]
    assert np.all(np.einsum("ij,ij->i", n, d) <= 1e-12), "a normal facing away from the camera"
    return img


def verified(prep, width=SIZE[0], height=SIZE[1], *, agree=True) -> dict:
    """``verify`` at a modest size; with ``agree``, assert 0 missed, false and wrong."""
    r = verify(prep, width, height)
    print(f"{prep.scene.name} {width}x{height}: hits {r['hits']} missed {r['missed']} "
          f"false {r['false_hits']} wrong {r['wrong_depth']} undecided {r['undecided']}")
    if agree:
        assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0), r["pixels"]
        assert r["normal_error_deg_max"] < 1e-3
    return r


def colours(img):
    """Hit pixels showing the front colour (red) and the back colour (blue)."""
    hit = img.surface_index >= 0
    red = img.rgb[..., 0] > img.rgb[..., 2]
    return hit & red, hit & ~red


def domain(surface):
    return (surface.u[0], surface.u[1], surface.v[0], surface.v[1])


def compare(surface, origins, dirs, tmin=0.0, tmax=math.inf, tree=None):
    """The fast tracer's and the certified reference's answers for the rays."""
    o = np.array(np.broadcast_to(np.asarray(origins, float), np.shape(dirs)))
    d = np.array(dirs, dtype=float)
    tree = tree or build_tree(surface)
    k = surface.kernels()
    hits, counts = trace(tree, k, o, d, tmin, tmax)
    ref = reference_trace(k, tree.params, domain(surface), o, d, tmin, tmax)
    status = np.bincount(ref.status, minlength=3)
    print(f"{surface.name}: {len(d)} rays, reference hit {status[HIT]} miss {status[MISS]} "
          f"undecided {status[UNDECIDED]}; tracer hits {np.isfinite(hits[:, 0]).sum()}")
    return hits, counts, ref


def assert_consistent(hits, ref, size, slack=1e-9):
    """The fast answer never contradicts what the reference proved: a certified hit is found
    within its t enclosure (``slack`` times the size), a certified miss is a miss, and an
    undecided ray's proven bounds hold (no hit before t_lo; a hit at or before a finite
    t_hi)."""
    t = hits[:, 0]
    assert not np.any(np.isnan(t))
    tol = slack * size
    for i in range(len(t)):
        lo, hi = ref.t_lo[i], ref.t_hi[i]
        if ref.status[i] == HIT:
            assert lo - tol <= t[i] <= hi + tol, f"ray {i}: t = {t[i]!r}, certified [{lo}, {hi}]"
        elif ref.status[i] == MISS:
            assert not np.isfinite(t[i]), f"ray {i}: false hit at t = {t[i]!r}"
        else:
            assert t[i] >= lo - tol, f"ray {i}: t = {t[i]!r} before the proven t_lo = {lo!r}"
            if hi < math.inf:
                assert t[i] <= hi + tol, f"ray {i}: t = {t[i]!r}, a hit is proven by {hi!r}"


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def sphere_depth(o, d, centre=(0.0, 0.0, 0.0)):
    """Exact nearest t of the rays o + t d (unit d) with the unit sphere; inf for a miss."""
    oc = np.asarray(o, float) - centre
    od = d @ oc
    disc = od**2 - oc @ oc + 1.0
    root = np.sqrt(np.maximum(disc, 0.0))
    near = -od - root
    t = np.where(near > 0, near, -od + root)
    return np.where(disc >= 0, t, np.inf), disc


def on_surface(surface, hits, o, d, tol):
    """Whether each hit's point o + t d is the surface's point at the hit's (u, v)."""
    p = np.asarray(o) + hits[:, :1] * np.asarray(d)
    s, _, _ = surface.evaluate(hits[:, 1], hits[:, 2])
    return np.max(np.abs(p - s), axis=1) <= tol


@pytest.fixture(scope="module")
def sphere():
    s = load_surface("sphere")
    return s, build_tree(s)


# -- the sample surfaces' hard spots -----------------------------------------------------

def test_cycloid_folds_agree_with_the_reference():
    """Folds (Fig. 9 of the paper): along sin u = 1 and sin v = 1 the sheet turns back in a
    sharp crease where s_u or s_v vanishes. The default view shows the folds (hit points
    within 0.05 of the creases x = pi/2 + 2 pi k), every primary ray agrees with the
    reference (0 missed, 0 false, 0 wrong depth) and a failed Newton run is retried, never
    silently dropped."""
    prep = prepare(load_scene("cycloid"))
    img = rendered(prep, 64, 48)
    hit = img.surface_index >= 0
    x = prep.camera.position[0] + img.depth[hit] * directions(prep, 64, 48)[hit][:, 0]
    assert np.any(np.abs((x - math.pi / 2 + math.pi) % TWO_PI - math.pi) < 0.05)
    st = img.stats
    assert st["newton_failures"] == 0 or st["retries"] > 0
    assert not any(prep.trees[0].limits.values())
    verified(prep, 64, 48)


def test_rain_drop_tip_where_the_normal_vanishes():
    """The rain drop's tip (v = 0, z = 1) is a cusp where s_u and s_v both vanish. Seen from
    beside the tip, the picture has no NaN pixel and a unit normal on every hit (shading falls
    back where s_u x s_v is 0); verify: 0 missed, 0 false, 0 wrong. Rays aimed exactly at the
    tip from several directions hit it at t = 3 (the reference cannot decide them: J is
    singular there)."""
    drop = load_surface("raindrop")
    prep = prepare(scene(drop, Camera((0.3, -0.4, 1.5), (0.0, 0.0, 1.0), (0, 0, 1), 30.0)))
    img = rendered(prep)
    assert (img.surface_index >= 0).sum() > 100
    verified(prep)
    d = unit([[0, 0, -1], [0.3, 0, -1], [0, 0.5, -1], [1, 1, -1], [1, 0, -0.2]])
    tip = np.array([0.0, 0.0, 1.0])
    hits, _, ref = compare(drop, tip - 3 * d, d, tree=prep.trees[0])
    np.testing.assert_allclose(hits[:, 0], 3.0, atol=1e-9)
    assert_consistent(hits, ref, 2.0)


def test_sphere_poles_depth_is_exact():
    """The sphere's poles v = 0 and v = pi are whole parameter lines collapsed to a point
    (s_u = 0). Looking down at the north pole the picture is the disc with exact depth
    (|error| < 1e-9 against |o + t d| = 1) and verify shows 0 missed, 0 false, 0 wrong. Rays
    through either pole at an angle hit it at t = 3 exactly; a ray tangent at the pole (a
    double root) hits within 1e-5 of t = 3."""
    s = load_surface("sphere")
    cam = Camera((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), (0, 1, 0), 30.0)
    prep = prepare(scene(s, cam))
    img = rendered(prep)
    d = directions(prep, *SIZE)
    exact, disc = sphere_depth(cam.position, d)
    hit = np.isfinite(img.depth)
    assert np.all(hit[disc > 1e-6]) and not np.any(hit[disc < -1e-6])
    assert np.max(np.abs(img.depth[hit] - exact[hit])) < 1e-9
    verified(prep)
    slanted = unit([[0.3, 0, -1], [0, 0.5, -1], [1, 1, -1], [-0.2, 0.1, -1]])
    for pole, dirs in (((0, 0, 1), slanted), ((0, 0, -1), -slanted)):
        hits, _, ref = compare(s, np.asarray(pole, float) - 3 * dirs, dirs,
                               tree=prep.trees[0])
        np.testing.assert_allclose(hits[:, 0], 3.0, atol=1e-9)
        assert_consistent(hits, ref, 2.0)
    # straight up the axis through the south pole: t = 3 as well. (The reference, which
    # takes the domain [0, pi] as the doubles given, finds a pinhole of radius 1.2e-16
    # there — sin(pi_double) != 0 — and proves nothing before the north pole, t_lo = 5.)
    hits, _ = trace(prep.trees[0], s.kernels(), [[0, 0, -4.0]], [[0, 0, 1.0]])
    assert hits[0, 0] == pytest.approx(3.0, abs=1e-9)
    tangent = unit([[1, 0, 0], [1, 1, 0]])
    hits, _, ref = compare(s, np.array([0, 0, 1.0]) - 3 * tangent, tangent, tree=prep.trees[0])
    np.testing.assert_allclose(hits[:, 0], 3.0, atol=1e-5)
    assert_consistent(hits, ref, 2.0, slack=1e-5)


def test_a_ray_along_the_axis_hits_the_sphere_pole(sphere):
    """A ray straight down the z-axis meets the sphere first at its north pole: t = 3 from
    (0, 0, 4), also as the centre pixel of a 49x37 image from a camera on the axis."""
    s, tree = sphere
    hits, _ = trace(tree, s.kernels(), [[0, 0, 4.0], [1e-9, 0, 4.0]], [[0, 0, -1.0]] * 2)
    np.testing.assert_allclose(hits[:, 0], 3.0, atol=1e-9)
    prep = prepare(scene(s, Camera((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), (0, 1, 0), 30.0)))
    img = rendered(prep, 49, 37)
    assert img.depth[18, 24] == pytest.approx(3.0, abs=1e-9)


def test_whitney_umbrella_pinch_point_and_self_intersection_line():
    """Whitney's umbrella: the sheets cross along the positive z-axis, which ends in the
    pinch point at the origin (s_v = 0, the normal has no limit). A close view of the pinch
    point and a view across the self-intersection line both agree with the reference (0
    missed, 0 false, 0 wrong depth, no NaN pixel). Rays crossing the line hit it where the
    reference says (t = 2 for the ones aimed at it horizontally). A ray along the line lies
    in the surface: every t in [2, 3] is a hit; the tracer returns one of them, on the
    surface, and the reference cannot decide which is nearest (undecided, not judged)."""
    w = load_surface("whitney")
    prep = prepare(scene(w, Camera((0.6, -1.0, 0.5), (0.0, 0.0, 0.0), (0, 0, 1), 20.0)))
    rendered(prep)
    verified(prep)
    across = with_camera(prep, Camera((1.5, -0.1, 0.5), (0.0, 0.0, 0.5), (0, 0, 1), 30.0))
    rendered(across)
    verified(across)
    d = unit([[1, 0, 0], [0, 1, 0], [1, 1, 0], [1, 0, 1e-3], [0, 1, 0.3]])
    point = np.array([0.0, 0.0, 0.25])
    hits, _, ref = compare(w, point - 2 * d, d, tree=prep.trees[0])
    assert np.all(ref.status == HIT)
    np.testing.assert_allclose(hits[:4, 0], 2.0, atol=1e-9)
    assert_consistent(hits, ref, 2.0)
    o, down = np.array([[0.0, 0.0, 3.0]]), np.array([[0.0, 0.0, -1.0]])
    hits, _, ref = compare(w, o, down, tree=prep.trees[0])
    assert 2.0 - 1e-12 <= hits[0, 0] <= 3.0 + 1e-12
    assert on_surface(w, hits, o, down, 1e-9).all()
    assert ref.status[0] == UNDECIDED and ref.t_lo[0] <= 2.0 + 1e-12


@pytest.mark.parametrize(("name", "point"), [
    ("whitney", (0.0, 0.0, 0.0)),
    ("steiner", (1.0, 0.0, 0.0)),
    ("steiner", (0.0, -1.0, 0.0)),
    ("steiner", (0.0, 0.0, 1.0)),
])
def test_rays_through_a_pinch_point(name, point):
    """Rays aimed exactly at a pinch point (Whitney's umbrella at the origin; three of the six
    of Steiner's Roman surface), from five directions: none crashes or gives NaN, the pinch
    point is on the surface 3 away, so the hit is at t <= 3, and nothing the reference proved
    is contradicted (most such rays are undecided: J is singular at a pinch point). One of
    them (towards (1, 0, 0)) happens to touch a sheet tangentially first (n . d = 3e-6): a
    double root, whose t the tracer knows within 1e-5."""
    s = load_surface(name)
    d = unit([[0.1, 0.2, -1], [0.3, -1, 0.1], [-1, 0.2, 0.4], [1, 1, 1], [0.5, -0.7, -0.2]])
    hits, _, ref = compare(s, np.asarray(point) - 3 * d, d)
    assert np.all(np.isfinite(hits[:, 0])) and np.all(hits[:, 0] <= 3.0 + 1e-9)
    assert_consistent(hits, ref, 2.0, slack=1e-5)


def test_steiner_roman_surface_self_intersections_and_pinch_points():
    """Steiner's Roman surface: three double segments along the axes meet in a triple point
    and end in six pinch points. The default view and a close view of the pinch point
    (1, 0, 0) agree with the reference (0 missed, 0 false, 0 wrong depth, no NaN)."""
    prep = prepare(load_scene("steiner"))
    rendered(prep)
    verified(prep)
    close = with_camera(prep, Camera((1.6, -0.5, 0.4), (1.0, 0.0, 0.0), (0, 0, 1), 30.0))
    img = rendered(close)
    assert (img.surface_index >= 0).sum() > 300
    verified(close)


def test_boy_surface_is_one_sided_and_agrees_with_the_reference():
    """Boy's surface: an immersion of the projective plane with three self-intersection
    curves and a triple point. One-sided: the default view shows both the front (red) and the
    back (blue) colour; verify shows 0 missed, 0 false, 0 wrong depth."""
    boy = load_surface("boy")
    prep = prepare(scene(boy, boy.camera, color=RED, back_color=BLUE))
    img = rendered(prep)
    front, back = colours(img)
    assert front.sum() > 50 and back.sum() > 50
    verified(prep)


def test_klein_bottle_is_one_sided_and_agrees_with_the_reference():
    """The Klein bottle (the 'bottle' immersion): its neck passes through the wall along a
    circle of self-intersection, and s(0, v) = s(pi, pi - v) with opposite normals. Seen from
    below, where the seam circle lies, both colours show, and verify (at 32x24: the reference
    costs about 7 ms per ray of this surface) shows 0 missed, 0 false, 0 wrong depth."""
    k = load_surface("klein")
    prep = prepare(scene(k, Camera((0.5, -2.0, -2.5), (0.0, 0.0, 0.3), (0, 0, 1), 35.0),
                         color=RED, back_color=BLUE))
    img = rendered(prep)
    front, back = colours(img)
    assert front.sum() > 50 and back.sum() > 50
    verified(prep, 32, 24)


def test_dini_surface_near_its_spike():
    """Dini's surface thins into an endless spike as v -> 0 (the domain stops at v = 0.05,
    radius 0.05). A camera framing the spike's end (v < 0.2) shows hits down to v < 0.06
    with no NaN pixel, and verify shows 0 missed, 0 false, 0 wrong depth."""
    d = load_surface("dini")
    u, v = np.meshgrid(np.linspace(0, math.pi, 40), np.linspace(0.05, 0.2, 40))
    p, _, _ = d.evaluate(u.ravel(), v.ravel())
    prep = prepare(scene(d, framing_camera(p.min(axis=0), p.max(axis=0))))
    img = rendered(prep)
    assert np.nanmin(img.uv[..., 1]) < 0.06
    verified(prep)


def test_moebius_strip_shows_both_sides_consistently():
    """The Möbius strip is one-sided: the normal flips across the seam u = 0 ~ 2 pi. Both
    colours are visible, and every hit pixel shows the front colour exactly where the ray
    meets the side that s_u x s_v points to (n . d < 0 at the hit's (u, v)): two-sided
    shading consistent with the geometry, no NaN pixel; verify 0 missed, 0 false, 0 wrong."""
    m = load_surface("mobius")
    prep = prepare(scene(m, m.camera, color=RED, back_color=BLUE))
    img = rendered(prep)
    front, back = colours(img)
    assert front.sum() > 100 and back.sum() > 100
    hit = img.surface_index >= 0
    _, su, sv = m.evaluate(img.uv[hit][:, 0], img.uv[hit][:, 1])
    facing = np.einsum("ij,ij->i", np.cross(su, sv), directions(prep, *SIZE)[hit]) < 0
    np.testing.assert_array_equal(front[hit], facing)
    verified(prep)


# -- rays --------------------------------------------------------------------------------

def torus_rays_inside_the_tangent(offset):
    """Rays 2 long tangent to the torus at 40 random points, moved ``offset`` into it."""
    t = load_surface("torus")
    rng = np.random.default_rng(7)
    u, v = rng.uniform(0, TWO_PI, 40), rng.uniform(0, TWO_PI, 40)
    p, su, sv = t.evaluate(u, v)
    a = rng.uniform(0, math.pi, 40)[:, None]
    tangent = np.cos(a) * unit(su) + np.sin(a) * unit(sv)
    return t, p - offset * unit(np.cross(su, sv)) - 2.0 * tangent, tangent


def test_rays_grazing_the_torus():
    """Grazing rays at the torus's silhouettes. Edge-on (camera in the torus's plane) every
    ray of the top and bottom silhouettes is nearly tangent: verify 0 missed, 0 false, 0
    wrong depth. Single rays tangent at 40 random points, moved 1e-6 or 1e-9 off the tangent
    line into the torus (they meet the tube twice close together) or out of it (most miss
    it), agree with the reference: certified misses are missed and certified hits found.
    The depth of a near-double root is known only to the residual tolerance (1e-12 of the
    size) over the angle between ray and surface: within 1.3e-9 of the size at 1e-6 inside
    (see the test below), 4e-8 at 1e-9 inside. Exactly tangent rays (offset 0) hit
    within 1e-5 of the double root."""
    t = load_surface("torus")
    prep = prepare(scene(t, Camera((0.0, -4.0, 0.0), (0.0, 0.0, 0.0), (0, 0, 1), 30.0)))
    rendered(prep, 64, 48)
    verified(prep, 64, 48)
    for offset, slack, n in ((-1e-6, 1e-9, 40), (1e-6, 2e-9, 40), (-1e-9, 1e-9, 40),
                             (1e-9, 1e-7, 40), (0.0, 1e-5, 10)):
        # (exactly tangent rays exhaust the reference's box budget: 10 of them)
        _, o, d = torus_rays_inside_the_tangent(offset)
        hits, _, ref = compare(t, o[:n], d[:n], tree=prep.trees[0])
        assert_consistent(hits, ref, 2.8, slack=slack)


def test_rays_just_inside_a_torus_tangent_get_the_depth_verify_demands():
    """Rays 1e-6 inside the tangent line at 40 random points of the torus meet it twice close
    together: the tracer's depth lies within verify's tolerance (1e-9 of the size) of the
    certified enclosure of the nearer root."""
    t, o, d = torus_rays_inside_the_tangent(1e-6)
    hits, _, ref = compare(t, o, d)
    assert np.all(ref.status == HIT)
    assert_consistent(hits, ref, 2.8)


def test_rays_tangent_to_a_cycloid_fold():
    """The cycloid lies below the plane z = 0 and touches it along its folds. Rays in planes
    z = h crossing the fold u = pi/2 at right angles: above (h > 0) they provably miss and
    the tracer misses; below (h = -1e-9 .. -1e-3) they provably hit and the tracer finds the
    certified t; in the plane (h = 0) the ray touches the crease and the tracer hits it
    there (t = pi/2 + 1). Rays through a fold point (7.85, 5, 0) in other directions, some
    tilted by 1e-4, hit it at t = 3 (the reference cannot decide them)."""
    c = load_surface("cycloid")
    tree = build_tree(c)
    hs = np.array([1e-3, 1e-9, 0.0, -1e-9, -1e-6, -1e-3])
    o = np.array([[-1.0, y, h] for y in (3.3, 7.1) for h in hs])
    d = np.tile([1.0, 0.0, 0.0], (len(o), 1))
    hits, _, ref = compare(c, o, d, tree=tree)
    above = o[:, 2] > 0
    assert np.all(ref.status[above] == MISS) and np.all(ref.status[o[:, 2] < 0] == HIT)
    assert_consistent(hits, ref, 20.0)
    np.testing.assert_allclose(hits[o[:, 2] == 0, 0], math.pi / 2 + 1.0, atol=1e-9)
    fold = np.array([math.pi / 2 + TWO_PI, 5.0, 0.0])
    d = unit([[1, 0.3, 0], [1, 0, 1e-4], [1, 0, -1e-4], [0.2, 1, 0], [1, 0, -0.05]])
    hits, _, ref = compare(c, fold - 3 * d, d, tree=tree)
    np.testing.assert_allclose(hits[:, 0], 3.0, atol=1e-9)
    assert_consistent(hits, ref, 20.0)


def test_secondary_rays_from_a_convex_sphere_never_hit_their_origin():
    """Shadow and reflection rays start on the surface (at SECONDARY_TMIN times the scene's
    size). On a convex sphere with a mirror and a shadow-casting light beside the camera no
    secondary ray can meet the sphere again, so the statistics show exactly one reflection
    ray per hit and one shadow ray per hit facing the light, the reflections all show the
    background (colour = (1 - m) local + m background), and the shadowed picture equals the
    unshadowed one: no self-shadowing acne on the lit side."""
    s = load_surface("sphere")
    cam = Camera((0.0, -5.0, 0.0), (0.0, 0.0, 0.0), (0, 0, 1), 40.0)
    light = (0.5, -6.0, 0.5)
    plain = render(prepare(scene(s, cam, [Light(light, 1.0, False)])), 64, 48)
    shadowed = rendered(prepare(scene(s, cam, [Light(light, 1.0, True)])), 64, 48)
    both = prepare(scene(s, cam, [Light(light, 1.0, True)], mirror=0.5))
    mirrored = rendered(both, 64, 48)
    hit = plain.surface_index >= 0
    d = directions(both, 64, 48)
    p = np.asarray(cam.position) + plain.depth[hit][:, None] * d[hit]
    facing = np.einsum("ij,ij->i", plain.normal[hit], unit(np.asarray(light) - p)) > 0
    st = mirrored.stats
    assert st["hits"] == hit.sum() > 400
    assert st["reflection_rays"] == st["hits"]
    assert st["shadow_rays"] == shadowed.stats["shadow_rays"] == facing.sum()
    assert st["effects"] == ["shading", "shadows", "reflections"]
    np.testing.assert_array_equal(shadowed.rgb, plain.rgb)
    background = np.asarray(both.scene.render.background)
    np.testing.assert_allclose(mirrored.rgb[hit], 0.5 * plain.rgb[hit] + 0.5 * background,
                               atol=1e-12)


def test_secondary_rays_of_a_torus_agree_with_the_reference():
    """On the torus (not convex) reflection rays do meet the surface again and shadows fall
    on it. With a mirror torus and a low light that casts shadows, the reflection and shadow
    rays of the primary hits, rebuilt from the image, agree with the certified reference
    started at the same tmin (0 missed, 0 false); no secondary hit lies near its origin
    (t > 1e-3: no acne); the statistics count one reflection ray per primary hit plus one per
    reflection ray that hits (max_bounces = 2)."""
    t = load_surface("torus")
    light = np.array([3.0, -1.0, 0.3])
    sc = scene(t, t.camera, [Light(tuple(light), 1.0, True)], mirror=0.5)
    prep = prepare(sc)
    img = rendered(prep, 64, 48)
    hit = img.surface_index >= 0
    d = directions(prep, 64, 48)[hit]
    p = np.asarray(prep.camera.position) + img.depth[hit][:, None] * d
    n = img.normal[hit]
    tmin = SECONDARY_TMIN * prep.size
    r = d - 2.0 * np.einsum("ij,ij->i", d, n)[:, None] * n
    hits, _, ref = compare(t, p, r, tmin, tree=prep.trees[0])
    assert_consistent(hits, ref, prep.size)
    again = np.isfinite(hits[:, 0])
    assert 20 < again.sum() == (ref.status == HIT).sum()
    assert hits[again, 0].min() > 1e-3
    assert img.stats["reflection_rays"] == hit.sum() + again.sum()
    to = light - p
    dist = np.linalg.norm(to, axis=1)
    lit = np.einsum("ij,ij->i", n, to) > 0
    hits, _, ref = compare(t, p[lit], to[lit] / dist[lit, None], tmin, dist[lit] * (1 - 1e-9),
                           tree=prep.trees[0])
    assert_consistent(hits, ref, prep.size)
    blocked = np.isfinite(hits[:, 0])
    assert 100 < blocked.sum() < lit.sum()
    assert hits[blocked, 0].min() > 1e-3


def test_a_ray_leaving_the_surface_finds_the_re_hit_in_its_own_part():
    """A ray leaving the torus at (u, v) = (0.8515, 0.1179) 3 degrees into the tube meets it
    again at t = 0.0474 (certified), in the same leaf of the tree: the tracer, started at
    tmin = SECONDARY_TMIN times the size as render does, must find that hit."""
    t = load_surface("torus")
    o = [[0.9205640052322129, 1.0510912856134957, 0.04705539782039289]]
    d = [[0.34258748127417243, -0.22640555879424595, -0.9117973133439711]]
    tmin = 4.0290306753191715e-07          # SECONDARY_TMIN times the torus scene's size
    hits, _, ref = compare(t, o, d, tmin)
    assert ref.status[0] == HIT and ref.t_lo[0] == pytest.approx(0.0474072197759, abs=1e-12)
    assert_consistent(hits, ref, 2.8)


def test_camera_inside_a_closed_sphere_sees_the_inside_everywhere():
    """A camera at the centre of the unit sphere: every pixel hits, at depth 1 (within
    1e-9), and every pixel shows the same side — the inner one, the side the outside view
    never shows; verify 0 missed, 0 false, 0 wrong. Off the centre every pixel still hits,
    at the exact depth of |o + t d| = 1 (the far root: the ray starts inside)."""
    s = load_surface("sphere")
    outside = rendered(prepare(scene(s, Camera((0.0, -5.0, 0.0), (0, 0, 0), (0, 0, 1), 30.0),
                                     color=RED, back_color=BLUE)))
    out_front, out_back = colours(outside)
    assert out_front.sum() > 400 and out_back.sum() == 0     # the sample faces outward
    prep = prepare(scene(s, Camera((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0, 0, 1), 90.0),
                         color=RED, back_color=BLUE))
    img = rendered(prep)
    assert np.all(img.surface_index == 0)
    np.testing.assert_allclose(img.depth, 1.0, atol=1e-9)
    _, back = colours(img)
    assert np.all(back)
    verified(prep)
    cam = Camera((0.2, -0.3, 0.1), (0.0, 0.0, 1.0), (0, 1, 0), 100.0)
    off = with_camera(prep, cam)
    img = rendered(off)
    exact, _ = sphere_depth(cam.position, directions(off, *SIZE))
    assert np.all(img.surface_index == 0)
    assert np.max(np.abs(img.depth - exact)) < 1e-9
    verified(off)


# -- scales ------------------------------------------------------------------------------

def moved(camera, scale=1.0, offset=(0.0, 0.0, 0.0)) -> Camera:
    """The camera of a scene scaled by ``scale`` about the origin, then moved by offset."""
    return Camera(tuple(scale * np.asarray(camera.position) + offset),
                  tuple(scale * np.asarray(camera.look_at) + offset), camera.up, camera.fov)


@pytest.fixture(scope="module")
def unit_torus():
    """The torus at scale 1 through its own camera, 64x48: the picture the others match."""
    t = load_surface("torus")
    light = Light((0.5, -3.0, 3.0), 1.0, True)
    img = rendered(prepare(scene(t, t.camera, [light])), 64, 48)
    return t.camera, light, img


def assert_same_picture(a, b, scale=1.0, depth_rtol=1e-9, rgb_atol=1e-6):
    """Hit masks equal up to 3 pixels; depths (divided by scale) and colours alike."""
    ha, hb = a.surface_index >= 0, b.surface_index >= 0
    assert (ha != hb).sum() <= 3
    both = ha & hb
    np.testing.assert_allclose(b.depth[both] / scale, a.depth[both], rtol=depth_rtol)
    assert np.max(np.abs(a.rgb[both] - b.rgb[both])) < rgb_atol


@pytest.mark.parametrize("k", [1e-6, 1e6])
def test_torus_scaled_by_1e6_and_1e_minus_6(unit_torus, k):
    """The torus's formulas multiplied by k, camera and light scaled alike: the tree is the
    same shape (tolerances are relative to the surface's size), verify shows 0 missed, 0
    false, 0 wrong depth, and the picture equals the unscaled one (masks up to 3 pixels,
    depth / k within 1e-9, colours within 1e-6)."""
    cam, light, base = unit_torus
    s = Surface.from_formulas(*(f"{k!r}*{f}" for f in TORUS), u=(0, TWO_PI), v=(0, TWO_PI),
                              name=f"torus scaled by {k:g}")
    lit = Light(tuple(k * np.asarray(light.position)), light.intensity, light.shadows)
    prep = prepare(scene(s, moved(cam, k), [lit]))
    img = rendered(prep, 64, 48)
    assert_same_picture(base, img, k)
    verified(prep, 64, 48)


def test_torus_translated_far_from_the_origin(unit_torus):
    """The torus placed at translate = (1e6, 0, 0), camera and shadow-casting light moved
    along: shading and shadow rays start from world points near 1e6 (rounded to 1e-10, far
    below the secondary rays' tmin), so the picture equals the one at the origin and verify
    shows 0 missed, 0 false, 0 wrong depth."""
    cam, light, base = unit_torus
    far = (1e6, 0.0, 0.0)
    lit = Light(tuple(np.add(light.position, far)), light.intensity, light.shadows)
    prep = prepare(scene(load_surface("torus"), moved(cam, 1.0, far), [lit], translate=far))
    img = rendered(prep, 64, 48)
    assert_same_picture(base, img)
    assert img.stats["shadow_rays"] > 0
    verified(prep, 64, 48)


def offset_torus():
    """The torus with 1e6 added to its x formula, and its camera moved along."""
    s = Surface.from_formulas(f"1e6 + {TORUS[0]}", *TORUS[1:], u=(0, TWO_PI), v=(0, TWO_PI),
                              name="torus at x + 1e6")
    t = load_surface("torus")
    return prepare(scene(s, moved(t.camera, 1.0, (1e6, 0.0, 0.0))))


def test_formula_offset_by_1e6_shows_the_same_picture():
    """A torus whose x formula adds 1e6 (the camera moved along): the picture matches the
    one at the origin — same hit mask up to 3 pixels, depths within 1e-4 (relative 1e-5 of
    the torus's size; see the test below), no NaN pixel."""
    t = load_surface("torus")
    base = rendered(prepare(scene(t, t.camera)), 64, 48)
    img = rendered(offset_torus(), 64, 48)
    assert_same_picture(base, img, depth_rtol=1e-4, rgb_atol=1e-3)


def test_formula_offset_by_1e6_agrees_with_the_reference():
    """The torus whose x formula adds 1e6: verify shows 0 missed, 0 false, 0 wrong depth,
    as for the same torus at the origin."""
    verified(offset_torus(), 64, 48)


# -- formulas ----------------------------------------------------------------------------

def test_division_by_zero_inside_the_domain():
    """x = 1/u with u in [-1, 1] crossing 0: the two branches of the hyperbola x z = 1 swept
    along y, unbounded near u = 0. What the user sees: both branches (hits with u < 0 and u >
    0), no NaN pixel, and the limit reported: the parts along u = 0 stay unbounded and stop
    at singular_width (Tree.limits and a warning naming it), no other limit. Verify: 0
    missed, 0 false, 0 wrong depth; rays the reference cannot decide near the singular line
    are counted as undecided. Framed automatically, the camera stays finite (it frames the
    parts found, |x| up to about 1e3, so the picture is small: give a camera)."""
    s = Surface.from_formulas("1/u", "v", "u", u=(-1, 1), v=(-1, 1), name="x = 1/u")
    auto = prepare(scene(s, None))
    assert np.all(np.isfinite(auto.camera.position))
    assert np.linalg.norm(np.subtract(auto.camera.position, auto.camera.look_at)) > 1.0
    prep = with_camera(auto, Camera((0.0, -6.0, 0.0), (0.0, 0.0, 0.0), (0, 0, 1), 40.0))
    tree = prep.trees[0]
    assert tree.limits["singular_width"] > 0
    assert sum(tree.limits.values()) == tree.limits["singular_width"]
    assert any("singular_width" in w for w in tree.limit_warnings())
    img = rendered(prep, *SINGULAR_SIZE)
    u = img.uv[..., 0][img.surface_index >= 0]
    assert np.any(u < 0) and np.any(u > 0)
    verified(prep, *SINGULAR_SIZE)


def test_sqrt_at_the_domain_edge():
    """sqrt(u) with u in [0, 1]: the paraboloid z = x^2 + y^2 in polar form, whose s_u is
    infinite at the apex u = 0 (the edge of the domain). The parts at the edge stop at
    singular_width (reported). Seen from below, the apex in view: no NaN, unit normals,
    verify 0 missed, 0 false, 0 wrong depth."""
    s = Surface.from_formulas("sqrt(u)*cos(v)", "sqrt(u)*sin(v)", "u", u=(0, 1),
                              v=(0, TWO_PI), name="sqrt paraboloid")
    prep = prepare(scene(s, Camera((0.2, -0.3, -2.0), (0.0, 0.0, 0.2), (0, 0, 1), 40.0)))
    assert prep.trees[0].limits["singular_width"] > 0 and prep.trees[0].limit_warnings()
    img = rendered(prep)
    assert np.nanmin(img.uv[..., 0]) < 0.01
    verified(prep)


def test_log_at_the_domain_edge():
    """z = 0.2*log(u) with u in [0, 1]: the sheet falls to -infinity at the domain's edge
    u = 0. The parts there stay unbounded (singular_width reported); the picture has no NaN
    pixel and verify shows 0 missed, 0 false, 0 wrong depth."""
    s = Surface.from_formulas("u", "v", "0.2*log(u)", u=(0, 1), v=(0, 1), name="log sheet")
    prep = prepare(scene(s, Camera((0.5, -3.0, 1.0), (0.5, 0.5, -0.3), (0, 0, 1), 40.0)))
    assert prep.trees[0].limits["singular_width"] > 0
    rendered(prep, *SINGULAR_SIZE)
    verified(prep, *SINGULAR_SIZE)


def test_huge_derivatives():
    """x = exp(10 u): a cone whose size grows by e^10 = 22026 along u, so s_u = 10 s spans
    10 .. 2.2e5 over the domain. Framed automatically: no limit hit, no NaN, verify 0
    missed, 0 false, 0 wrong depth."""
    s = Surface.from_formulas("exp(10*u)", "exp(10*u)*cos(4*v)", "exp(10*u)*sin(4*v)",
                              u=(0, 1), v=(0, 1), name="exp(10 u) cone")
    prep = prepare(scene(s, None))
    assert not any(prep.trees[0].limits.values())
    img = rendered(prep)
    assert (img.surface_index >= 0).sum() > 50
    verified(prep)


def test_a_constant_coordinate_gives_a_plane():
    """z = 2 (a constant): the plane square [-1, 1]^2 at height 2, one flat part. Seen
    obliquely and at a grazing 6 degrees, the hits are exactly the rays that meet the
    square (away from its edges) at t = (2 - o_z) / d_z (error < 1e-12); verify 0 missed, 0
    false, 0 wrong depth. From a camera in the plane (the centre row of an odd-sized image
    lies in it) only rays lying in the plane may hit — at a true point of the square, as
    every point of such a ray's path in the square is one — nothing is NaN; the reference
    leaves that row undecided."""
    s = Surface.from_formulas("u", "v", "2", u=(-1, 1), v=(-1, 1), name="plane z = 2")
    prep = prepare(scene(s, Camera((0.3, -3.0, 3.5), (0.0, 0.0, 2.0), (0, 0, 1), 40.0)))
    for cam in (prep.camera, Camera((0.0, -3.0, 2.3), (0.0, 0.0, 2.0), (0, 0, 1), 20.0)):
        view = with_camera(prep, cam)
        img = rendered(view)
        d = directions(view, *SIZE)
        o = np.asarray(cam.position)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (2.0 - o[2]) / d[..., 2]
        q = o + t[..., None] * d
        inside = (t > 0) & np.all(np.abs(q[..., :2]) < 1 - 1e-9, axis=-1)
        outside = ~(t > 0) | np.any(np.abs(q[..., :2]) > 1 + 1e-9, axis=-1)
        hit = img.surface_index >= 0
        assert inside.sum() > 100 and np.all(hit[inside]) and not np.any(hit[outside])
        assert np.max(np.abs(img.depth[hit] - t[hit])) < 1e-12
        verified(view)
    edge_on = with_camera(prep, Camera((0.0, -3.0, 2.0), (0.0, 0.0, 2.0), (0, 0, 1), 30.0))
    img = rendered(edge_on, 48, 37)
    hit = img.surface_index >= 0
    assert not np.any(np.delete(hit, 18, axis=0))      # only rays lying in the plane
    d = directions(edge_on, 48, 37)[hit]
    q = np.asarray(edge_on.camera.position) + img.depth[hit][:, None] * d
    assert np.all(np.abs(q[:, 2] - 2.0) < 1e-12) and np.all(np.abs(q[:, :2]) <= 1 + 1e-12)
    r = verified(edge_on, 48, 37)
    assert r["undecided"] <= 48


def test_a_surface_that_degenerates_to_a_curve():
    """x = u, y = u, z = 0: the whole square maps onto a segment (s_v = 0 everywhere), an
    area of zero. A picture of it shows next to nothing: only pixels whose rays pass exactly
    through the segment (here the diagonal i + j = 41 of a 48x36 image) meet it, at true
    points; none is NaN, and verify agrees (no certified hit, 0 false hits; the rays near
    the segment are undecided). A ray
    through the segment exactly may meet it: the tracer then reports the true point of the
    segment (never a point off it), and a ray beside it misses."""
    s = Surface.from_formulas("u", "u", "0", u=(-1, 1), v=(-1, 1), name="segment")
    prep = prepare(scene(s, Camera((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), (0, 1, 0), 40.0)))
    img = rendered(prep)
    # the pixel rays with i + j = 41 pass exactly through the segment: they may meet it, at
    # true points; no other pixel does
    hit = img.surface_index >= 0
    jj, ii = np.nonzero(hit)
    assert np.all(ii + jj == 41)
    d = directions(prep, *SIZE)[hit]
    q = np.asarray(prep.camera.position) + img.depth[hit][:, None] * d
    assert np.all(np.abs(q[:, 0] - q[:, 1]) < 1e-12) and np.all(np.abs(q[:, 2]) < 1e-12)
    r = verified(prep)
    assert r["hits"] == 0 and r["false_hits"] == 0
    o = np.array([[0.3, 0.3, 2.0], [0.0, 0.0, 2.0], [-0.5, -0.5, -1.0], [0.2, -3.0, 0.0],
                  [0.3, 0.31, 2.0], [2.0, 2.0, 1.0]])
    d = np.array([[0, 0, -1], [0, 0, -1], [0, 0, 1], [0, 1, 0], [0, 0, -1], [0, 0, -1.0]])
    hits, _, ref = compare(s, o, d, tree=prep.trees[0])
    assert not np.any(ref.status == HIT)
    met = np.isfinite(hits[:, 0])
    assert on_surface(s, hits[met], o[met], d[met], 1e-12).all()
    assert not met[4] and not met[5]
    assert_consistent(hits, ref, 3.0)


# -- bugs found by this suite, pinned --------------------------------------------------

@pytest.mark.parametrize("formulas", [("u", "v", "2"), ("u", "u", "0")],
                         ids=["plane", "curve"])
def test_a_flat_surface_is_framed_automatically(formulas):
    """Without a camera, a plane (z = 2) and a segment (x = y = u) get a finite camera some
    way from what it looks at; the plane is then in the picture, and verify runs and agrees."""
    s = Surface.from_formulas(*formulas, u=(-1, 1), v=(-1, 1))
    prep = prepare(scene(s, None))
    cam = prep.camera
    assert np.all(np.isfinite(cam.position))
    assert np.linalg.norm(np.subtract(cam.position, cam.look_at)) > 1.0
    img = rendered(prep)
    if formulas[2] == "2":
        assert (img.surface_index >= 0).sum() > 100
    verified(prep)


@pytest.mark.parametrize(("name", "position"), [("whitney", (0.0, 0.0, -3.0))])
def test_a_hit_where_the_normal_vanishes_has_a_unit_normal(name, position):
    """The centre pixel of a 49x37 image from a camera on the z-axis hits the Whitney
    umbrella's pinch point at t = 3; its normal in the image is a unit vector facing the
    camera, like every other hit's."""
    prep = prepare(scene(load_surface(name), Camera(position, (0.0, 0.0, 0.0), (0, 1, 0), 30)))
    img = render(prep, 49, 37)
    assert img.depth[18, 24] == pytest.approx(3.0, abs=1e-9)
    assert np.linalg.norm(img.normal[18, 24]) == pytest.approx(1.0)


def test_rain_drop_seen_along_its_axis_has_no_crack_at_the_seam():
    """Looking down the rain drop's axis at 49x37, the central row lies in the plane of the
    seam u = +-pi: the drop is closed there (every ray of the silhouette's interior hits) and
    verify shows 0 missed, 0 false, 0 wrong depth."""
    prep = prepare(scene(load_surface("raindrop"), Camera((0.0, 0.0, 4.0), (0.0, 0.0, 0.0),
                                                          (0, 1, 0), 30.0)))
    img = rendered(prep, 49, 37)
    assert np.all(img.surface_index[18, 15:34] >= 0)
    verified(prep, 49, 37)


# -- undefined regions, overflow, infinite derivatives at edges (issue 11) ---------------
# The surface is s(u, v) on the set D where every operation of its formulas is defined
# (README, "What you can rely on"). Graphs z = f(u, v) over x = u, y = v make D visible:
# a ray straight down at (x0, y0) meets the surface exactly when (x0, y0) is in D, at
# t = z0 - f(x0, y0). The tracer's side of these cases is in tests/test_undefined.py.

def _pow(a, b):
    """IEEE 1788 pow: a > 0, or a = 0 < b."""
    with np.errstate(all="ignore"):
        return np.where((a > 0) | ((a == 0) & (b > 0)), np.abs(a) ** b, np.nan)


#: The issue's surfaces: (u range, v range, z formula, the same z for numpy).
ISSUE_SURFACES = [
    ((-1, 1), (-1, 1), "sqrt(u)", lambda u, v: np.sqrt(u)),
    ((-1, 1), (-1, 1), "u**v", _pow),
    ((0, 3), (-1, 1), "0.3*log(cos(u))", lambda u, v: 0.3 * np.log(np.cos(u))),
    ((0, 1), (-1, 1), "asin(2*u)", lambda u, v: np.arcsin(2 * u)),
    ((0, 10), (-1, 1), "exp(exp(u))", lambda u, v: np.exp(np.exp(u))),
    ((0, 3), (0, 3), "0.05/(u - v)", lambda u, v: 0.05 / (u - v)),
    ((0, 3), (0, 3), "0.1*tan(u)", lambda u, v: 0.1 * np.tan(u)),
]


def _family(seed: int = 11) -> list:
    """A generated family like the issue's surfaces, over [-1, 1]^2: an edge of sqrt along a
    slanted line and of acos (infinite derivatives there, undefined beyond), a region where
    log is undefined (falling to -inf at its edge), a double exponential that overflows
    doubles part of the way, a line pole and tan's poles. Coefficients drawn from a seeded
    generator, rounded to 3 digits (exact formula text)."""
    rng = np.random.default_rng(seed)
    a, b, c = (round(float(x), 3) for x in rng.uniform(0.2, 0.6, 3))
    e = round(float(rng.uniform(7.0, 9.0)), 3)
    full = (-1, 1)
    return [
        (full, full, f"{c}*sqrt(u - {a}*v - {b})", lambda u, v: c * np.sqrt(u - a * v - b)),
        (full, full, f"{c}*acos(u + {a}*v)", lambda u, v: c * np.arccos(u + a * v)),
        (full, full, f"{c}*log(1 - u*u - {b}*v)", lambda u, v: c * np.log(1 - u * u - b * v)),
        ((0, 1), full, f"exp(exp({e}*u))", lambda u, v: np.exp(np.exp(e * u))),
        (full, full, f"{c}/(u - {a}*v)", lambda u, v: c / (u - a * v)),
        (full, full, f"{0.1 * c:.4g}*tan({e / 2:.4g}*u)",
         lambda u, v: float(f"{0.1 * c:.4g}") * np.tan(float(f"{e / 2:.4g}") * u)),
    ]


FAMILY = _family()


def graph(u, v, z, f=None) -> Surface:
    """The graph x = u, y = v, z = z(u, v) over u × v."""
    return Surface.from_formulas("u", "v", z, u=u, v=v, name=f"z = {z}")


@pytest.mark.parametrize("case", ISSUE_SURFACES + FAMILY, ids=lambda c: c[2])
def test_the_reference_sees_exactly_where_the_formulas_are_defined(case):
    """Vertical rays down onto a graph at a grid of (x0, y0) (no grid point exactly on an
    edge or a pole): where z(x0, y0) is defined and finite the reference proves the hit at
    t = z0 - z (or is undecided), where it is undefined (or overflows, or lies above the
    ray's origin) it proves a miss (or is undecided); never the other way round. At most a
    quarter of the rays are undecided (those within rounding of an edge, where the
    derivatives are infinite, and of a pole)."""
    u, v, z, f = case
    s = graph(u, v, z)
    x0, y0 = np.meshgrid(np.linspace(u[0], u[1], 23)[1:-1] + 1e-3 * math.pi,
                         np.linspace(v[0], v[1], 17)[1:-1] + 1e-3 * math.e)
    x0, y0 = x0.ravel(), y0.ravel()
    z0 = 50.0
    with np.errstate(all="ignore"):
        depth = z0 - f(x0, y0)
    exists = np.isfinite(depth) & (depth >= 0)
    o = np.stack([x0, y0, np.full_like(x0, z0)], axis=1)
    ref = reference_trace(s, None, None, o, np.tile([0.0, 0.0, -1.0], (len(o), 1)))
    hit, miss = ref.status == HIT, ref.status == MISS
    assert not np.any(hit & ~exists), np.flatnonzero(hit & ~exists)
    assert not np.any(miss & exists), np.flatnonzero(miss & exists)
    tol = 1e-9 * np.maximum(1.0, np.abs(depth[hit]))
    assert np.all((ref.t_lo[hit] - tol <= depth[hit]) & (depth[hit] <= ref.t_hi[hit] + tol))
    assert (ref.status == UNDECIDED).mean() <= 0.25
    assert hit.any() and (miss.any() or exists.all())
