"""Surfaces that are undefined somewhere, overflow, or have infinite derivatives at an edge
(issue 11, "Wrong answers on valid surfaces"): the tracer, the tree and the reference agree
on what exists (README, "What you can rely on": the set D where every operation of the
formulas is defined), the automatic camera frames the finite part, values beyond float32
are reported, and a verify that could mostly not judge is not "passed".

The surfaces are the issue's and a generated family like them (:data:`FAMILY`, in
``tests/test_hard_cases.py``, where the reference's side of each is checked). The tests here
hold the whole pipeline (tree, tracer, camera) to the reference; several of them need the
tracer-side changes proposed with this file (see the docstrings) and fail without them.
"""

import json
import math
import warnings

import numpy as np
import OpenImageIO as oiio
import pytest
from paratrace.app.cli import main
from paratrace.app.images import (
    FLOAT32_CLIPPED_ATTRIBUTE,
    FLOAT32_MAX,
    Float32RangeWarning,
    read_exr,
)
from paratrace.core.camera import (
    diagonal,
    framing_box,
    framing_camera,
    tree_framing,
    tree_samples,
)
from paratrace.core.intersect import trace
from paratrace.core.reference import HIT, MISS, UNDECIDED, reference_trace
from paratrace.core.render import prepare, render
from paratrace.core.scene import Camera, Surface, load_surface
from paratrace.core.tree import build_tree
from paratrace.core.verify import UNDECIDED_SHARE, Fast, Reference, judge, verify

from .test_hard_cases import (
    FAMILY,
    ISSUE_SURFACES,
    graph,
    rendered,
    scene,
    verified,
)

#: The surfaces the whole pipeline (tree, tracer, verify) is held to here: every hostile
#: surface of test_hard_cases.py, the overflowing double exponentials included (their parts
#: beyond the doubles are empty, core.enclosure.FLAG_EMPTY, so their trees stay small).
PIPELINE = ISSUE_SURFACES + FAMILY

SIZE = (32, 24)
#: The view from above (the reference's work per ray is largest near the poles).
ABOVE = (16, 12)


def defined_at(surface, u, v):
    """Whether s and both tangents are finite at the points (u, v)."""
    with np.errstate(all="ignore"):
        s, su, sv = surface.evaluate(u, v)
    return np.all(np.isfinite(s) & np.isfinite(su) & np.isfinite(sv), axis=-1)


def auto(surface):
    """The surface prepared with the automatic camera."""
    return prepare(scene(surface, None))


# -- the tracer: no hit where a formula is undefined -------------------------------------

@pytest.mark.parametrize("case", PIPELINE, ids=lambda c: c[2])
def test_hostile_surfaces_agree_with_the_reference(case):
    """Framed automatically, the picture shows the surface (at least 1 % of the pixels hit),
    keeps the image contract (no NaN pixel, unit normals facing the camera), every hit has
    a (u, v) where all formulas and their tangents are finite, and verify finds 0 missed, 0
    false hits, 0 wrong depths. Fails without ``newton_undefined.diff`` (core/intersect.py:
    ``max()`` drops a NaN residual, so Newton "converged" at points where z is undefined:
    sqrt(u) at u < 0, asin(2u) at u > 1/2, log(cos u) beyond pi/2; with that alone, missed
    hits at those edges), without
    ``surface_scale_finite_part.diff`` (exp(exp(u)): the surface's size overflows to inf,
    Newton's tolerance with it, and every ray "converges": 1726 false hits) and without
    ``framing_finite_part.diff`` (tan u, 1/(u - v), u**v: the camera frames the spikes of
    the poles and the surface is a dot)."""
    s = graph(*case)
    prep = auto(s)
    img = rendered(prep, *SIZE)
    assert (img.surface_index >= 0).mean() >= 0.01, "the automatic camera frames nothing"
    hit = img.surface_index >= 0
    assert np.all(defined_at(s, img.uv[hit][:, 0], img.uv[hit][:, 1])), \
        "a hit where a formula is undefined"
    r = verify(prep, *SIZE)
    print(s.name, {k: r[k] for k in ("hits", "missed", "false_hits", "wrong_depth",
                                     "undecided")})
    assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0), r["pixels"]


