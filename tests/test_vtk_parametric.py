"""Derivatives against VTK's hand-coded parametric surfaces, with mpmath as the referee.

VTK's ``vtkParametricFunction`` subclasses (``vtkCommonComputationalGeometry``) each code a
surface and its first derivatives by hand: ``Evaluate(uvw, Pt, Duvw)`` writes the point to
``Pt`` and ``Duvw = (x_u, y_u, z_u, x_v, y_v, z_v, x_w, y_w, z_w)`` (the w part is unused by
surfaces).  ``Evaluate`` takes (u, v) as they are, with no rescaling of the parameter range;
the range (``MinimumU`` … ``MaximumV``) is only what ``vtkParametricFunctionSource`` samples.

For each VTK class that has derivatives (every two-parameter one but ``RandomHills``,
``SuperEllipsoid`` and ``SuperToroid``, which report ``DerivativesAvailable = 0``) VTK's own
formula text, transcribed from its ``.cxx`` file, becomes a :class:`core.scene.Surface`.  At a
fixed-seed set of points of VTK's default domain, with non-default settings where a class has
them (so that the parameters are mapped, not merely defaulted), the test compares

* the generated, automatically differentiated kernel (``Surface.evaluate``) with
  :mod:`tests.naive` (mpmath at 160 bits, numerical derivatives) — everywhere, tightly;
* VTK's points with mpmath — everywhere, tightly (a mismatch is a transcription error here);
* VTK's derivatives with mpmath: the components where VTK is wrong must be exactly those of
  :data:`KNOWN_VTK_ERRORS`, and each wrong component must be what the entry says it is
  (VTK's value reproduced by the faulty formula, mpmath's by the corrected one), so the test
  fails when VTK's behaviour changes or when paratrace and mpmath disagree.

Findings (VTK 9.7): four classes have wrong hand-coded derivatives.

* ``Boy``: z_u and z_v use C integer division (``3/2`` is 1, ``1/2`` is 0, ``9/2`` is 4);
  with real division the polynomials are right, but only for the default ``ZScale = 1/8``:
  they do not scale with ``ZScale`` although the point does.  At (u, v) = (0.6570, 1.2557)
  VTK gives z_v = -0.71797, mpmath -1.02795.
* ``CatalanMinimal``: x_v has the wrong sign (``sin(u)*sinh(v)`` for ``-sin(u)*sinh(v)``):
  1.84713 for -1.84713 at (-7.9848, -1.3807).
* ``Figure8Klein``: z_v lacks a factor 2 (``sin(u/2)*cos(v)/2`` for ``sin(u/2)*cos(v)``):
  0.54913 for 0.99363 at (-2.8058, -2.6944).
* ``Kuen``: z_v has ``cos(2*u)`` where ``cos(2*v)`` belongs: 1.57560 for 0.58838 at
  (-1.7691, 0.3246).

Every point, and every other derivative, of VTK agrees with mpmath to 2e-15 (relative), and
so does paratrace's kernel everywhere, the wrong components included.

Some sample surfaces are VTK's parametrisation up to names, an axis swap or a parameter value
(:data:`SAMPLES_IN_VTK`); those files are compared with VTK directly as well.
"""

from __future__ import annotations

import functools
import math
import operator
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest
import vtkmodules.vtkCommonComputationalGeometry as vcg
from paratrace.core.scene import Surface, load_surface

from tests import naive

#: Kernel against mpmath, relative to max(1, largest |value|) of the quantity.
RTOL = 1e-11
#: VTK against mpmath where VTK is right (it is hand-coded double arithmetic).
VTK_RTOL = 1e-10
#: A known VTK error must be at least this large somewhere (relative), not a rounding issue.
GROSS = 1e-3
#: Points per VTK class.
N_POINTS = 24

PI = math.pi
#: Derivative components in VTK's ``Duvw`` order.
COMPONENTS = ("x_u", "y_u", "z_u", "x_v", "y_v", "z_v")


@dataclass(frozen=True)
class Case:
    """One VTK class: its formulas as in its ``Evaluate``, default domain and settings.

    ``params`` are named after VTK's properties (``RingRadius`` is set with
    ``SetRingRadius``), so one table sets both sides.
    """

    x: str
    y: str
    z: str
    u: tuple[float, float]
    v: tuple[float, float]
    params: dict[str, float] = field(default_factory=dict)
    defs: dict[str, str] = field(default_factory=dict)


