"""The inspector's geometry: one part's enclosure step by step (Sect. 2, Figs. 2–5 of Barth,
Lieger and Schindler 1994), and one ray's way through the tree with its Newton iterates
(Sect. 4).

:func:`part_construction` draws what Sect. 2 builds for a part U×V with centre (u0, v0):
the u- and v-lines through the centre (Fig. 2), the boxes at their ends
``S0 + (U_end - u0)·S_u(U×{v0})`` and ``S0 + (V_end - v0)·S_v({u0}×V)`` (yellow in Fig. 2),
the four corner boxes of Eq. (2.8) (red in Fig. 3) and the enclosing parallelepiped (Fig. 5).
The end boxes are computed here from the part's record in plain floating point: they are
for drawing, not for any test (the tree's slabs are the rigorous ones).

:func:`ray_geometry` draws what the tracer itself did for one ray, from its event log
(:func:`core.intersect.trace_logged`, :mod:`core.ray_log`): the nodes whose enclosure the
ray was tested against, those it entered, the leaves where Newton ran, the iterates
``s(u_k, v_k)`` of every Newton run from its start point, and where no one-root proof settled
a leaf — the grazing rays — the sub-parts its retry enclosed afresh (their interval boxes).
The summary names the proof that settled each leaf.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv

from ..core import enclosure as enc
from .gui_views import finite_frames, hexahedra, part_patch, placed_boxes, placement


def _scaled(d: float, rec: np.ndarray, at: int) -> np.ndarray:
    """``d · S`` for the interval vector at ``rec[at:at+6]``, as (3, 2) bounds."""
    s = rec[at:at + 6].reshape(3, 2) * d
    return np.sort(s, axis=1)


def line_end_boxes(record: np.ndarray) -> np.ndarray:
    """The boxes at the ends of the u-line and the v-line through the centre (Fig. 2):
    ``(4, 3, 2)`` bounds for (u_lo, v0), (u_hi, v0), (u0, v_lo), (u0, v_hi)."""
    s0 = record[enc.S0:enc.S0 + 6].reshape(3, 2)
    out = []
    for d in (record[enc.DU], record[enc.DU + 1]):
        out.append(s0 + _scaled(d, record, enc.SU_LINE))
    for d in (record[enc.DV], record[enc.DV + 1]):
        out.append(s0 + _scaled(d, record, enc.SV_LINE))
    return np.array(out)


@dataclass
class PartConstruction:
    """Meshes and numbers of one part's enclosure (everything already translated).

    Attributes
    ----------
    enclosure : core.enclosure.PartEnclosure
    patch : the surface over the part
    lines : the u- and v-lines through the centre (polylines)
    line_boxes : grid of the 4 boxes at the lines' ends (Fig. 2)
    corner_boxes : grid of the 4 corner boxes (Eq. 2.8, Fig. 3)
    parallelepiped : grid of the one enclosing parallelepiped (Fig. 5), or None if unbounded
    summary : one line of text for the status panel
    """

    enclosure: object
    patch: object
    lines: object
    line_boxes: object
    corner_boxes: object
    parallelepiped: object
    summary: str


def part_construction(surface, domain, params=None, translate=(0.0, 0.0, 0.0),
                      enclosure: str = "parallelepiped", label: str = "part"
                      ) -> PartConstruction:
    """What Sect. 2 constructs for the part ``domain = [u_lo, u_hi, v_lo, v_hi]``.

    Examples
    --------
    >>> from paratrace.core.scene import load_surface
    >>> c = part_construction(load_surface("sphere"), [0.5, 1.0, 1.0, 1.5])
    >>> c.corner_boxes.n_cells, c.line_boxes.n_cells
    (4, 4)
    """
    kernels = surface.kernels()
    values = surface._values(params) if params is not None else surface.param_values
    e = enc.enclose_part(kernels, (domain[0], domain[1]), (domain[2], domain[3]), values,
                         enclosure)
    tr = placement(translate)
    rec = e.record
    ends = line_end_boxes(rec)
    corners = e.corners
    ok_ends = np.all(np.isfinite(ends), axis=(1, 2))
    ok_corners = np.all(np.isfinite(corners), axis=(1, 2))
    line_boxes = placed_boxes(ends[ok_ends], tr, {"which": np.flatnonzero(ok_ends)})
    corner_grid = placed_boxes(corners[ok_corners], tr, {"which": np.flatnonzero(ok_corners)})
    origin, edges = e.frame()
    with np.errstate(all="ignore"):
        origin = tr.point(np.asarray(origin).reshape(1, 3))
        edges = tr.vector(np.asarray(edges).reshape(1, 3, 3))
    pp = hexahedra(origin, edges) if finite_frames(origin, edges)[0] else None
    u0, v0 = 0.5 * (domain[0] + domain[1]), 0.5 * (domain[2] + domain[3])
    t = np.linspace(0.0, 1.0, 33)
    uu = np.concatenate([domain[0] + t * (domain[1] - domain[0]), np.full_like(t, u0)])
    vv = np.concatenate([np.full_like(t, v0), domain[2] + t * (domain[3] - domain[2])])
    with np.errstate(all="ignore"):
        pts, _, _ = surface.evaluate(uu, vv, params)
    with np.errstate(all="ignore"):
        pts = tr.point(np.asarray(pts, dtype=np.float64).reshape(-1, 3))
    lines = pv.MultipleLines(pts[:33]) + pv.MultipleLines(pts[33:]) \
        if np.all(np.isfinite(pts)) else pv.PolyData()
    patch = part_patch(surface, domain, params, tr)
    box_vol = e.box_volume
    vol = e.volume
    gain = f"; axis box / {enclosure} volume {box_vol / vol:.3g}" \
        if vol > 0 and np.isfinite(box_vol) and enclosure != "box" else ""
    summary = (f"{label}: u in [{domain[0]:.4g}, {domain[1]:.4g}], v in [{domain[2]:.4g}, "
               f"{domain[3]:.4g}]\ncorner ratio {e.ratio:.3g}; {enclosure} volume {vol:.3g}\n"
               f"thickness {e.thickness:.3g}{gain}")
    return PartConstruction(e, patch, lines, line_boxes, corner_grid, pp, summary)


@dataclass
class RayGeometry:
    """Meshes and numbers of one ray's traversal (everything in world coordinates).

    Attributes
    ----------
    tested : grid of the nodes whose enclosure the ray was tested against
    entered : grid of the nodes the ray entered (a subset of ``tested``)
    iterated : grid of the leaves where Newton ran
    retried : grid of the interval boxes of the sub-parts that retries enclosed afresh
        (cell array ``newton``: 1 where Newton ran in it)
    ray : the ray as a line, from the eye to the hit (or past the scene)
    iterates : points ``s(u_k, v_k)`` of every Newton run (the leaves' and the sub-parts'),
        in order, with ``step`` and ``run`` arrays
    hit : the hit point (3,) or None
    proofs : how many leaves each one-root proof settled (:data:`core.ray_log.PROOFS`)
    summary : a few lines of text
    """

    tested: object
    entered: object
    iterated: object
    retried: object
    ray: object
    iterates: object
    hit: object
    proofs: dict
    summary: str


def _node_grid(trees_frames, ids_per_surface) -> pv.UnstructuredGrid:
    origin, edges, node, surf = [], [], [], []
    for k, ids in enumerate(ids_per_surface):
        o, e, ok = trees_frames[k]
        ids = np.asarray(sorted(set(ids)), dtype=np.int64)
        ids = ids[ok[ids]] if ids.size else ids
        origin.append(o[ids])
        edges.append(e[ids])
        node.append(ids)
        surf.append(np.full(len(ids), k, np.int64))
    return hexahedra(np.concatenate(origin).reshape(-1, 3),
                     np.concatenate(edges).reshape(-1, 3, 3),
                     {"node_id": np.concatenate(node), "surface": np.concatenate(surf)})


def _retried_grid(paths, translates) -> pv.UnstructuredGrid:
    """The interval boxes of the retries' sub-parts of every surface, placed."""
    grids = []
    for k, path in enumerate(paths):
        parts = [p for leaf in path["leaves"] for p in leaf["retry"] if p["box"] is not None]
        parts = [p for p in parts if np.all(np.isfinite(p["box"]))]
        if parts:
            grids.append(placed_boxes(np.array([p["box"] for p in parts]), translates[k],
                                      {"newton": np.array([bool(p["path"]) for p in parts],
                                                          dtype=np.int64),
                                       "surface": np.full(len(parts), k, np.int64)}))
    if not grids:
        return pv.UnstructuredGrid()
    return grids[0] if len(grids) == 1 else pv.merge(grids)