#: The size at which issue 11 found missed hits and wrong depths on these surfaces.
ISSUE_SIZE = (64, 48)
#: The surfaces undefined over part of their domain, or overflowing: seen by the automatic
#: camera, their undecided rays are those within rounding of an edge, few enough for a
#: verdict. (The line and tan poles leave 15-38 % of the rays undecided there: a ray that
#: crosses a pole meets the surface beside it, where the reference's enclosures stay
#: unbounded. u**v's pole at u = 0, v < 0 does the same to 87 % of the rays seen from above
#: at this size. Their verify is "inconclusive", never "passed".)
UNDEFINED_REGIONS = [c for c in PIPELINE if "/(u" not in c[2] and "tan(" not in c[2]]


@pytest.mark.parametrize("case", UNDEFINED_REGIONS, ids=lambda c: c[2])
def test_undefined_regions_pass_verify_at_the_issues_size(case):
    """At the issue's 64x48 with the automatic camera: 0 missed, 0 false hits, 0 wrong
    depths, and the verdict "passed": at most UNDECIDED_SHARE of the rays undecided (the
    issue's run of u**v had 19 undecided beside 10 missed and 2 wrong)."""
    prep = auto(graph(*case))
    r = verify(prep, *ISSUE_SIZE)
    print(case[2], {k: r[k] for k in ("hits", "missed", "false_hits", "wrong_depth",
                                      "undecided")})
    assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0), r["pixels"]
    assert r["hits"] >= 0.01 * r["rays"], "the automatic camera frames nothing"
    assert r["undecided"] <= UNDECIDED_SHARE * r["rays"], r["undecided"]
    assert r["verdict"] == "passed"


def test_pow_of_a_negative_base_is_undefined_even_at_an_integer_exponent():
    """u**v is IEEE 1788 pow: no point at u < 0, also where v is an integer (C's pow(-0.5,
    1) = -0.5). Rays in the plane v = 1 straight down onto u < 0: the reference proves a
    miss, and the tracer must not hit. Fails without ``pow_point_domain.diff``
    (core/ops.py: the point kernel computed C's pow)."""
    s = Surface.from_formulas("u", "v", "u**v", u=(-1, 1), v=(0, 2), name="u**v")
    u0 = np.array([-0.75, -0.5, -0.25])
    o = np.stack([u0, np.ones(3), np.full(3, 2.0)], axis=1)
    d = np.tile([0.0, 0.0, -1.0], (3, 1))
    ref = reference_trace(s, None, None, o, d)
    assert np.all(ref.status == MISS)
    hits, _ = trace(build_tree(s), s.kernels(), o, d)
    assert not np.any(np.isfinite(hits[:, 0])), hits
    with np.errstate(all="ignore"):
        assert np.all(np.isnan(s.evaluate(u0, np.ones(3))[0][:, 2]))


