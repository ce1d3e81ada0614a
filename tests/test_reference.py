"""The certified reference intersection (core/reference.py) against analytic answers.

A certified answer must never contradict the exact one: a HIT's t enclosure holds the nearest
root, a MISS has no root, and even an UNDECIDED ray's bounds hold. Exact roots come from
mpmath (sphere, plane, pole surface) and numpy.roots (torus quartic).
"""

import math

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from paratrace.core.reference import (
    HIT,
    MISS,
    REASON_BUDGET,
    UNDECIDED,
    ReferenceOptions,
    reference_intersect,
    reference_trace,
)
from paratrace.core.scene import Surface, load_surface

mpmath.mp.dps = 60


@pytest.fixture(scope="module")
def sphere():
    return load_surface("sphere")


@pytest.fixture(scope="module")
def torus():
    return load_surface("torus")


def _mp(x):
    return mpmath.mpf(float(x))


def sphere_roots(o, d):
    """Exact roots of |o + t d| = 1 (mpmath), ascending; a double root counts once."""
    o = [_mp(x) for x in o]
    d = [_mp(x) for x in d]
    a = sum(x * x for x in d)
    b = 2 * sum(x * y for x, y in zip(o, d, strict=True))
    c = sum(x * x for x in o) - 1
    return quadratic_roots(a, b, c)


def quadratic_roots(a, b, c):
    """Real roots of a t^2 + b t + c (mpmath numbers), a double root once."""
    if a == 0:
        return [] if b == 0 else [-c / b]
    disc = b * b - 4 * a * c
    if disc < 0:
        return []
    s = mpmath.sqrt(disc)
    return sorted({(-b - s) / (2 * a), (-b + s) / (2 * a)})


def on_seam_or_pole(o, d, t):
    """Whether the sphere point at t lies where the parametrisation's domain, rounded to
    doubles, may not reach it (the seam u = 0 = 2 pi, the poles v = 0, pi)."""
    p = [_mp(a) + t * _mp(b) for a, b in zip(o, d, strict=True)]
    near_seam = abs(p[1]) < 1e-9 and p[0] > 0
    near_pole = abs(p[0]) < 1e-9 and abs(p[1]) < 1e-9
    return near_seam or near_pole


def assert_consistent(h, roots, ambiguous=()):
    """``h`` (status, t_lo, t_hi) never contradicts the exact ``roots`` in range.

    Roots in ``ambiguous`` may or may not belong to the parametric surface (domain bounds
    rounded to doubles): they are not required, but a proven root must be one of ``roots``.
    """
    status, t_lo, t_hi = h
    assert status in (MISS, HIT, UNDECIDED)
    assert not (math.isnan(t_lo) or math.isnan(t_hi))
    required = [r for r in roots if not any(r == a for a in ambiguous)]
    if status == MISS:
        assert not required, f"certified miss, but the ray meets the surface at {required}"
        return
    # Every intersection lies at or after t_lo ...
    for r in required:
        assert r >= _mp(t_lo), f"root {r} before the certified lower bound {t_lo}"
    # ... and one exists at or before t_hi
    if t_hi < math.inf:
        assert any(r <= _mp(t_hi) for r in roots), f"no root <= t_hi = {t_hi}: {roots}"
    if status == HIT:
        assert any(_mp(t_lo) <= r <= _mp(t_hi) for r in roots), (t_lo, t_hi, roots)


def _hit3(h):
    return h.status, h.t_lo, h.t_hi


# -- sphere ---------------------------------------------------------------------------------
def _random_sphere_rays(rng, n):
    """Origins on a sphere of radius 5, aimed at random points of a ball of radius 1.3."""
    o = rng.normal(size=(n, 3))
    o *= 5.0 / np.linalg.norm(o, axis=1, keepdims=True)
    aim = rng.uniform(-1.3, 1.3, size=(n, 3))
    d = aim - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o, d