CASES: dict[str, Case] = {
    "BohemianDome": Case("A*cos(u)", "A*sin(u) + B*cos(v)", "C*sin(v)", (-PI, PI), (-PI, PI),
                         {"A": 0.6, "B": 1.3, "C": 0.8}),
    "Bour": Case("u*cos(v) - u**2*cos(2*v)/2", "-u*sin(v)*(u*cos(v) + 1)",
                 "4/3*u*sqrt(u)*cos(1.5*v)", (0.0, 1.0), (0.0, 4 * PI)),
    # the point in Cartesian coordinates (X, Y, Z) of the unit sphere; ZScale = 1/8 is the
    # default, the only value for which VTK's (real-division) derivative polynomials hold
    "Boy": Case("(2*X**2 - Y**2 - Z**2 + 2*Y*Z*(Y**2 - Z**2) + Z*X*(X**2 - Z**2)"
                " + X*Y*(Y**2 - X**2))/2",
                "sqrt(3)/2*(Y**2 - Z**2 + (Z*X*(Z**2 - X**2) + X*Y*(Y**2 - X**2)))",
                "ZScale*(X + Y + Z)*((X + Y + Z)**3 + 4*(Y - X)*(Z - Y)*(X - Z))",
                (0.0, PI), (0.0, PI), {"ZScale": 0.125},
                {"X": "cos(u)*sin(v)", "Y": "sin(u)*sin(v)", "Z": "cos(v)"}),
    "CatalanMinimal": Case("u - cosh(v)*sin(u)", "1 - cos(u)*cosh(v)", "4*sin(u/2)*sinh(v/2)",
                           (-4 * PI, 4 * PI), (-1.5, 1.5)),
    "ConicSpiral": Case("A*(1 - v/(2*pi))*cos(N*v)*(1 + cos(u)) + C*cos(N*v)",
                        "A*(1 - v/(2*pi))*sin(N*v)*(1 + cos(u)) + C*sin(N*v)",
                        "B*v/(2*pi) + A*(1 - v/(2*pi))*sin(u)",
                        (0.0, 2 * PI), (0.0, 2 * PI), {"A": 0.3, "B": 1.2, "C": 0.15, "N": 2.5}),
    "CrossCap": Case("cos(u)*sin(2*v)", "sin(u)*sin(2*v)", "cos(v)**2 - cos(u)**2*sin(v)**2",
                     (0.0, PI), (0.0, PI)),
    # VTK guards v -> 0 (|v| <= 1e-4), outside its domain [0.001, 2]
    "Dini": Case("A*cos(u)*sin(v)", "A*sin(u)*sin(v)", "A*(cos(v) + log(tan(v/2))) + B*u",
                 (0.0, 4 * PI), (0.001, 2.0), {"A": 1.1, "B": 0.3}),
    "Ellipsoid": Case("XRadius*sin(v)*cos(u)", "YRadius*sin(v)*sin(u)", "ZRadius*cos(v)",
                      (0.0, 2 * PI), (0.0, PI), {"XRadius": 1.5, "YRadius": 0.8, "ZRadius": 0.6}),
    "Enneper": Case("u - u**3/3 + u*v**2", "v - v**3/3 + u**2*v", "u**2 - v**2",
                    (-2.0, 2.0), (-2.0, 2.0)),
    "Figure8Klein": Case("cos(u)*t", "sin(u)*t", "sin(u/2)*sin(v) + cos(u/2)*sin(2*v)/2",
                         (-PI, PI), (-PI, PI), {"Radius": 1.4},
                         {"t": "Radius + sin(v)*cos(u/2) - sin(2*v)*sin(u/2)/2"}),
    "Henneberg": Case("2*sinh(u)*cos(v) - 2/3*sinh(3*u)*cos(3*v)",
                      "2*sinh(u)*sin(v) + 2/3*sinh(3*u)*sin(3*v)", "2*cosh(2*u)*cos(2*v)",
                      (-1.0, 1.0), (-PI / 2, PI / 2)),
    "Klein": Case("-2/15*cos(u)*subX", "-1/15*sin(u)*subY", "2/15*sin(v)*subZ",
                  (0.0, PI), (0.0, 2 * PI), {},
                  {"subX": "3*cos(v) + 5*sin(u)*cos(v)*cos(u) - 30*sin(u)"
                           " - 60*sin(u)*cos(u)**6 + 90*sin(u)*cos(u)**4",
                   "subY": "80*cos(v)*cos(u)**7*sin(u) + 48*cos(v)*cos(u)**6"
                           " - 80*cos(v)*cos(u)**5*sin(u) - 48*cos(v)*cos(u)**4"
                           " - 5*cos(v)*cos(u)**3*sin(u) - 3*cos(v)*cos(u)**2"
                           " + 5*sin(u)*cos(v)*cos(u) + 3*cos(v) - 60*sin(u)",
                   "subZ": "3 + 5*sin(u)*cos(u)"}),
    # VTK replaces v = 0 by DeltaV0, an edge of the domain that random points never hit
    "Kuen": Case("2*sin(v)*(sin(u) - u*cos(u))/d1", "2*sin(v)*(cos(u) + u*sin(u))/d1",
                 "log(tan(v/2)) + 2*cos(v)/d1", (-4.5, 4.5), (0.0, PI), {},
                 {"d1": "1 + u**2*sin(v)**2"}),
    "Mobius": Case("(Radius - v*sin(u/2))*sin(u)", "(Radius - v*sin(u/2))*cos(u)",
                   "v*cos(u/2)", (0.0, 2 * PI), (-1.0, 1.0), {"Radius": 1.3}),
    "PluckerConoid": Case("u*sin(v)", "u*cos(v)", "sin(N*v)", (0.0, 3.0), (0.0, 2 * PI),
                          {"N": 3}),
    "Pseudosphere": Case("cos(v)/cosh(u)", "sin(v)/cosh(u)", "u - tanh(u)",
                         (-5.0, 5.0), (-PI, PI)),
    "Roman": Case("Radius**2*cos(v)**2*sin(2*u)/2", "Radius**2*sin(u)*sin(2*v)/2",
                  "Radius**2*cos(u)*sin(2*v)/2", (0.0, PI), (0.0, PI), {"Radius": 1.2}),
    "Torus": Case("(RingRadius + CrossSectionRadius*cos(v))*sin(u)",
                  "(RingRadius + CrossSectionRadius*cos(v))*cos(u)",
                  "CrossSectionRadius*sin(v)", (0.0, 2 * PI), (0.0, 2 * PI),
                  {"RingRadius": 1.3, "CrossSectionRadius": 0.45}),
}