def test_a_huge_domain_gives_finite_rays_and_a_picture():
    """x = u, y = v, z = u*v over +-1e300 (z overflows beyond the axes): the automatic
    camera is finite, render gives a picture with hits (the planes x ~ 0 and y ~ 0 that
    the surface looks like at its own scale), without numpy warnings, and reports the rays
    it could not settle; verify finds 0 missed, 0 false hits, 0 wrong depths and says
    "inconclusive" (the reference cannot prove a root at that scale). Failed before with a
    blank picture: the tree stopped at max_parts (1e6) with every leaf's centre
    overflowing (z = u0*v0 = inf), so no leaf had a finite Newton start and the framing box
    had no finite sample; now the parts beyond the doubles are empty (20 287 parts) and a
    leaf starts Newton where s is finite (core.tree._anchor_where_not_finite)."""
    s = Surface.from_formulas("u", "v", "u*v", u=(-1e300, 1e300), v=(-1e300, 1e300),
                              name="huge domain")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        prep = auto(s)
        assert np.all(np.isfinite(prep.camera.position)) and math.isfinite(prep.size)
        assert prep.trees[0].parts < 100_000
        img = render(prep, 24, 18)
        r = verify(prep, 24, 18)
    print({k: r[k] for k in ("hits", "missed", "false_hits", "wrong_depth", "undecided")},
          (img.surface_index >= 0).sum(), img.stats["unsettled_rays"])
    assert (img.surface_index >= 0).sum() > 0, "a blank picture"
    # (not asserted: that s is finite at every hit's (u, v). Newton's tolerance is 1e-12 of
    # the surface's size, 2.8e288 here, and its free refinement step can move v by that much
    # off the axis, to where u*v overflows: core/intersect.py, left to its owner)
    assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0), r["pixels"]
    assert r["verdict"] == "inconclusive" and not r["passed"]


def test_a_needle_1e300_long_is_framed_at_its_middle_and_verified():
    """x = 1e300*u, y = v, z = u*v on [-1, 1]^2: a ribbon 2e300 long and 2 wide. Framed
    whole it is thinner than a pixel; the automatic camera frames the stretch x in [-1, 1]
    around its middle (docs/formats.rst "Camera", the needle rule) and the tracer resolves
    it relative to that stretch, not to the ribbon's 2e300. Its rays are finite (before:
    the camera's forward vector overflowed, ``verify`` ended with "rays are not finite" and
    the ribbon's tree was 1024 singular leaves from overflowing squares in the corner
    ratio), no numpy warning, and verify finds hits and 0 missed, 0 false hits, 0 wrong
    depths (the command line's warnings: tests/test_framing.py)."""
    s = Surface.from_formulas("1e300*u", "v", "u*v", u=(-1, 1), v=(-1, 1), name="needle")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        prep = auto(s)
        assert prep.trees[0].limits["singular_width"] == 0
        r = verify(prep, 24, 18)
    assert not prep.framing.whole and diagonal(prep.framing.lo, prep.framing.hi) < 10
    assert r["hits"] > 0.1 * 24 * 18
    assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0), r["pixels"]


@pytest.mark.parametrize("case", PIPELINE, ids=lambda c: c[2])
def test_hostile_surfaces_keep_the_image_contract_and_agree_from_above(case):
    """Seen from above (a camera over the domain's centre, looking down), no NaN pixel, a
    unit normal facing the camera on every hit, and every primary ray agrees with the
    reference: 0 missed, 0 false hits, 0 wrong depths. Fails without
    ``newton_undefined.diff``: straight down onto sqrt(u) at u < 0, Newton "converged" on
    x and y alone (z NaN), a false hit for every such ray."""
    u, v, z, _ = case
    s = graph(u, v, z)
    cu, cv = 0.5 * (u[0] + u[1]), 0.5 * (v[0] + v[1])
    size = max(u[1] - u[0], v[1] - v[0])
    prep = prepare(scene(s, Camera((cu + 0.1 * size, cv - 0.2 * size, 20.0 * size),
                                   (cu, cv, 0.0), (0, 1, 0), 4.0)))
    rendered(prep, *ABOVE)
    verified(prep, *ABOVE)


# -- the automatic camera -----------------------------------------------------------------

@pytest.mark.parametrize(("formula", "domain"), [("0.1*tan(u)", (0, 3)),
                                                  ("0.05/(u - v)", (0, 3)),
                                                  ("u**v", (-1, 1))])