def test_sphere_random_rays_enclose_the_exact_nearest_root_narrowly(sphere):
    rng = np.random.default_rng(1)
    o, d = _random_sphere_rays(rng, 400)
    r = reference_trace(sphere, None, None, o, d)
    assert r.status.dtype == np.int8 and r.status.shape == (400,)
    hits = 0
    for k in range(400):
        roots = [t for t in sphere_roots(o[k], d[k]) if t >= 0]
        ambiguous = [t for t in roots if on_seam_or_pole(o[k], d[k], t)]
        assert_consistent((r.status[k], r.t_lo[k], r.t_hi[k]), roots, ambiguous)
        if r.status[k] == HIT:
            hits += 1
            assert r.t_hi[k] - r.t_lo[k] <= 1e-9
            assert _mp(r.t_lo[k]) <= roots[0] <= _mp(r.t_hi[k])
            # (u, v) is the hit: s(u, v) lies on the ray at t
            p, _, _ = sphere.evaluate([r.u[k]], [r.v[k]])
            assert np.linalg.norm(p[0] - (o[k] + r.t[k] * d[k])) < 1e-9
        elif r.status[k] == MISS:
            assert np.isnan(r.u[k]) and r.t_lo[k] == np.inf
    assert hits > 100
    assert np.sum(r.status == UNDECIDED) <= 2


def test_ray_through_sphere_reports_the_entry_not_the_exit(sphere):
    h = reference_intersect(sphere, (0.3, -4.0, 0.2), (0.0, 1.0, 0.0))
    entry, exit_ = sphere_roots((0.3, -4.0, 0.2), (0.0, 1.0, 0.0))
    assert h.status == HIT
    assert _mp(h.t_lo) <= entry <= _mp(h.t_hi) and h.t_hi < exit_
    # past the entry, the exit; from inside, the far wall
    h = reference_intersect(sphere, (0.3, -4.0, 0.2), (0.0, 1.0, 0.0), tmin=float(entry) + 0.1)
    assert h.status == HIT and _mp(h.t_lo) <= exit_ <= _mp(h.t_hi)
    h = reference_intersect(sphere, (0.3, -4.0, 0.2), (0.0, 1.0, 0.0), tmax=float(entry) - 0.1)
    assert h.status == MISS


def test_rays_that_miss_everything_are_certified_misses_cheaply(sphere):
    o = [[0.0, -5.0, 3.0], [4.0, 4.0, 4.0], [0.0, -5.0, 0.0]]
    d = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]   # above, away, backwards
    r = reference_trace(sphere, None, None, o, d)
    assert r.status.tolist() == [MISS, MISS, MISS]
    assert r.boxes.max() <= 50
    assert np.all(r.t_lo == np.inf) and np.all(np.isnan(r.u))


@pytest.mark.parametrize("offset", [0.0, -1e-6, 1e-6, -1e-9, 1e-9, -1e-12, 1e-12])
def test_tangent_and_grazing_rays_are_never_certified_wrongly(sphere, offset):
    # The line y = 1 + offset, z = 0 touches the unit sphere at (0, 1, 0) when offset = 0
    o, d = (-5.0, 1.0 + offset, 0.0), (1.0, 0.0, 0.0)
    h = reference_intersect(sphere, o, d, max_boxes=5000)
    roots = sphere_roots(o, d)
    assert_consistent(_hit3(h), roots)
    if offset == 0.0:
        assert h.status != MISS and h.t_lo <= 5.0
    if abs(offset) >= 1e-9:
        # Near-tangent but not tangent: decided (two close roots, or a clear miss)
        assert h.status == (HIT if offset < 0 else MISS)


def test_pole_rays_are_never_wrong_and_stay_within_budget(sphere):
    # Through the north pole: a whole parameter line v = 0 maps to the hit point
    h = reference_intersect(sphere, (0.0, 0.0, 5.0), (0.0, 0.0, -1.0), max_boxes=3000)
    assert_consistent(_hit3(h), [mpmath.mpf(4), mpmath.mpf(6)], ambiguous=[mpmath.mpf(6)])
    assert h.boxes <= 3000 and np.isfinite(h.t)
    # Just beside the pole, the root is regular enough to be proven
    h = reference_intersect(sphere, (1e-5, 2e-5, 5.0), (0.0, 0.0, -1.0))
    assert h.status == HIT
    assert_consistent(_hit3(h), sphere_roots((1e-5, 2e-5, 5.0), (0.0, 0.0, -1.0)))