# -- VTK's faulty derivatives, and the same with the fault corrected ---------------------------

def _cdiv(a: int, b: int) -> int:
    """C's integer division (truncation toward zero): ``_cdiv(-3, 2) == -1``."""
    return int(a / b)


def _boy_z_u(u, v, p, div):
    # vtkParametricBoy.cxx, Du[2], with each "a/b" of integer literals written div(a, b)
    X, Y, Z = np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)
    return (X**4 + div(3, 2) * Z * X**3 + div(3, 2) * Z**2 * X**2 + X**3 * Y - 3 * X**2 * Y**2
            + 3 * Z * X**2 * Y - Y**3 * X - div(3, 2) * Z * Y**3 - div(3, 2) * Z**2 * Y**2
            - Z**3 * Y)


def _boy_z_v(u, v, p, div):
    # vtkParametricBoy.cxx, Dv[2]; a leading "-3/2" is (-3)/2 in C, hence div(-3, 2)
    X, Y, Z = np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)
    cu, su, sv = np.cos(u), np.sin(u), np.sin(v)
    return ((div(1, 2) * Z * X**3 + div(3, 2) * Z**3 * X + Z**4) * cu
            + (4 * Z * X**3 + 3 * Z * X**2 * Y + div(9, 2) * Z**2 * X**2
               + div(9, 2) * Z**2 * X * Y + 3 * Z**3 * X + div(1, 2) * Z * Y**3
               + 3 * Z**2 * Y**2 + div(3, 2) * Z**3 * Y) * su
            + (div(-3, 2) * X**2 * Y - div(3, 2) * Z * X**2 - div(3, 2) * X * Y**2
               - 3 * Z * X * Y - 3 * Z**2 * X - Y**3 - div(3, 2) * Z * Y**2
               - div(1, 2) * Z**3) * sv)