def test_the_framing_box_cuts_the_spikes_of_a_pole(formula, domain):
    """The box the automatic camera frames (core.camera.tree_framing) holds the surface's
    bulk and cuts the spikes of its poles: far smaller than the samples' bounding box, yet
    holding at least 90 % of the parameter area's samples; its camera is finite."""
    s = Surface.from_formulas("u", "v", formula, u=domain, v=domain, name=formula)
    tree = build_tree(s)
    p, w = tree_samples(tree)
    framing = tree_framing(tree, s.kernels())
    lo, hi = framing.lo, framing.hi
    assert not framing.whole
    ok = np.all(np.isfinite(p), axis=1)
    full = diagonal(p[ok].min(axis=0), p[ok].max(axis=0))
    assert diagonal(lo, hi) < 0.5 * full
    inside = ok & np.all((p >= lo) & (p <= hi), axis=1)
    assert w[inside].sum() >= 0.9 * w[ok].sum()
    assert np.all(np.isfinite(framing_camera(lo, hi).position))


@pytest.mark.parametrize(("formula", "domain"), [("u**v", (0, 3)), ("sqrt(u)", (-1, 1)),
                                                  ("asin(2*u)", (-1, 1))])
def test_a_bounded_surface_keeps_its_whole_box_however_steep(formula, domain):
    """u**v on [0, 3]^2 rises steeply to 27 in one corner, sqrt(u) and asin(2u) have
    infinite derivatives at an edge and no points beyond: all bounded, so the camera frames
    their whole bounding box (nothing is cut)."""
    s = Surface.from_formulas("u", "v", formula, u=domain, v=domain, name=formula)
    tree = build_tree(s)
    p, _ = tree_samples(tree)
    p = p[np.all(np.isfinite(p), axis=1)]
    framing = tree_framing(tree, s.kernels())
    assert framing.whole
    assert np.array_equal(framing.lo, p.min(axis=0)) and np.array_equal(framing.hi,
                                                                         p.max(axis=0))


@pytest.mark.parametrize("name", ["sphere", "cycloid", "seashell", "dini", "whitney"])
def test_sample_surfaces_keep_their_whole_box(name):
    """The sample surfaces are bounded: the camera frames their whole bounding box, and
    even the cut of framing_box (for unbounded surfaces) would keep it (the seashell's
    mouth reaches 4.9 median radii from its median point, the cut is at 6)."""
    s = load_surface(name)
    tree = build_tree(s)
    p, w = tree_samples(tree)
    p, w = p[np.all(np.isfinite(p), axis=1)], w[np.all(np.isfinite(p), axis=1)]
    framing = tree_framing(tree, s.kernels())
    assert framing.whole
    for lo, hi in ((framing.lo, framing.hi), framing_box(p, w)):
        assert np.array_equal(lo, p.min(axis=0)) and np.array_equal(hi, p.max(axis=0))


def test_the_automatic_camera_frames_the_finite_part():
    """Through prepare(): the scene's size is that of the finite part (a few times the
    domain), not of the spikes. Fails without ``framing_finite_part.diff``."""
    for formula in ("0.1*tan(u)", "0.05/(u - v)"):
        prep = auto(Surface.from_formulas("u", "v", formula, u=(0, 3), v=(0, 3)))
        assert prep.size < 30.0, (formula, prep.size)


# -- values beyond float32 ----------------------------------------------------------------

def test_values_beyond_float32_are_stored_as_the_largest_float32_with_a_warning(tmp_path,
                                                                                capsys):
    """An EXR of the +-1e300 domain: the hits' uv (and depths) beyond float32 are stored as
    +-FLOAT32_MAX, never inf (Z = inf only on misses, A = 1 exactly on hits), the write
    warns once naming the channels (a Python warning, or one line on stderr from the
    command line), and the file records the counts."""
    path = tmp_path / "huge.toml"
    path.write_text('name = "huge"\nx = "u"\ny = "v"\nz = "u*v"\nu = [-1e300, 1e300]\n'
                    'v = [-1e300, 1e300]\n')
    out = tmp_path / "huge.exr"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["render", str(path), "-o", str(out), "--size", "24x18", "--quiet"]) == 0
    said = [str(w.message) for w in caught if issubclass(w.category, Float32RangeWarning)]
    said += [line for line in capsys.readouterr().err.splitlines() if "float32" in line]
    assert len(said) == 1 and "uv.u" in said[0], said      # one warning (or one line)
    ch = read_exr(out)
    hit = ch["A"] > 0
    assert hit.any()
    assert np.all(np.isfinite(ch["Z"][hit])) and np.all(np.isinf(ch["Z"][~hit]))
    big = np.abs(ch["uv.u"][hit]) == FLOAT32_MAX
    assert big.any() and np.all(np.isfinite(ch["uv.u"][hit]))
    # the counts in the header: per channel, the values stored as +-FLOAT32_MAX
    inp = oiio.ImageInput.open(str(out))
    try:
        clipped = json.loads(inp.spec().getattribute(FLOAT32_CLIPPED_ATTRIBUTE))
    finally:
        inp.close()
    assert set(clipped) <= set(ch) and clipped["uv.u"] > 0
    for name, count in clipped.items():
        assert count == int(np.sum(np.abs(ch[name]) == FLOAT32_MAX)), (name, count)


