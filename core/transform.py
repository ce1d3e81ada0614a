"""Placing a surface in a scene: an affine map p ↦ A·p + b, and rays taken into the surface.

A ``[[surface]]`` of a scene is scaled, rotated and translated, in that order
(p' = T·R·S·p, docs/formats.rst "Scene files"), or placed by a full ``matrix``. The surface's
formulas, its tree of enclosures (Sect. 2 and 4 of Barth, Lieger and Schindler 1994) and the
certified reference stay in the surface's own frame. A ray ``o + t·d`` of the scene is taken
into that frame once, in floating point, as ``o' = A⁻¹(o − b)``, ``d' = A⁻¹·d`` — **not**
renormalised, so that the ray parameter ``t`` of a hit is the scene's ``t`` — and the tracer
and the reference both trace that same float ray: whatever they prove about it holds for the
ray that is traced, and the rounding of the transformation itself (a few ulps of ``o`` and
``d``) moves the hit as little as it moves any ray. Hit points map back by ``A``, tangent
vectors by ``A``, normals by the inverse transpose ``A⁻ᵀ`` (s_u × s_v of the placed surface
is ``det(A)·A⁻ᵀ(s_u × s_v)``).

Examples
--------
>>> t = Transform.compose(scale=(2.0, 2.0, 2.0), translate=(1.0, 0.0, 0.0))
>>> t.point(np.array([[1.0, 1.0, 1.0]])).tolist()
[[3.0, 2.0, 2.0]]
>>> o, d = t.to_surface(np.array([[3.0, 2.0, 2.0]]), np.array([[0.0, 0.0, 1.0]]))
>>> o.tolist(), d.tolist()
([[1.0, 1.0, 1.0]], [[0.0, 0.0, 0.5]])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Largest condition number of a placement's linear part: beyond it the inverse map that
#: takes rays into the surface's frame loses more than 4 of a double's 16 digits.
MAX_CONDITION = 1e12


def apply(m: np.ndarray, x) -> np.ndarray:
    """``m·x`` for each row ``x`` of an ``(..., 3)`` array, as three elementwise products and
    sums in a fixed order: the same bits for a ray whether it is transformed alone or with
    others (a BLAS product may sum in another order for another shape), so that the tracer
    and the reference trace the very same float ray."""
    x = np.asarray(x, dtype=np.float64)
    return (x[..., 0, None] * m[:, 0] + x[..., 1, None] * m[:, 1]) + x[..., 2, None] * m[:, 2]


class TransformError(ValueError):
    """A placement that is not an invertible affine map (the text says why)."""


def axis_angle(degrees: float, axis) -> np.ndarray:
    """The rotation by ``degrees`` about ``axis`` (right-handed; Rodrigues' formula).

    Examples
    --------
    >>> np.round(axis_angle(90.0, (0, 0, 1)) @ [1.0, 0.0, 0.0], 12).tolist()
    [0.0, 1.0, 0.0]
    """
    a = np.asarray(axis, dtype=np.float64)
    norm = float(np.linalg.norm(a))
    if not (math.isfinite(norm) and norm > 0.0):
        raise TransformError("the rotation axis must be a non-zero finite vector")
    x, y, z = a / norm
    th = math.radians(degrees)
    c, s = math.cos(th), math.sin(th)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return c * np.eye(3) + s * k + (1.0 - c) * np.outer((x, y, z), (x, y, z))


def euler(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """Rotations by ``x``, then ``y``, then ``z`` degrees about the scene's axes: Rz·Ry·Rx.

    Examples
    --------
    >>> np.round(euler(z=90.0) @ [1.0, 0.0, 0.0], 12).tolist()
    [0.0, 1.0, 0.0]
    """
    return axis_angle(z, (0, 0, 1)) @ axis_angle(y, (0, 1, 0)) @ axis_angle(x, (1, 0, 0))


@dataclass(frozen=True, eq=False)
class Transform:
    """The affine map p ↦ ``linear``·p + ``offset`` from a surface's frame to the scene's.

    ``linear`` is 3×3; its inverse is computed once. :data:`IDENTITY` is the placement of a
    surface without transforms, and a pure translation keeps ``linear`` the identity, so that
    rays are only shifted (bit for bit as before transforms existed).
    """

    linear: np.ndarray
    offset: np.ndarray

    def __post_init__(self):
        a = np.array(self.linear, dtype=np.float64).reshape(3, 3)
        b = np.array(self.offset, dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise TransformError("the transform's numbers must be finite")
        cond = np.linalg.cond(a) if np.any(a) else math.inf
        if not cond <= MAX_CONDITION:
            raise TransformError(f"the linear part is singular or nearly so (condition "
                                 f"number {cond:.3g} > {MAX_CONDITION:.0e})")
        object.__setattr__(self, "linear", a)
        object.__setattr__(self, "offset", b)
        object.__setattr__(self, "inverse", np.linalg.inv(a))
        object.__setattr__(self, "is_shift", bool(np.array_equal(a, np.eye(3))))

    @classmethod
    def compose(cls, scale=(1.0, 1.0, 1.0), rotation=None,
                translate=(0.0, 0.0, 0.0)) -> Transform:
        """T·R·S: scale per axis, then rotate (a 3×3 matrix, e.g. :func:`euler`), then
        translate."""
        r = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        return cls(r @ np.diag(np.asarray(scale, dtype=np.float64)), translate)

    @classmethod
    def from_matrix(cls, rows) -> Transform:
        """A 3×4 or 4×4 row-major matrix [A | b] (a 4×4's last row must be 0 0 0 1)."""
        m = np.asarray(rows, dtype=np.float64)
        if m.shape == (4, 4):
            if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
                raise TransformError("the last row of a 4x4 matrix must be [0, 0, 0, 1] "
                                     "(an affine map, no projection)")
            m = m[:3]
        if m.shape != (3, 4):
            raise TransformError("must be 3 or 4 rows of 4 numbers")
        return cls(m[:, :3], m[:, 3])

    @property
    def scale_factor(self) -> float:
        """How much the map stretches lengths at most (the largest singular value)."""
        return float(np.linalg.norm(self.linear, 2))

    def to_surface(self, origins, directions):
        """Rays ``o + t·d`` of the scene as rays of the surface's frame with the same ``t``
        (the direction is not renormalised); arrays ``(n, 3)``."""
        o = np.asarray(origins, dtype=np.float64) - self.offset
        d = np.asarray(directions, dtype=np.float64)
        if self.is_shift:
            return o, d
        return apply(self.inverse, o), np.ascontiguousarray(apply(self.inverse, d))

    def point(self, p) -> np.ndarray:
        """Points of the surface's frame in the scene: A·p + b."""
        p = np.asarray(p, dtype=np.float64)
        return (p if self.is_shift else apply(self.linear, p)) + self.offset

    def vector(self, v) -> np.ndarray:
        """Tangent vectors (s_u, s_v, s_uu, …) of the surface's frame in the scene: A·v."""
        v = np.asarray(v, dtype=np.float64)
        return v if self.is_shift else apply(self.linear, v)

    def normal(self, n) -> np.ndarray:
        """Normals (s_u × s_v) of the surface's frame in the scene: A⁻ᵀ·n, a normal of the
        placed surface (not unit; the sign kept for det A > 0, flipped for a mirror map)."""
        n = np.asarray(n, dtype=np.float64)
        if self.is_shift:
            return n
        m = apply(self.inverse.T, n)
        return -m if np.linalg.det(self.linear) < 0 else m

    def box(self, lo, hi):
        """An axis box around the image of the box ``[lo, hi]`` (its 8 corners mapped)."""
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        if self.is_shift:
            return lo + self.offset, hi + self.offset
        with np.errstate(invalid="ignore", over="ignore"):
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                for z in (lo[2], hi[2])])
            p = self.point(corners)
        return p.min(axis=0), p.max(axis=0)


#: The placement of a surface without transforms.
IDENTITY = Transform(np.eye(3), np.zeros(3))