def _kuen_z_v(u, v, p, c2):
    sv = np.sin(v)
    d1 = 1 + u**2 * sv**2
    return 1 / sv - (2 + u**2 * (3 + c2)) * sv / d1**2


@dataclass(frozen=True)
class KnownError:
    """A wrong VTK derivative: what is wrong, what VTK computes, and the corrected formula."""

    nature: str
    vtk: Callable      # (u, v, params) -> VTK's value, reproduced
    corrected: Callable  # (u, v, params) -> the right value (mpmath's, to double precision)


KNOWN_VTK_ERRORS: dict[tuple[str, str], KnownError] = {
    ("Boy", "z_u"): KnownError(
        "C integer division: 3/2 evaluates to 1",
        functools.partial(_boy_z_u, div=_cdiv), functools.partial(_boy_z_u, div=operator.truediv)),
    ("Boy", "z_v"): KnownError(
        "C integer division: 1/2 evaluates to 0, 3/2 to 1, 9/2 to 4",
        functools.partial(_boy_z_v, div=_cdiv), functools.partial(_boy_z_v, div=operator.truediv)),
    ("CatalanMinimal", "x_v"): KnownError(
        "wrong sign",
        lambda u, v, p: np.sin(u) * np.sinh(v), lambda u, v, p: -np.sin(u) * np.sinh(v)),
    ("Figure8Klein", "z_v"): KnownError(
        "missing factor 2 in the first term",
        lambda u, v, p: np.sin(u / 2) * np.cos(v) / 2 + np.cos(u / 2) * np.cos(2 * v),
        lambda u, v, p: np.sin(u / 2) * np.cos(v) + np.cos(u / 2) * np.cos(2 * v)),
    ("Kuen", "z_v"): KnownError(
        "cos(2*u) written for cos(2*v)",
        lambda u, v, p: _kuen_z_v(u, v, p, np.cos(2 * u)),
        lambda u, v, p: _kuen_z_v(u, v, p, np.cos(2 * v))),
}


# -- evaluation ---------------------------------------------------------------------------------

def vtk_function(cls: str, settings: dict[str, float]):
    """A configured ``vtkParametric<cls>``."""
    f = getattr(vcg, f"vtkParametric{cls}")()
    for name, value in settings.items():
        getattr(f, f"Set{name}")(value)
    return f