def _runs(path) -> list:
    """The Newton runs of one surface's walk, in order: each leaf's, then its sub-parts'."""
    runs = []
    for leaf in path["leaves"]:
        if leaf["path"]:
            runs.append(leaf)
        runs.extend(p for p in leaf["retry"] if p["path"])
    return runs


def _proof_counts(paths) -> dict:
    counts: dict = {}
    for path in paths:
        for leaf in path["leaves"]:
            if leaf["proof"] is not None:
                counts[leaf["proof"]] = counts.get(leaf["proof"], 0) + 1
    return counts


def _retry_line(paths) -> str:
    """What the retries did: sub-parts enclosed, missed, proven alone, split, given up."""
    parts = [p for path in paths for leaf in path["leaves"] for p in leaf["retry"]]
    if not parts:
        return ""
    verdicts: dict = {}
    for p in parts:
        key = (p["verdict"] or "?").split(" (")[0]
        verdicts[key] = verdicts.get(key, 0) + 1
    enclosed = sum(p["box"] is not None for p in parts)
    what = ", ".join(f"{n} {v}" for v, n in sorted(verdicts.items()))
    return f"retry: {len(parts)} sub-parts ({enclosed} enclosed afresh): {what}"


def _how_hit(path, best) -> str:
    """The hit, the Newton steps of the run that found it, and where that run was (its
    leaf's proof is on the line above)."""
    at = f"hit t = {best[0]:.6g} at (u, v) = ({best[1]:.5g}, {best[2]:.5g})"
    if path["search"] == "nearer":
        return f"{at}, found by the certified search of the unsettled parts"
    for leaf in reversed(path["leaves"]):
        parts = [p for p in leaf["retry"] if p["best"]]
        if parts or leaf["best"]:
            run = parts[-1] if parts else leaf
            where = f", in a retried sub-part of leaf {leaf['node']}" if parts else ""
            return f"{at} after {run['steps']} Newton steps{where}"
    return at


