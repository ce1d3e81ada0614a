"""Second-order automatic differentiation and the curvatures computed from it: against
mpmath's second derivatives on every sample, against finite differences of the first-order
kernels on random formulas, and against the known curvatures of the sphere, the torus and
Enneper's minimal surface."""

import functools
import math

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from paratrace.core.coloring import curvatures, surface_values
from paratrace.core.scene import PlacedSurface, Surface, load_surface, sample_names
from paratrace.core.transform import Transform, axis_angle

from tests import naive
from tests.test_sample_derivatives import sample_points

#: Relative tolerance of the second derivatives against mpmath (scale: max |s_uu| etc.).
RTOL = 1e-9
#: Share of the sample points at which mpmath's second differences must be defined.
MIN_CHECKED = 0.8


class NotTwiceDifferentiable(Exception):
    """One-sided second differences disagree: a joint where f'' jumps (the goblet's C1
    profile joints), where no second derivative exists to compare with."""


def _mp_second(graph, node, u, v, params):
    """(f_uu, f_uv, f_vv) of ``node`` by mpmath's numerical differentiation at 160 bits;
    raises :class:`NotTwiceDifferentiable` where the forward and backward differences
    disagree."""
    with mpmath.workprec(naive.PREC):
        def f(a, b):
            return naive.value(graph, node, a, b, params)

        h = mpmath.mpf(2) ** -30
        x = (mpmath.mpf(u), mpmath.mpf(v))
        out = []
        for order in ((2, 0), (1, 1), (0, 2)):
            c = mpmath.diff(f, x, order, h=h)
            fwd = mpmath.diff(f, x, order, h=h, direction=1)
            back = mpmath.diff(f, x, order, h=h, direction=-1)
            if abs(fwd - back) > mpmath.mpf(2) ** -20 * (1 + abs(c)):
                raise NotTwiceDifferentiable
            out.append(c)
        return tuple(out)


@functools.cache
def second_reference(name):
    s = load_surface(name)
    pts = sample_points(name, s.u, s.v)
    params = [float(p) for p in s.param_values]
    xyz = [s.outputs[0], s.outputs[3], s.outputs[6]]
    ref = np.full((len(pts), 3, 3), np.nan)          # point, (uu, uv, vv), axis
    for k, (u, v) in enumerate(pts):
        for c, node in enumerate(xyz):
            try:
                ref[k, :, c] = [float(d) for d in _mp_second(s.graph, node, u, v, params)]
            except (naive.Undefined, NotTwiceDifferentiable):
                pass
    return pts, ref, np.stack(s.second_derivatives(pts[:, 0], pts[:, 1]), axis=1)


@pytest.mark.parametrize("name", sample_names())
def test_second_derivatives_match_mpmath(name):
    pts, ref, got = second_reference(name)
    checked = np.all(np.isfinite(ref), axis=(1, 2))
    assert checked.sum() >= MIN_CHECKED * len(pts), f"{name}: {checked.sum()} of {len(pts)}"
    scale = max(1.0, float(np.abs(ref[checked]).max()))
    err = np.abs(got[checked] - ref[checked])
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() <= RTOL * scale, (name, pts[checked][worst[0]], err.max(), scale)


# -- against finite differences of the first-order kernels, on random formulas ------------

_LEAF = st.sampled_from(["u", "v", "0.7", "1.3", "(u*v)", "(u - v)"])


def _formula(depth):
    if depth == 0:
        return _LEAF
    sub = _formula(depth - 1)
    return st.one_of(
        _LEAF,
        st.builds(lambda f, a: f"{f}({a})", st.sampled_from(["sin", "cos", "atan", "tanh"]),
                  sub),
        st.builds(lambda a: f"exp(({a})/4)", sub),
        st.builds(lambda a: f"sqrt(1 + ({a})^2)", sub),
        st.builds(lambda a, op, b: f"({a} {op} {b})", sub, st.sampled_from("+-*"), sub),
        st.builds(lambda a: f"({a})^3", sub))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=_formula(2), y=_formula(2), z=_formula(3),
       pts=st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=4, max_size=4))