finite = st.floats(-4.0, 4.0, allow_nan=False, width=64)
special = st.sampled_from([0.0, 1.0, -1.0, 2.0, -2.0, 0.5])
coord = st.one_of(special, finite)
unit = st.one_of(st.sampled_from([0.0, 1.0, -1.0, 0.6, -0.8]), st.floats(-1.0, 1.0))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(o=st.tuples(coord, coord, coord), d=st.tuples(unit, unit, unit),
       tmin=st.sampled_from([0.0, 0.5, 3.0]), tmax=st.sampled_from([math.inf, 2.0, 6.0]))
def test_random_sphere_rays_never_contradict_the_analytic_answer(sphere, o, d, tmin, tmax):
    if max(abs(x) for x in d) < 1e-3 or tmin > tmax:
        return
    h = reference_intersect(sphere, o, d, tmin=tmin, tmax=tmax, max_boxes=2000)
    roots = [t for t in sphere_roots(o, d) if tmin <= t <= tmax]
    ambiguous = [t for t in roots if on_seam_or_pole(o, d, t)]
    assert_consistent(_hit3(h), roots, ambiguous)


# -- torus ----------------------------------------------------------------------------------
def torus_roots(o, d, big=1.0, small=0.4):
    """Real roots t >= 0 of the torus quartic (numpy.roots); None when a root is neither
    clearly real nor clearly complex (near tangency)."""
    o, d = np.asarray(o, float), np.asarray(d, float)
    q = np.array([d @ d, 2 * o @ d, o @ o + big**2 - small**2])
    xy = np.array([d[:2] @ d[:2], 2 * o[:2] @ d[:2], o[:2] @ o[:2]])
    quartic = np.polymul(q, q)
    quartic[2:] -= 4 * big**2 * xy
    roots = np.roots(quartic)
    if np.any((np.abs(roots.imag) > 1e-9) & (np.abs(roots.imag) < 1e-4)):
        return None
    real = np.sort(roots.real[np.abs(roots.imag) <= 1e-9])
    return real[real >= 0]


def test_torus_rays_match_the_quartic(torus):
    rng = np.random.default_rng(7)
    n = 300
    o = rng.normal(size=(n, 3))
    o *= 4.0 / np.linalg.norm(o, axis=1, keepdims=True)
    aim = rng.uniform(-1.5, 1.5, size=(n, 3)) * [1, 1, 0.4]
    d = aim - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = reference_trace(torus, None, None, o, d)
    checked = 0
    for k in range(n):
        roots = torus_roots(o[k], d[k])
        if roots is None:
            continue
        checked += 1
        if r.status[k] == HIT:
            assert roots.size and abs(r.t[k] - roots[0]) < 1e-8
            assert r.t_lo[k] - 1e-9 <= roots[0] <= r.t_hi[k] + 1e-9
            assert r.t_hi[k] - r.t_lo[k] <= 1e-9
        elif r.status[k] == MISS:
            assert roots.size == 0
        else:
            assert roots.size == 0 or r.t_lo[k] <= roots[0] + 1e-9
    assert checked > 250 and np.sum(r.status == HIT) > 50
    assert np.sum(r.status == UNDECIDED) <= 3