def ray_geometry(paths, trees_frames, surfaces, params, translates, origin, direction,
                 far: float, label: str = "ray") -> RayGeometry:
    """Geometry of one ray from the :func:`core.intersect.trace_logged` walk of every
    surface (``paths[k]``, traced in the surface's frame: the ray taken there by
    ``translates[k]``, a :class:`core.transform.Transform` or a translation).

    ``trees_frames[k]`` is ``(origin, edges, drawable)`` of tree k's enclosures, already
    placed; ``far`` is how long the ray is drawn when it misses.
    """
    origin = np.asarray(origin, dtype=np.float64)
    direction = np.asarray(direction, dtype=np.float64)
    best, best_k = None, -1
    for k, path in enumerate(paths):
        if path["hit"] is not None and (best is None or path["hit"][0] < best[0]):
            best, best_k = path["hit"], k
    tested = _node_grid(trees_frames, [p["visited"] for p in paths])
    entered = _node_grid(trees_frames, [p["entered"] for p in paths])
    iterated = _node_grid(trees_frames, [[leaf["node"] for leaf in p["leaves"] if leaf["path"]]
                                         for p in paths])
    points, steps, runs = [], [], []
    n_runs = 0
    for k, path in enumerate(paths):
        for run in _runs(path):
            uvt = np.asarray(run["path"], dtype=np.float64).reshape(-1, 3)
            with np.errstate(all="ignore"):
                s, _, _ = surfaces[k].evaluate(uvt[:, 0], uvt[:, 1], params[k])
                s = placement(translates[k]).point(
                    np.asarray(s, dtype=np.float64).reshape(-1, 3))
            ok = np.all(np.isfinite(s), axis=1)
            points.append(s[ok])
            steps.append(np.arange(len(uvt))[ok])
            runs.append(np.full(int(ok.sum()), n_runs))
            n_runs += 1
    if points:
        iterates = pv.PolyData(np.concatenate(points))
        iterates.point_data["step"] = np.concatenate(steps)
        iterates.point_data["run"] = np.concatenate(runs)
        # one polyline per Newton run: the path from its start point to its end
        lines, first = [], 0
        for run in points:
            if len(run) > 1:
                lines.append(np.concatenate([[len(run)], first + np.arange(len(run))]))
            first += len(run)
        if lines:
            iterates.lines = np.concatenate(lines)
    else:
        iterates = pv.PolyData()
    hit = None if best is None else origin + best[0] * direction
    end = hit if hit is not None else origin + far * direction
    ray = pv.Line(origin, end)
    n_tested = sum(len(p["visited"]) for p in paths)
    n_entered = sum(len(p["entered"]) for p in paths)
    newton = [leaf for p in paths for leaf in p["leaves"] if leaf["path"]]
    failed = sum(1 for leaf in newton if not leaf["converged"])
    proofs = _proof_counts(paths)
    lines = [f"{label}: {n_tested} enclosures tested, {n_entered} entered, {len(newton)} "
             f"leaves iterated ({failed} failed)"]
    if proofs:
        lines.append("leaves settled by: " + ", ".join(f"{name} {n}" for name, n in
                                                        sorted(proofs.items())))
    retry = _retry_line(paths)
    if retry:
        lines.append(retry)
    unsettled = sum(len(p["unsettled"]) for p in paths)
    if unsettled:
        search = {p["search"] for p in paths} - {None}
        lines.append(f"{unsettled} parts unsettled; certified search: "
                     f"{', '.join(sorted(search)) or 'not run'}")
    if any(p["dropped"] for p in paths):
        lines.append(f"log full: {sum(p['dropped'] for p in paths)} events not shown")
    lines.append(_how_hit(paths[best_k], best) if best is not None else "no hit")
    return RayGeometry(tested, entered, iterated, _retried_grid(paths, translates), ray,
                       iterates, hit, proofs, "\n".join(lines))
