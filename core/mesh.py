"""A crack-free adaptive tessellation within a proven distance of the surface (``paratrace mesh``).

The parameter rectangle is halved, in u or in v, as the tree of Sect. 4 halves it, until every
cell is flat within the requested distance E. What makes a cell flat is the same interval
knowledge the enclosures use (Sect. 2): ``S_u ⊇ s_u(U×V)`` and ``S_v ⊇ s_v(U×V)`` over the
cell, from the interval kernel (Eqs. 3.6–3.8).

The bound
---------
Let T be a triangle of the cell with parameter corners ``p_i`` and L the linear interpolant of s
on T (the mesh's triangle through ``s(p_i)``). For p in T with barycentric weights λ_i, the mean
value theorem per component k along the segment from ``p_i`` to p (it stays in the convex cell)
gives ``s_k(p) - s_k(p_i) = J_ik (p - p_i)`` with the row ``J_ik ∈ (S_u,k, S_v,k)``; and since
``Σ λ_i (p - p_i) = 0``, any fixed row ``m_k`` (the midpoints) may be subtracted::

    s_k(p) - L_k(p) = Σ λ_i (J_ik - m_k)(p - p_i)
    |s_k(p) - L_k(p)| <= rad(S_u,k) Δu + rad(S_v,k) Δv

with Δu, Δv the triangle's (at most the cell's) parameter widths. So ``|s(p) - L(p)| <= B`` with
``B = ‖rad(S_u) w_u + rad(S_v) w_v‖₂`` over the cell (:func:`error_bound`). It bounds the
distance both ways, each surface point s(p) having the mesh point L(p) within B and each mesh
point L(p) the surface point s(p). The widths of S_u and S_v shrink linearly with the cell, so B
falls quadratically, as the parallelepipeds' thickness does (Sect. 2). A cell whose interval
kernel raises the domain flag (a formula undefined somewhere in it) has no bound and is halved.
The vertices are the point kernel's s(p_i), rounded to the nearest double or so: the bound holds
up to that rounding (a relative 1e-15 of the surface's size).

Cracks
------
Cells of different sizes meet in T-junctions. Each cell's boundary is split at every cell corner
that lies on it (all cells' corners are shared exactly: they are dyadic points of the root
rectangle, held as integers), and a cell with such extra points is fanned from its centre; a
cell without them is cut along a diagonal. So every edge inside the rectangle belongs to exactly
two triangles. Closed surfaces (torus, sphere, Klein bottle, Möbius strip) are glued at seams:
the sides of the rectangle that the surface maps onto each other (checked numerically for the
maps ``t -> t``, ``1 - t``, ``t + 1/2``, ``1/2 - t`` (mod 1) of a side's parameter) get the union
of both sides' points, so the two sides' vertices coincide in space, one for one; merging
coincident points (:meth:`pyvista.PolyData.clean`) closes the seam. A side collapsed to one
point (a pole) needs nothing.

Examples
--------
>>> from paratrace.core.scene import load_surface
>>> m = tessellate(load_surface("sphere"), max_error=0.01)
>>> m.bound_max <= 0.01, m.triangles.shape[1]
(True, 3)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import types

from .codegen import INTERVAL_FLAG, INTERVAL_FN, INTERVAL_OUTPUTS, njit_first_class

#: Cells are dyadic: the normalised coordinates of their corners are integers over 2**LEVELS.
LEVELS = 52
#: Deepest halving per direction (a limit, counted in :attr:`Mesh.unproven` when hit).
MAX_LEVEL = 44
#: Most cells (a limit, as the tree's ``max_parts``).
MAX_CELLS = 2_000_000
#: Relative margin on the bound for the rounding of its own few operations.
_MARGIN = 1.0 + 1e-12
#: Tolerance, relative to the surface's size, under which two sides are one seam.
SEAM_TOLERANCE = 1e-9
#: The seam maps tried, on a side's normalised parameter t in [0, 1].
SEAM_MAPS = ("t", "1-t", "t+1/2", "1/2-t")


@njit_first_class(types.void(INTERVAL_FN, types.float64[:, ::1], types.float64[::1],
                             types.float64[:, ::1]), cache=True, error_model="numpy")
def _enclose_cells(interval, boxes, p, out):
    for k in range(boxes.shape[0]):
        r = interval(boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3], p)
        for j in range(INTERVAL_OUTPUTS):
            out[k, j] = r[j]


def error_bound(r: np.ndarray, wu: np.ndarray, wv: np.ndarray):
    """The bound B of the module docstring per cell, and the shares of u and v in it.

    Parameters
    ----------
    r : (n, 19) ndarray
        The interval kernel's results over the cells (18 bounds and the domain flag).
    wu, wv : (n,) ndarray
        The cells' parameter widths.

    Returns
    -------
    bound, share_u, share_v : (n,) ndarray
        ``‖rad(S_u) w_u + rad(S_v) w_v‖₂`` (``inf`` where the flag is raised or a bound is
        not finite), ``‖rad(S_u)‖ w_u`` and ``‖rad(S_v)‖ w_v``.

    Examples
    --------
    >>> r = np.zeros((1, 19)); r[0, 2:4] = (1.0, 3.0)    # x_u in [1, 3], the rest exact
    >>> error_bound(r, np.array([0.5]), np.array([1.0]))[0].tolist()
    [0.5000000000005]
    """
    b = r[:, :INTERVAL_FLAG].reshape(-1, 3, 3, 2)       # codegen's order of the bounds
    with np.errstate(invalid="ignore", over="ignore"):
        rad = 0.5 * (b[..., 1] - b[..., 0])                   # (n, 3 components, 3)
        cu = rad[:, :, 1] * wu[:, None]
        cv = rad[:, :, 2] * wv[:, None]
        bound = np.linalg.norm(cu + cv, axis=1) * _MARGIN
        share_u = np.linalg.norm(cu, axis=1)
        share_v = np.linalg.norm(cv, axis=1)
    bad = (r[:, INTERVAL_FLAG] != 0) | ~np.isfinite(bound)
    bound[bad] = np.inf
    return bound, share_u, share_v


def coordinates(lo: float, hi: float, x: np.ndarray) -> np.ndarray:
    """Parameter values of the dyadic points ``x / 2**LEVELS`` of ``[lo, hi]``, by the tree's
    own halving (``mid = lo/2 + hi/2``, repeated), so that equal points are equal doubles.

    Examples
    --------
    >>> coordinates(0.0, 3.0, np.array([0, 2**51, 2**52])).tolist()
    [0.0, 1.5, 3.0]
    """
    x = np.asarray(x, dtype=np.int64)
    shape = x.shape
    x, back = np.unique(x.ravel(), return_inverse=True)
    a = np.full(x.shape, float(lo))
    b = np.full(x.shape, float(hi))
    for bit in range(LEVELS - 1, -1, -1):
        mid = 0.5 * a + 0.5 * b
        up = (x >> bit) & 1 == 1
        a = np.where(up, mid, a)
        b = np.where(up, b, mid)
    return np.where(x >= (1 << LEVELS), float(hi), a)[back].reshape(shape)


def _unique_rows(xy: np.ndarray) -> np.ndarray:
    """The distinct rows of an (n, 2) integer array, sorted by x then y."""
    if len(xy) == 0:
        return xy
    xy = xy[np.lexsort((xy[:, 1], xy[:, 0]))]
    keep = np.ones(len(xy), bool)
    keep[1:] = np.any(xy[1:] != xy[:-1], axis=1)
    return xy[keep]


@dataclass
class Mesh:
    """A tessellation: vertices on the surface, triangles, and what was proven.

    Attributes
    ----------
    points : (n, 3) float64  the vertices, each s(u, v) exactly (the point kernel's value)
    uv : (n, 2) float64  their parameters
    normals : (n, 3) float64  unit normals ``s_u × s_v`` (at a pole, where that vanishes,
        the mean of the unit normals at the centroids of the incident triangles)
    triangles : (m, 3) int64  vertex indices, counter-clockwise in (u, v)
    cells : int  the flat cells
    bound_max : float  the largest proven distance bound of a cell (see the module docstring)
    unproven : int  cells whose bound stayed above the requested error at a limit
    seams : list  the glued sides, ``(side, side, map)`` with sides ``u_lo, u_hi, v_lo, v_hi``
    """

    points: np.ndarray
    uv: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    cells: int
    bound_max: float
    unproven: int = 0
    seams: list = field(default_factory=list)


def adaptive_cells(surface, max_error: float, params=None, tree=None,
                   max_level: int = MAX_LEVEL, max_cells: int = MAX_CELLS):
    """Halve the parameter rectangle until every cell's bound is at most ``max_error``.

    A cell that is a node of ``tree`` (a :class:`core.tree.Tree` of the same surface) is halved
    the way the tree halved it; any other cell in the direction of the larger share of its
    bound (the wider normalised side where there is no bound).

    Returns
    -------
    cells : (n, 4) int64
        ``(x0, x1, y0, y1)``: the cell is ``[x0, x1] × [y0, y1]`` in units of
        ``2**-LEVELS`` of the rectangle.
    bound : (n,) float64
        Each cell's bound.
    """
    if not max_error > 0:
        raise ValueError(f"max_error must be > 0, got {max_error!r}")
    k = surface.kernels()
    p = np.ascontiguousarray(surface._values(params), dtype=np.float64)
    p = p if p.size else np.zeros(1)
    (u0, u1), (v0, v1) = surface.u, surface.v
    full = 1 << LEVELS
    active = np.array([[0, full, 0, full]], dtype=np.int64)
    node = np.zeros(1, np.int64) if tree is not None else np.full(1, -1, np.int64)
    done, done_bound = [], []
    unproven = 0
    while len(active):
        boxes = np.empty((len(active), 4))
        boxes[:, 0] = coordinates(u0, u1, active[:, 0])
        boxes[:, 1] = coordinates(u0, u1, active[:, 1])
        boxes[:, 2] = coordinates(v0, v1, active[:, 2])
        boxes[:, 3] = coordinates(v0, v1, active[:, 3])
        r = np.empty((len(active), INTERVAL_OUTPUTS))
        _enclose_cells(k.interval, np.ascontiguousarray(boxes), p, r)
        bound, share_u, share_v = error_bound(r, boxes[:, 1] - boxes[:, 0],
                                              boxes[:, 3] - boxes[:, 2])
        width_u = active[:, 1] - active[:, 0]
        width_v = active[:, 3] - active[:, 2]
        can_u = width_u > (full >> max_level)
        can_v = width_v > (full >> max_level)
        total = sum(len(c) for c in done) + len(active)
        flat = bound <= max_error
        stuck = ~flat & ~(can_u | can_v)
        if total + int((~flat).sum()) > max_cells:
            stuck = ~flat
        unproven += int(stuck.sum())
        keep = flat | stuck
        done.append(active[keep])
        done_bound.append(bound[keep])
        split = ~keep
        act, nd = active[split], node[split]
        su, sv, cu, cv = share_u[split], share_v[split], can_u[split], can_v[split]
        wu, wv = width_u[split], width_v[split]
        finite = np.isfinite(su) & np.isfinite(sv)
        along_u = np.where(finite, su >= sv, wu >= wv)
        children = np.full((len(act), 2), -1, np.int64)
        if tree is not None:
            in_tree = nd >= 0
            ch = np.where(in_tree[:, None], tree.children[np.maximum(nd, 0)], -1)
            has = ch[:, 0] >= 0
            dom_parent = tree.domain[np.maximum(nd, 0)]
            dom_child = tree.domain[np.maximum(ch[:, 0], 0)]
            tree_u = dom_child[:, 1] != dom_parent[:, 1]
            along_u = np.where(has, tree_u, along_u)
            children = np.where(has[:, None], ch, -1)
        along_u = np.where(along_u & ~cu, False, along_u)
        along_u = np.where(~along_u & ~cv, True, along_u)
        lower, upper = act.copy(), act.copy()
        mid_u = (act[:, 0] + act[:, 1]) // 2
        mid_v = (act[:, 2] + act[:, 3]) // 2
        lower[:, 1] = np.where(along_u, mid_u, act[:, 1])
        upper[:, 0] = np.where(along_u, mid_u, act[:, 0])
        lower[:, 3] = np.where(along_u, act[:, 3], mid_v)
        upper[:, 2] = np.where(along_u, act[:, 2], mid_v)
        active = np.concatenate([lower, upper])
        node = np.concatenate([children[:, 0], children[:, 1]])
    cells = np.concatenate(done) if done else np.empty((0, 4), np.int64)
    return cells, np.concatenate(done_bound), unproven


def _ranks(values: np.ndarray):
    uniq = np.unique(values)
    return uniq, np.searchsorted(uniq, values)


def _side_points(points: np.ndarray) -> dict[str, np.ndarray]:
    """The normalised dyadic coordinates of the points on each side of the rectangle."""
    full = 1 << LEVELS
    x, y = points[:, 0], points[:, 1]
    return {"u_lo": np.unique(y[x == 0]), "u_hi": np.unique(y[x == full]),
            "v_lo": np.unique(x[y == 0]), "v_hi": np.unique(x[y == full])}


def _apply_map(name: str, t: np.ndarray) -> np.ndarray:
    """A seam map on integer side coordinates (``2**LEVELS`` is 1)."""
    full = 1 << LEVELS
    half = full >> 1
    if name == "t":
        return t
    if name == "1-t":
        return full - t
    if name == "t+1/2":
        out = (t + half) % full
        return np.concatenate([out, np.where(out == 0, full, out)[out == 0]])
    out = (half - t) % full
    return np.concatenate([out, np.where(out == 0, full, out)[out == 0]])


def _side_xy(side: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    full = 1 << LEVELS
    fixed = np.full(t.shape, 0 if side.endswith("lo") else full, np.int64)
    return (fixed, t) if side.startswith("u") else (t, fixed)


def find_seams(surface, params=None, samples: int = 17) -> list[tuple[str, str, str]]:
    """The sides of the rectangle that the surface glues together: ``(a, b, map)`` when
    ``s(side a at t) = s(side b at map(t))`` at ``samples`` points, within
    :data:`SEAM_TOLERANCE` of the surface's size. Sides collapsed to a point are left out.

    Examples
    --------
    >>> from paratrace.core.scene import load_surface
    >>> find_seams(load_surface("torus"))
    [('u_lo', 'u_hi', 't'), ('v_lo', 'v_hi', 't')]
    """
    full = 1 << LEVELS
    t = (np.arange(samples, dtype=np.int64) * full) // (samples - 1)
    t = (t >> 8) << 8
    t[-1] = full

    def at(side, tt):
        x, y = _side_xy(side, tt)
        u = coordinates(surface.u[0], surface.u[1], x)
        v = coordinates(surface.v[0], surface.v[1], y)
        with np.errstate(all="ignore"):
            return surface.evaluate(u, v, params)[0]

    sides = ("u_lo", "u_hi", "v_lo", "v_hi")
    pts = {s: at(s, t) for s in sides}
    every = np.concatenate(list(pts.values()))
    every = every[np.all(np.isfinite(every), axis=1)]
    size = float(np.linalg.norm(every.max(axis=0) - every.min(axis=0))) if len(every) else 1.0
    tol = SEAM_TOLERANCE * (size or 1.0)
    seams = []
    for i, a in enumerate(sides):
        pa = pts[a]
        if not np.all(np.isfinite(pa)) or np.ptp(pa, axis=0).max() <= tol:
            continue                                   # a pole, or undefined
        for b in sides[i:]:
            for name in SEAM_MAPS:
                if a == b and name == "t":
                    continue
                mapped = _apply_map(name, t)[:len(t)]
                pb = at(b, mapped)
                if np.all(np.linalg.norm(pa - pb, axis=1) <= tol):
                    seams.append((a, b, name))
                    break
    return seams


def triangulate(surface, cells: np.ndarray, params=None, seams=()) -> tuple:
    """Vertices and triangles of the cells without T-junction cracks (module docstring).

    Returns
    -------
    xy : (n, 2) int64  the vertices' dyadic coordinates
    triangles : (m, 3) int64
    """
    full = 1 << LEVELS
    corners = np.concatenate([cells[:, [0, 2]], cells[:, [1, 2]], cells[:, [1, 3]],
                              cells[:, [0, 3]]])
    corners = _unique_rows(corners)
    # glue the seams: each glued side gets its partner's points (until nothing changes)
    extra = []
    if seams:
        sides = _side_points(corners)
        for _ in range(4):
            changed = False
            for a, b, name in seams:
                for src, dst in ((b, a), (a, b)):            # every map is its own inverse
                    add = np.setdiff1d(_apply_map(name, sides[src]), sides[dst])
                    if add.size:
                        sides[dst] = np.union1d(sides[dst], add)
                        changed = True
            if not changed:
                break
        for side, t in sides.items():
            x, y = _side_xy(side, t)
            extra.append(np.stack([x, y], axis=1))
        corners = _unique_rows(np.concatenate([corners] + extra))
    xs, rx = _ranks(corners[:, 0])
    ys, ry = _ranks(corners[:, 1])
    # points sorted along vertical lines (x fixed, by y) and along horizontal ones
    key_v = rx * (len(ys) + 1) + ry
    order_v = np.argsort(key_v)
    key_v_sorted = key_v[order_v]
    key_h = ry * (len(xs) + 1) + rx
    order_h = np.argsort(key_h)
    key_h_sorted = key_h[order_h]
    cx0 = np.searchsorted(xs, cells[:, 0])
    cx1 = np.searchsorted(xs, cells[:, 1])
    cy0 = np.searchsorted(ys, cells[:, 2])
    cy1 = np.searchsorted(ys, cells[:, 3])

    def run(sorted_keys, line, a, b, width):
        lo = np.searchsorted(sorted_keys, line * (width + 1) + a, side="left")
        hi = np.searchsorted(sorted_keys, line * (width + 1) + b, side="right")
        return lo, hi

    # the four sides of each cell, counter-clockwise: bottom, right, top, left; each run
    # holds the side's points from its first corner up to (not including) the next one
    bl, bh = run(key_h_sorted, cy0, cx0, cx1, len(xs))
    rl, rh = run(key_v_sorted, cx1, cy0, cy1, len(ys))
    tl, th = run(key_h_sorted, cy1, cx0, cx1, len(xs))
    ll, lh = run(key_v_sorted, cx0, cy0, cy1, len(ys))
    counts = np.stack([bh - bl, rh - rl, th - tl, lh - ll], axis=1) - 1
    ring = counts.sum(axis=1)                        # points on the cell's boundary
    n_cells = len(cells)
    offsets = np.concatenate([[0], np.cumsum(ring)])
    ring_pts = np.empty(int(offsets[-1]), np.int64)
    pos = offsets[:-1].copy()
    for starts, count, order, reverse in ((bl, counts[:, 0], order_h, False),
                                          (rl, counts[:, 1], order_v, False),
                                          (th - 1, counts[:, 2], order_h, True),
                                          (lh - 1, counts[:, 3], order_v, True)):
        total = int(count.sum())
        cell_of = np.repeat(np.arange(n_cells), count)
        within = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
        src = starts[cell_of] + (-within if reverse else within)
        ring_pts[pos[cell_of] + within] = order[src]
        pos += count
    # plain cells (4 corners): two triangles along a diagonal; others: a fan from the centre
    plain = ring == 4
    r0 = offsets[:-1]
    quad = np.stack([ring_pts[r0[plain] + j] for j in range(4)], axis=1)
    tris = [quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]]
    fan_cells = np.flatnonzero(~plain)
    centres = np.stack([(cells[fan_cells, 0] + cells[fan_cells, 1]) // 2,
                        (cells[fan_cells, 2] + cells[fan_cells, 3]) // 2], axis=1)
    centre_ids = len(corners) + np.arange(len(fan_cells))
    nring = ring[fan_cells]
    cell_of = np.repeat(np.arange(len(fan_cells)), nring)
    within = np.arange(int(nring.sum())) - np.repeat(np.cumsum(nring) - nring, nring)
    a = ring_pts[r0[fan_cells][cell_of] + within]
    b = ring_pts[r0[fan_cells][cell_of] + (within + 1) % nring[cell_of]]
    tris.append(np.stack([centre_ids[cell_of], a, b], axis=1))
    xy = np.concatenate([corners, centres]) if len(centres) else corners
    assert xy[:, 0].max(initial=0) <= full
    return xy, np.concatenate(tris).astype(np.int64)


def surface_mesh(surface, xy: np.ndarray, triangles: np.ndarray, params=None):
    """Points, (u, v) and unit normals at the dyadic vertices ``xy``; triangles whose vertices
    are not all finite (a formula undefined there) are dropped."""
    u = coordinates(surface.u[0], surface.u[1], xy[:, 0])
    v = coordinates(surface.v[0], surface.v[1], xy[:, 1])
    return points_normals(surface, u, v, triangles, params)


def points_normals(surface, u, v, triangles, params=None):
    """``(points, uv, normals, triangles)`` at parameters ``(u, v)`` (see :class:`Mesh`)."""
    with np.errstate(all="ignore"):
        s, su, sv = surface.evaluate(u, v, params)
    finite = np.all(np.isfinite(s), axis=1)
    triangles = triangles[np.all(finite[triangles], axis=1)]
    n = np.cross(su, sv)
    length = np.linalg.norm(n, axis=1)
    bad = ~(length > 0) | ~np.isfinite(length)
    if bad.any():
        # where s_u x s_v vanishes (a pole, a cusp): the mean of the unit normals at the
        # parameter centroids of the incident triangles, else of their plane normals
        near = triangles[np.any(bad[triangles], axis=1)]
        cu, cv = u[near].mean(axis=1), v[near].mean(axis=1)
        with np.errstate(all="ignore"):
            _, tu, tv = surface.evaluate(cu, cv, params)
            face = np.cross(tu, tv)
            a, b, c = (s[near[:, j]] for j in range(3))
            plane = np.cross(b - a, c - a)
            for f in (face, plane):
                f /= np.linalg.norm(f, axis=1)[:, None]
        for f in (face, plane):
            f[~np.all(np.isfinite(f), axis=1)] = 0.0
            acc = np.zeros_like(s)
            for j in range(3):
                np.add.at(acc, near[:, j], f)
            fill = bad & (np.linalg.norm(acc, axis=1) > 0)
            n[fill] = acc[fill]
            bad &= ~fill
    length = np.linalg.norm(n, axis=1)
    with np.errstate(all="ignore"):
        n = np.where(length[:, None] > 0, n / length[:, None], 0.0)
    n[~np.isfinite(n)] = 0.0
    return s, np.stack([u, v], axis=1), n, triangles


def tessellate(surface, max_error: float, params=None, tree=None,
               max_level: int = MAX_LEVEL, max_cells: int = MAX_CELLS) -> Mesh:
    """The adaptive, crack-free tessellation within ``max_error`` of the surface.

    Parameters
    ----------
    surface : core.scene.Surface
    max_error : float
        The largest distance (in the surface's units) between the mesh and the surface, both
        ways; proven by the bound of the module docstring.
    params : dict or sequence, optional
        Parameter values; default the surface's own.
    tree : core.tree.Tree, optional
        A tree of the surface: cells follow its halvings where it has them.

    Returns
    -------
    Mesh

    Examples
    --------
    >>> from paratrace.core.scene import load_surface
    >>> torus = load_surface("torus")
    >>> coarse, fine = tessellate(torus, 0.01), tessellate(torus, 0.0025)
    >>> 3 < len(fine.triangles) / len(coarse.triangles) < 5      # B falls like h**2
    True
    """
    cells, bound, unproven = adaptive_cells(surface, max_error, params, tree, max_level,
                                            max_cells)
    seams = find_seams(surface, params)
    xy, triangles = triangulate(surface, cells, params, seams)
    points, uv, normals, triangles = surface_mesh(surface, xy, triangles, params)
    return Mesh(points, uv, normals, triangles, len(cells),
                float(bound.max()) if len(bound) else 0.0, unproven, seams)
