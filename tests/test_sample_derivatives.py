"""Derivatives against mpmath at high precision on every sample surface.

For each surface of ``sample_surfaces/`` the generated, automatically differentiated point
kernel (``Surface.evaluate``: s, s_u, s_v) is compared with :mod:`tests.naive`, which
evaluates the same expression graph node by node in mpmath at 160 bits and differentiates
it numerically (independent of :mod:`core.autodiff`).  The points are a fixed-seed mix of
random interior points, points on and just inside the domain edges, and the special points
of each surface (poles, tips, cusps, pinch points, folds, the goblet's profile joints) where
the formulas are still defined.  Points where mpmath finds a formula undefined are skipped,
but most points of every surface must be checked.
"""

from __future__ import annotations

import functools
import math
import zlib
from dataclasses import dataclass

import mpmath
import numpy as np
import pytest
from paratrace.core.scene import load_surface, sample_names

from tests import naive

#: Relative tolerance against the surface's scale, max(1, largest |value|) of the quantity.
RTOL = 1e-11
#: Points per surface (random interior points fill up to this count).
N_POINTS = 40
#: Share of the points at which mpmath must be defined.
MIN_CHECKED = 0.9

PI = math.pi
#: Special points (u, v) per surface, where the parametrisation degenerates but the
#: formulas are still defined.  Each one is explained by the surface's description.
SPECIAL: dict[str, list[tuple[float, float]]] = {
    # the line v = pi/2 collapses to the origin (den = 2 there); u = +-pi/2 are the edges
    "boy": [(0.3, PI / 2), (-1.2, PI / 2), (PI / 2, 1.0), (-PI / 2, 2.0), (0.0, 0.0)],
    # folds where sin u = 1 or sin v = 1
    "cycloid": [(PI / 2, 1.0), (3.0, PI / 2), (5 * PI / 2, 9 * PI / 2), (PI / 2, PI / 2)],
    # the cuspidal edge v = pi/2 (s_v = 0), and the spike towards the lower edge
    "dini": [(1.0, PI / 2), (7.0, PI / 2), (2.0, 0.05 + 1e-9)],
    # the parametrisation pole u = 0 and the start of the fold-back u = sqrt(3)
    "enneper": [(0.0, 1.0), (0.0, 0.0), (math.sqrt(3), 0.4), (2.0, PI)],
    # profile joints h = 3v in {0.2, 0.6, 0.9, 1.35}, where min/max switch (C1 joints)
    "goblet": [(1.0, 0.2 / 3), (2.0, 0.6 / 3), (3.0, 0.9 / 3), (4.0, 1.35 / 3), (5.0, 1.0)],
    # the ends of the bottle u = 0, pi and the neck
    "klein": [(0.0, 1.0), (PI, 2.0), (PI / 2, PI)],
    # the centre circle v = 0 and the seam u = 2 pi
    "mobius": [(1.0, 0.0), (2 * PI, 0.5), (0.0, -1.0)],
    # the tip v = 0 (a cusp: s_u = s_v = 0), just below it, and the bottom pole v = pi
    "raindrop": [(0.0, 0.0), (0.7, 0.0), (-PI, 0.0), (1.0, 1e-4), (-2.0, PI), (PI, PI)],
    # the apex u = 0, where the tube shrinks to a point
    "seashell": [(0.0, 1.0), (0.0, PI), (1e-6, 2.0)],
    # the poles v = 0 and v = pi (s_u = 0)
    "sphere": [(0.0, 0.0), (1.0, 0.0), (4.0, PI), (2 * PI, PI), (1.0, 1e-8)],
    # the poles v = +-pi/2 (the origin) and the pinch points (u, v) = (0, 0), (pi/2, 0), (pi, 0)
    "steiner": [(0.5, PI / 2), (2.0, -PI / 2), (0.0, 0.0), (PI / 2, 0.0), (PI, 0.0)],
    # the inner equator v = pi
    "torus": [(1.0, PI), (0.0, 0.0)],
    # the pinch point at the origin and the handle u = 0
    "whitney": [(0.0, 0.0), (0.0, 0.5), (0.3, 0.0)],
}