def test_second_order_ad_matches_differences_of_the_first_order_kernels(x, y, z, pts):
    s = Surface.from_formulas(x, y, z, u=(-2, 2), v=(-2, 2))
    u = np.array([p[0] for p in pts])
    v = np.array([p[1] for p in pts])
    suu, suv, svv = s.second_derivatives(u, v)
    h = 1e-5
    _, su_p, _ = s.evaluate(u + h, v)
    _, su_m, _ = s.evaluate(u - h, v)
    _, su_vp, sv_p = s.evaluate(u, v + h)
    _, su_vm, sv_m = s.evaluate(u, v - h)
    fd_uu = (su_p - su_m) / (2 * h)
    fd_uv = (su_vp - su_vm) / (2 * h)
    fd_vv = (sv_p - sv_m) / (2 * h)
    _, su, sv = s.evaluate(u, v)
    scale = 1.0 + np.abs(np.concatenate([su, sv, suu, suv, svv])).max()
    for got, fd in ((suu, fd_uu), (suv, fd_uv), (svv, fd_vv)):
        assert np.allclose(got, fd, rtol=0, atol=1e-5 * scale), (x, y, z, got, fd)


# -- known curvatures ---------------------------------------------------------------------

def _grid(s, n=12, margin=0.05):
    u = np.linspace(s.u[0] + margin, s.u[1] - margin, n)
    v = np.linspace(s.v[0] + margin, s.v[1] - margin, n)
    uu, vv = np.meshgrid(u, v)
    return uu.ravel(), vv.ravel()


def test_sphere_curvature_is_one_over_r_squared_and_scales():
    s = load_surface("sphere")
    u, v = _grid(s)
    k = surface_values(PlacedSurface(s), None, u, v, "gaussian_curvature")
    h = surface_values(PlacedSurface(s), None, u, v, "mean_curvature")
    assert np.allclose(k, 1.0, rtol=1e-12)
    assert np.allclose(np.abs(h), 1.0, rtol=1e-12)
    rotated = Transform.compose((2.5,) * 3, axis_angle(33.0, (1, 2, 3)), (1.0, -2.0, 0.5))
    k2 = surface_values(PlacedSurface(s, transform=rotated), None, u, v, "gaussian_curvature")
    assert np.allclose(k2, 1.0 / 2.5**2, rtol=1e-12)


def test_torus_curvature_is_cos_v_over_r_R_plus_r_cos_v():
    s = load_surface("torus")
    big_r, r = s.params["R"].value, s.params["r"].value
    u, v = _grid(s)
    k = surface_values(PlacedSurface(s), None, u, v, "gaussian_curvature")
    assert np.allclose(k, np.cos(v) / (r * (big_r + r * np.cos(v))), rtol=1e-10, atol=1e-12)
    area = surface_values(PlacedSurface(s), None, u, v, "area")
    assert np.allclose(area, r * (big_r + r * np.cos(v)), rtol=1e-12)


def test_enneper_is_minimal_with_curvature_minus_4_over_1_plus_rho2_to_the_4():
    s = load_surface("enneper")
    u, v = _grid(s)
    k = surface_values(PlacedSurface(s), None, u, v, "gaussian_curvature")
    h = surface_values(PlacedSurface(s), None, u, v, "mean_curvature")
    assert np.allclose(k, -4.0 / (1.0 + u**2) ** 4, rtol=1e-9)
    assert np.allclose(h, 0.0, atol=1e-9)


def test_curvatures_of_a_graph_over_a_plane():
    # z = (a u^2 + b v^2)/2 at the origin: K = a b, H = (a + b)/2 (normal +z)
    a, b = 0.7, -1.9
    su, sv = np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]])
    k, h = curvatures(su, sv, np.array([[0, 0, a]]), np.zeros((1, 3)), np.array([[0, 0, b]]))
    assert math.isclose(k[0], a * b) and math.isclose(h[0], (a + b) / 2)
    k, h = curvatures(su, np.zeros((1, 3)), su, su, su)     # no normal: undefined, not inf
    assert np.isnan(k[0]) and np.isnan(h[0])