def test_torus_rays_through_the_hole_miss_and_later_walls_are_found(torus):
    # Straight down the axis and slanted through the hole: certified misses
    o = [[0.0, 0.0, 3.0], [0.1, 0.2, 3.0], [0.0, 0.0, -3.0]]
    d = [[0.0, 0.0, -1.0], [-0.05, 0.02, -1.0], [0.1, 0.1, 1.0]]
    r = reference_trace(torus, None, None, o, d)
    assert r.status.tolist() == [MISS, MISS, MISS]
    # Along y at z = 0.1 (off the seam v = 0): four walls; tmin picks the later ones
    o, d = (0.0, -3.0, 0.1), (0.0, 1.0, 0.0)
    walls = torus_roots(o, d)
    assert walls.size == 4
    for tmin, expect in zip([0.0, 2.0, 2.5, 3.8], walls, strict=True):
        h = reference_intersect(torus, o, d, tmin=tmin)
        assert h.status == HIT and h.t_lo - 1e-12 <= expect <= h.t_hi + 1e-12
    # On the seam (the outer equator is v = 0 = 2 pi) the root straddles the domain's edge
    h = reference_intersect(torus, (0.0, -3.0, 0.0), d)
    assert h.status in (HIT, UNDECIDED) and h.t_lo <= 1.6 <= h.t_hi
    # From above through the hole onto the far tube's inner side
    o, d = np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.65, -1.0]) / math.hypot(0.65, 1.0)
    h = reference_intersect(torus, o, d)
    roots = torus_roots(o, d)
    assert h.status == HIT and abs(h.t - roots[0]) < 1e-8
    assert h.v > 0.0   # the upper half of the tube (z = r sin v > 0)


# -- other surfaces -------------------------------------------------------------------------
def test_plane_hits_are_exact_and_edges_are_respected():
    plane = Surface.from_formulas("u", "v", "0", u=(-1, 1), v=(-1, 1))
    rng = np.random.default_rng(3)
    n = 200
    o = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(0.5, 3, n)])
    d = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), -rng.uniform(0.2, 1, n)])
    r = reference_trace(plane, None, None, o, d)
    for k in range(n):
        t = -_mp(o[k, 2]) / _mp(d[k, 2])
        x, y = _mp(o[k, 0]) + t * _mp(d[k, 0]), _mp(o[k, 1]) + t * _mp(d[k, 1])
        inside = abs(x) <= 1 and abs(y) <= 1
        assert_consistent((r.status[k], r.t_lo[k], r.t_hi[k]), [t] if inside else [])
        if min(abs(abs(x) - 1), abs(abs(y) - 1)) > 1e-9:   # not on an edge
            assert r.status[k] == (HIT if inside else MISS)
            if inside:
                assert abs(r.u[k] - float(x)) < 1e-12 and abs(r.v[k] - float(y)) < 1e-12


def test_two_roots_at_nearly_the_same_t_are_separated_and_the_nearer_wins():
    # Whitney umbrella (uv, u, v^2): the sheets cross along the z axis. At y = delta the ray
    # meets both sheets, at v = -1/2 (t = 2 - delta/2) and v = +1/2 (t = 2 + delta/2).
    whitney = load_surface("whitney")
    for delta in (1e-3, 1e-7, 1e-9):
        h = reference_intersect(whitney, (-2.0, delta, 0.25), (1.0, 0.0, 0.0))
        near, far = 2.0 - 0.5 * delta, 2.0 + 0.5 * delta
        assert h.status == HIT
        assert h.t_lo <= near <= h.t_hi < far
        assert h.v < 0 and abs(h.v + 0.5) < 1e-9
    # On the self-intersection line itself both roots have t = 2: either may win
    h = reference_intersect(whitney, (-2.0, 0.0, 0.25), (1.0, 0.0, 0.0))
    assert h.status == HIT and h.t_lo <= 2.0 <= h.t_hi and abs(abs(h.v) - 0.5) < 1e-9


def test_cusp_tip_and_pinch_point_rays_are_never_wrong():
    # Rain drop tip (0, 0, 1), then its bottom pole (0, 0, -1): t = 2 and 4
    drop = load_surface("raindrop")
    h = reference_intersect(drop, (0.0, 0.0, 3.0), (0.0, 0.0, -1.0), max_boxes=3000)
    assert h.status in (HIT, UNDECIDED) and h.t_lo <= 2.0 <= h.t_hi
    # Whitney pinch point at the origin: the only intersection of this ray, t = 2
    whitney = load_surface("whitney")
    h = reference_intersect(whitney, (-2.0, 0.0, 0.0), (1.0, 0.0, 0.0), max_boxes=3000)
    assert h.status in (HIT, UNDECIDED) and h.t_lo <= 2.0 <= h.t_hi
    assert h.boxes <= 3000