def sample_points(name: str, u: tuple[float, float], v: tuple[float, float]) -> np.ndarray:
    """About N_POINTS fixed-seed points (u, v) of the surface's domain, shape (n, 2)."""
    rng = np.random.default_rng([1994, zlib.crc32(name.encode())])
    (u0, u1), (v0, v1) = u, v
    du, dv = u1 - u0, v1 - v0
    pts = list(SPECIAL.get(name, []))
    pts += [(u0, v0), (u0, v1), (u1, v0), (u1, v1)]  # corners
    for t in rng.uniform(0, 1, 2):  # on the edges
        pts += [(u0, v0 + t * dv), (u1, v0 + t * dv), (u0 + t * du, v0), (u0 + t * du, v1)]
    eps = 1e-9
    t = rng.uniform(0, 1)  # just inside the edges
    pts += [(u0 + eps * du, v0 + t * dv), (u1 - eps * du, v0 + t * dv),
            (u0 + t * du, v0 + eps * dv), (u0 + t * du, v1 - eps * dv)]
    n = max(0, N_POINTS - len(pts))
    pts += list(zip(rng.uniform(u0, u1, n), rng.uniform(v0, v1, n), strict=True))
    for a, b in pts:
        assert u0 <= a <= u1 and v0 <= b <= v1, (name, a, b)
    return np.array(pts, dtype=np.float64)


@dataclass
class Reference:
    """mpmath's values at the sample points of one surface, and the kernel's output."""

    points: np.ndarray            # (n, 2)
    value: np.ndarray             # (n, 3) mpmath s, nan where undefined
    deriv: np.ndarray             # (n, 2, 3) mpmath s_u, s_v, nan where undefined
    kernel: tuple                 # (pts, su, sv) from the generated kernel


@functools.cache
def reference(name: str) -> Reference:
    s = load_surface(name)
    points = sample_points(name, s.u, s.v)
    params = [float(p) for p in s.param_values]
    xyz = [s.outputs[0], s.outputs[3], s.outputs[6]]
    n = len(points)
    value = np.full((n, 3), np.nan)
    deriv = np.full((n, 2, 3), np.nan)
    for k, (u, v) in enumerate(points):
        for c, node in enumerate(xyz):
            try:
                f, fu, fv = naive.derivatives(s.graph, node, u, v, params)
            except naive.Undefined:
                try:  # the value may exist where a difference quotient leaves the domain
                    value[k, c] = float(naive.value(s.graph, node, u, v, params))
                except naive.Undefined:
                    pass
                continue
            value[k, c], deriv[k, 0, c], deriv[k, 1, c] = float(f), float(fu), float(fv)
    kernel = s.evaluate(points[:, 0], points[:, 1])
    return Reference(points, value, deriv, kernel)


NAMES = sample_names()


def test_every_sample_surface_has_special_points():
    assert set(SPECIAL) == set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_kernel_derivatives_match_mpmath(name):
    ref = reference(name)
    pts, su, sv = ref.kernel
    got_d = np.stack([su, sv], axis=1)  # (n, 2, 3)
    checked = np.all(np.isfinite(ref.deriv), axis=(1, 2))
    assert checked.sum() >= MIN_CHECKED * len(ref.points), \
        f"{name}: mpmath defined at only {checked.sum()} of {len(ref.points)} points"
    scale_s = max(1.0, float(np.max(np.abs(ref.value[checked]))))
    scale_d = max(1.0, float(np.max(np.abs(ref.deriv[checked]))))
    failures = []
    for k in np.flatnonzero(checked):
        u, v = ref.points[k]
        for c, axis in enumerate("xyz"):
            err = abs(pts[k, c] - ref.value[k, c])
            if not err <= RTOL * scale_s:
                failures.append(f"{axis}({u!r}, {v!r}) = {pts[k, c]!r}, "
                                f"mpmath {ref.value[k, c]!r}")
            for j, var in enumerate("uv"):
                err = abs(got_d[k, j, c] - ref.deriv[k, j, c])
                if not err <= RTOL * scale_d:
                    failures.append(f"{axis}_{var}({u!r}, {v!r}) = {got_d[k, j, c]!r}, "
                                    f"mpmath {ref.deriv[k, j, c]!r}")
    assert not failures, f"{name}: {len(failures)} mismatches, e.g.\n" + "\n".join(failures[:8])


@pytest.mark.parametrize("name", NAMES)
def test_kernels_are_finite_where_mpmath_is(name):
    ref = reference(name)
    pts, su, sv = ref.kernel
    got_d = np.stack([su, sv], axis=1)
    bad_s = np.isfinite(ref.value) & ~np.isfinite(pts)
    bad_d = np.isfinite(ref.deriv) & ~np.isfinite(got_d)
    where = [tuple(ref.points[k]) for k in np.flatnonzero(bad_s.any(axis=1)
                                                          | bad_d.any(axis=(1, 2)))]
    assert not where, f"{name}: non-finite kernel output at (u, v) = {where[:8]}"


def test_naive_reference_is_independent_of_double_rounding():
    # The reference works at 160 bits: a spot check that it is not merely a double result.
    s = load_surface("sphere")
    with mpmath.workprec(naive.PREC):
        f = naive.value(s.graph, s.outputs[6], 0.0, 1.0)
        assert abs(f - mpmath.cos(mpmath.mpf(1.0))) < mpmath.mpf(2) ** -150