def vtk_evaluate(f, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """VTK's points (n, 3) and derivatives (n, 6) in :data:`COMPONENTS` order."""
    pts, der = np.empty((len(points), 3)), np.empty((len(points), 6))
    for k, (u, v) in enumerate(points):
        p, d = [0.0] * 3, [0.0] * 9
        f.Evaluate([float(u), float(v), 0.0], p, d)
        pts[k], der[k] = p, d[:6]
    return pts, der


def mpmath_evaluate(s: Surface, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """mpmath's points (n, 3) and derivatives (n, 6), nan where undefined."""
    params = [float(p) for p in s.param_values]
    value, deriv = np.full((len(points), 3), np.nan), np.full((len(points), 6), np.nan)
    for k, (u, v) in enumerate(points):
        for c, node in enumerate(s.outputs[0:9:3]):
            try:
                f, fu, fv = naive.derivatives(s.graph, node, u, v, params)
            except naive.Undefined:
                continue
            value[k, c], deriv[k, c], deriv[k, 3 + c] = float(f), float(fu), float(fv)
    return value, deriv


def kernel_evaluate(s: Surface, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The generated kernel's points (n, 3) and derivatives (n, 6)."""
    pts, su, sv = s.evaluate(points[:, 0], points[:, 1])
    return pts, np.concatenate([su, sv], axis=1)


def random_points(name: str, u: tuple[float, float], v: tuple[float, float]) -> np.ndarray:
    """N_POINTS fixed-seed points of the open rectangle u × v, shape (n, 2)."""
    rng = np.random.default_rng([2024, zlib.crc32(name.encode())])
    return np.column_stack([rng.uniform(*u, N_POINTS), rng.uniform(*v, N_POINTS)])


@dataclass
class Comparison:
    """Kernel, VTK and mpmath at the points of one VTK class."""

    points: np.ndarray
    kernel: tuple[np.ndarray, np.ndarray]
    vtk: tuple[np.ndarray, np.ndarray]
    mp: tuple[np.ndarray, np.ndarray]

    def scales(self) -> tuple[float, float]:
        value, deriv = self.mp
        return max(1.0, float(np.nanmax(np.abs(value)))), max(1.0, float(np.nanmax(np.abs(deriv))))


@functools.cache
def comparison(cls: str) -> Comparison:
    case = CASES[cls]
    s = Surface.from_formulas(case.x, case.y, case.z, u=case.u, v=case.v,
                              params={k: float(p) for k, p in case.params.items()},
                              defs=dict(case.defs), name=f"vtkParametric{cls}")
    points = random_points(cls, case.u, case.v)
    return Comparison(points, kernel_evaluate(s, points),
                      vtk_evaluate(vtk_function(cls, case.params), points),
                      mpmath_evaluate(s, points))


def mismatches(points, got, want, tol, names, ref="mpmath") -> list[str]:
    """Descriptions of the entries where ``|got - want| > tol`` (nan in ``want``: skipped)."""
    bad = np.abs(got - want) > tol
    return [f"{names[c]}({float(points[k, 0])!r}, {float(points[k, 1])!r}) = "
            f"{float(got[k, c])!r}, {ref} {float(want[k, c])!r}"
            for k, c in zip(*np.nonzero(bad), strict=True)]


CLASSES = sorted(CASES)


# -- the tests ----------------------------------------------------------------------------------

def test_every_vtk_surface_with_derivatives_is_compared():
    have = set()
    for name in dir(vcg):
        if not name.startswith("vtkParametric") or name == "vtkParametricFunction":
            continue
        f = getattr(vcg, name)()
        if f.IsA("vtkParametricFunction") and f.GetDimension() == 2 \
                and f.GetDerivativesAvailable():
            have.add(name.removeprefix("vtkParametric"))
    assert have == set(CASES)
    assert {cls for cls, _ in KNOWN_VTK_ERRORS} <= have


@pytest.mark.parametrize("cls", CLASSES)
def test_vtk_default_domain_is_the_one_transcribed(cls):
    f, case = vtk_function(cls, {}), CASES[cls]
    assert (f.GetMinimumU(), f.GetMaximumU()) == case.u
    assert (f.GetMinimumV(), f.GetMaximumV()) == case.v


@pytest.mark.parametrize("cls", CLASSES)
def test_vtk_points_match_the_transcribed_formulas(cls):
    r = comparison(cls)
    value = r.mp[0]
    assert np.all(np.isfinite(value)), f"{cls}: mpmath undefined at some points"
    scale, _ = r.scales()
    bad = mismatches(r.points, r.vtk[0], value, VTK_RTOL * scale, "xyz")
    assert not bad, f"{cls}: VTK's points differ, e.g.\n" + "\n".join(bad[:6])


@pytest.mark.parametrize("cls", CLASSES)
def test_kernel_matches_mpmath_on_vtk_formulas(cls):
    r = comparison(cls)
    scale_s, scale_d = r.scales()
    assert np.all(np.isfinite(r.mp[1])), f"{cls}: mpmath undefined at some points"
    bad = (mismatches(r.points, r.kernel[0], r.mp[0], RTOL * scale_s, "xyz")
           + mismatches(r.points, r.kernel[1], r.mp[1], RTOL * scale_d, COMPONENTS))
    assert not bad, f"{cls}: kernel differs from mpmath, e.g.\n" + "\n".join(bad[:6])


@pytest.mark.parametrize("cls", CLASSES)
def test_vtk_derivatives_match_mpmath_except_known_errors(cls):
    r = comparison(cls)
    _, scale_d = r.scales()
    wrong = {COMPONENTS[c] for c in np.flatnonzero(
        np.any(np.abs(r.vtk[1] - r.mp[1]) > VTK_RTOL * scale_d, axis=0))}
    known = {comp for c, comp in KNOWN_VTK_ERRORS if c == cls}
    detail = mismatches(r.points, r.vtk[1], r.mp[1], VTK_RTOL * scale_d, COMPONENTS)
    assert wrong == known, (f"{cls}: VTK wrong in {sorted(wrong)}, documented "
                            f"{sorted(known)}; e.g.\n" + "\n".join(detail[:6]))


@pytest.mark.parametrize("key", sorted(KNOWN_VTK_ERRORS), ids="-".join)
def test_known_vtk_error_is_as_documented(key):
    cls, comp = key
    err, r, c = KNOWN_VTK_ERRORS[key], comparison(cls), COMPONENTS.index(comp)
    _, scale_d = r.scales()
    u, v, p = r.points[:, 0], r.points[:, 1], CASES[cls].params
    vtk_d, mp_d = r.vtk[1][:, c], r.mp[1][:, c]
    # VTK computes the faulty formula, mpmath (and so the kernel) the corrected one ...
    np.testing.assert_allclose(vtk_d, err.vtk(u, v, p), rtol=0, atol=VTK_RTOL * scale_d)
    np.testing.assert_allclose(mp_d, err.corrected(u, v, p), rtol=0, atol=VTK_RTOL * scale_d)
    # ... and the fault is gross, not rounding
    assert np.max(np.abs(vtk_d - mp_d)) > GROSS * scale_d, err.nature


def test_vtk_boy_z_derivatives_ignore_zscale():
    # Even with real division VTK's z_u, z_v hold for ZScale = 1/8 only: they do not scale.
    points = random_points("Boy", (0.0, PI), (0.0, PI))[:4]
    p1, d1 = vtk_evaluate(vtk_function("Boy", {"ZScale": 0.125}), points)
    p2, d2 = vtk_evaluate(vtk_function("Boy", {"ZScale": 0.25}), points)
    np.testing.assert_allclose(p2[:, 2], 2 * p1[:, 2], rtol=1e-14)
    np.testing.assert_array_equal(d2[:, [2, 5]], d1[:, [2, 5]])


@dataclass(frozen=True)
class SampleInVtk:
    """A sample surface that is a VTK class's parametrisation.

    ``axes[k]`` is the VTK coordinate that equals our k-th, times ``signs[k]``; ``settings``
    maps the sample's parameter values to VTK's.
    """

    cls: str
    axes: tuple[int, int, int] = (0, 1, 2)
    settings: Callable[[dict[str, float]], dict[str, float]] = lambda p: {}
    signs: tuple[int, int, int] = (1, 1, 1)


SAMPLES_IN_VTK: dict[str, SampleInVtk] = {
    # unit radii; y mirrored: VTK's s_u x s_v points into the sphere, the sample's outward
    "sphere": SampleInVtk("Ellipsoid", signs=(1, -1, 1)),
    "dini": SampleInVtk("Dini", settings=lambda p: {"A": p["a"], "B": p["b"]}),
    "torus": SampleInVtk("Torus", (1, 0, 2),  # VTK swaps x and y
                         lambda p: {"RingRadius": p["R"], "CrossSectionRadius": p["r"]}),
    "klein": SampleInVtk("Klein", (0, 2, 1)),  # VTK swaps y and z
    # Radius**2/2 = 1; VTK's v range is [0, pi], the same formulas over [-pi/2, pi/2] here
    "steiner": SampleInVtk("Roman", settings=lambda p: {"Radius": math.sqrt(2)}),
}


@pytest.mark.parametrize("name", sorted(SAMPLES_IN_VTK))
def test_sample_surface_matches_vtk(name):
    spec = SAMPLES_IN_VTK[name]
    s = load_surface(name)
    values = {k: p.value for k, p in s.params.items()}
    points = random_points(name, s.u, s.v)
    pts, der = kernel_evaluate(s, points)
    vpts, vder = vtk_evaluate(vtk_function(spec.cls, spec.settings(values)), points)
    ax = list(spec.axes)
    vpts, vder = vpts[:, ax], vder[:, ax + [3 + a for a in ax]]
    sign = np.array(spec.signs, dtype=np.float64)
    vpts, vder = vpts * sign, vder * np.tile(sign, 2)
    scale_s = max(1.0, float(np.max(np.abs(vpts))))
    scale_d = max(1.0, float(np.max(np.abs(vder))))
    bad = (mismatches(points, pts, vpts, VTK_RTOL * scale_s, "xyz", "VTK")
           + mismatches(points, der, vder, VTK_RTOL * scale_d, COMPONENTS, "VTK"))
    assert not bad, f"{name} vs vtkParametric{spec.cls}:\n" + "\n".join(bad[:6])