@pytest.mark.parametrize("u", [(-1.0, 1.0), (-1.0, 2.0)])
def test_division_by_zero_inside_the_domain_never_crashes_or_gives_nan(u):
    # x = 1/u has a pole at u = 0, inside the domain; the surface is the hyperbola x z = 1
    pole = Surface.from_formulas("1/u", "v", "u", u=u, v=(-1, 1))
    rng = np.random.default_rng(5)
    n = 120
    o = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-1.5, 1.5, n), np.full(n, 5.0)])
    d = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-0.2, 0.2, n), -np.ones(n)])
    o[:3], d[:3] = [[2.0, 0.0, 5.0], [0.4, 0.0, 5.0], [-5.0, 0.2, 0.25]], [[0, 0, -1.0]] * 2 + [
        [1.0, 0.0, 0.0]]
    r = reference_trace(pole, None, None, o, d, options=ReferenceOptions(max_boxes=3000))
    assert not np.any(np.isnan(r.t_lo)) and not np.any(np.isnan(r.t_hi))
    for k in range(n):
        # Exact: (ox + t dx)(oz + t dz) = 1 with z = u in the domain, |y| <= 1
        ox, oy, oz = (_mp(c) for c in o[k])
        dx, dy, dz = (_mp(c) for c in d[k])
        ts = quadratic_roots(dx * dz, ox * dz + oz * dx, ox * oz - 1)
        roots = sorted(t for t in ts if t >= 0 and u[0] <= oz + t * dz <= u[1]
                       and abs(oy + t * dy) <= 1 and oz + t * dz != 0)
        assert_consistent((r.status[k], r.t_lo[k], r.t_hi[k]), roots)
    assert r.status[0] == HIT and r.t_lo[0] <= 4.5 <= r.t_hi[0]
    assert r.status[2] == HIT and r.t_lo[2] <= 9.0 <= r.t_hi[2]
    # The ray at x = 0.4 misses (it would need u = 2.5); with the pole on a bisection line
    # (u in [-1, 1]) that is proven, otherwise the box around the pole stays undecided.
    assert r.status[1] == (MISS if u == (-1.0, 1.0) else UNDECIDED)


# -- the API ---------------------------------------------------------------------------------
def test_batch_and_single_ray_agree_and_options_are_validated(sphere):
    rng = np.random.default_rng(11)
    o, d = _random_sphere_rays(rng, 20)
    r = reference_trace(sphere.kernels(), sphere.param_values, (*sphere.u, *sphere.v), o, d)
    for k in range(20):
        h = reference_intersect(sphere, o[k], d[k])
        assert (h.status, h.t_lo, h.t_hi, h.boxes) == (r.status[k], r.t_lo[k], r.t_hi[k],
                                                       r.boxes[k])
    with pytest.raises(ValueError):
        reference_intersect(sphere, (0, 0, 5), (0, 0, 0))
    with pytest.raises(ValueError):
        reference_intersect(sphere, (0, 0, math.nan), (0, 0, 1))
    with pytest.raises(ValueError):
        reference_intersect(sphere.kernels(), (0, 0, 5), (0, 0, -1))   # no domain
    with pytest.raises(ValueError):
        ReferenceOptions(max_boxes=0)


def test_an_exhausted_budget_is_undecided_with_valid_bounds(sphere):
    h = reference_intersect(sphere, (0.1, 0.2, 5.0), (0.0, 0.0, -1.0), max_boxes=2)
    assert h.status == UNDECIDED and h.reason & REASON_BUDGET
    assert h.t_lo <= 5.0 - math.sqrt(1 - 0.05) and h.t_hi == math.inf