# -- verify's verdict ---------------------------------------------------------------------

def _judged(status):
    """judge() of a tracer that agrees everywhere with a reference of these statuses."""
    status = np.asarray(status, np.int8)
    n = len(status)
    t = np.where(status == HIT, 1.0, np.inf)
    ref = Reference(status, np.where(status == MISS, np.inf, 1.0), t, np.zeros((n, 2)),
                    np.where(status == MISS, -1, 0), 0, 0.0)
    fast = Fast(np.where(status == HIT, 1.0, np.inf), np.zeros((n, 3)),
                np.where(status == HIT, 0, -1), np.zeros((n, 4), np.int64), 0.0)

    class Prep:
        size = 1.0

        class scene:
            surfaces = []
    return judge(Prep, fast, ref, n)


def test_a_verify_with_many_undecided_rays_is_inconclusive_not_passed():
    """No failing ray, but more than UNDECIDED_SHARE of the rays undecided: not passed, the
    verdict says inconclusive; at or below the share it passes."""
    n = 1000
    k = int(UNDECIDED_SHARE * n)
    few = _judged([UNDECIDED] * k + [HIT] * (n - k))
    many = _judged([UNDECIDED] * (k + 1) + [HIT] * (n - k - 1))
    assert few["passed"] and few["verdict"] == "passed"
    assert not many["passed"] and many["verdict"] == "inconclusive"
    assert many["undecided_share"] == pytest.approx((k + 1) / n)


def test_the_verify_command_fails_an_inconclusive_check(tmp_path, capsys):
    """A plane seen edge-on from a camera in it: the centre row of a 48x37 image lies in the
    plane, the reference cannot decide those 48 rays (2.7 % > 2 %): exit 1, verdict
    inconclusive, although nothing is missed or false."""
    path = tmp_path / "edge.toml"
    path.write_text('name = "edge-on plane"\nx = "u"\ny = "v"\nz = "2"\nu = [-1, 1]\n'
                    'v = [-1, 1]\n[camera]\nposition = [0, -3, 2]\nlook_at = [0, 0, 2]\n'
                    'up = [0, 0, 1]\nfov = 30\n')
    assert main(["verify", str(path), "--size", "48x37", "--json"]) == 1
    r = json.loads(capsys.readouterr().out)
    assert r["undecided"] > UNDECIDED_SHARE * r["rays"]
    assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0)
    assert r["verdict"] == "inconclusive" and not r["passed"]


@pytest.mark.parametrize("case", [c for c in ISSUE_SURFACES + FAMILY if "exp(exp(" in c[2]],
                         ids=lambda c: c[2])
def test_the_size_of_an_overflowing_surface_is_finite(case):
    """exp(exp(u)) reaches 3e307 and then overflows: the surface's size (which scales
    Newton's tolerance) is that of its finite part, never inf (with inf every Newton run
    "converged": 1726 false hits at 64x48)."""
    from paratrace.core.tree import surface_scale

    s = graph(*case)
    size = surface_scale(s.kernels(), s.u, s.v, np.zeros(1))
    assert math.isfinite(size) and size > 0
