"""Judging the fast tracer by the certified reference, ray by ray (``paratrace verify``).

Every primary ray of the image is traced twice: by the tree and Newton's iteration
(:mod:`core.intersect`), and by the interval branch-and-prune of :mod:`core.reference`, which
proves its answers. Per ray, over all surfaces of the scene:

* **missed** — the reference proves a hit, the tracer found none;
* **false hit** — the reference proves there is no hit, the tracer reports one;
* **wrong depth** — both hit, but the tracer's t lies outside the reference's certified
  enclosure ``[t_lo, t_hi]`` of the nearest hit by more than ``depth_tolerance`` times the
  scene's size (a farther root, the grazing-ray trap of DESIGN.md);
* **undecided** — the reference could not decide (an exactly tangent ray, a ray through a
  pole or a seam): not judged, counted.

The normal error is the angle between the tracer's normal and the surface normal at the
reference's (u, v), both taken as lines (the surfaces are two-sided), over rays where both
hit the same surface at the same depth.
"""

from __future__ import annotations

import math
import time

import numpy as np

from core.camera import primary_rays
from core.intersect import trace
from core.reference import HIT, MISS, UNDECIDED, ReferenceOptions, reference_trace

#: A depth counts as right within this share of the scene's size (beyond the certified
#: enclosure of the reference).
DEPTH_TOLERANCE = 1e-9


def verify(prep, width: int, height: int, reference_options: ReferenceOptions | None = None,
           progress=None) -> dict:
    """Compare the tracer with the reference on the primary rays of a prepared scene.

    Returns the statistics of DESIGN.md's ``verify --json`` (``missed``, ``false_hits``,
    ``depth_error_max``, ``normal_error_deg_max``) and more, with ``pixels`` listing up to 20
    failing pixels ``(column, row, kind)``.
    """
    origin, dirs = primary_rays(prep.camera, width, height)
    d = np.ascontiguousarray(dirs.reshape(-1, 3))
    n = len(d)
    fast_t = np.full(n, np.inf)
    fast_n = np.full((n, 3), np.nan)
    fast_k = np.full(n, -1)
    ref_status = np.full(n, MISS, np.int8)
    ref_lo = np.full(n, np.inf)
    ref_hi = np.full(n, np.inf)
    ref_uv = np.full((n, 2), np.nan)
    ref_k = np.full(n, -1)
    start = time.perf_counter()
    fast_seconds = 0.0
    boxes = 0
    for k, (placed, tree, kern) in enumerate(zip(prep.scene.surfaces, prep.trees,
                                                prep.kernels, strict=True)):
        o = np.asarray(origin) - np.asarray(placed.translate)
        t0 = time.perf_counter()
        hits, _ = trace(tree, kern, o[None], d, 0.0, np.inf, prep.trace_options)
        fast_seconds += time.perf_counter() - t0
        better = hits[:, 0] < fast_t
        fast_t[better] = hits[better, 0]
        fast_n[better] = hits[better, 3:6]
        fast_k[better] = k
        s = placed.surface
        domain = (s.u[0], s.u[1], s.v[0], s.v[1])
        ref = reference_trace(kern, tree.params, domain, o, d, 0.0, np.inf,
                              reference_options)
        boxes += int(ref.boxes.sum())
        _combine(ref, k, ref_status, ref_lo, ref_hi, ref_uv, ref_k)
        if progress is not None:
            progress(k + 1, len(prep.scene.surfaces))
    seconds = time.perf_counter() - start
    fast_hit = np.isfinite(fast_t)
    proven_hit = ref_status == HIT
    proven_miss = ref_status == MISS
    missed = proven_hit & ~fast_hit
    false_hit = proven_miss & fast_hit
    both = proven_hit & fast_hit
    excess = np.zeros(n)
    excess[both] = np.maximum(0.0, np.maximum(fast_t[both] - ref_hi[both],
                                              ref_lo[both] - fast_t[both]))
    wrong = both & (excess > DEPTH_TOLERANCE * prep.size)
    depth_err = float(np.max(np.abs(fast_t[both] - 0.5 * (ref_lo[both] + ref_hi[both])),
                             initial=0.0))
    normal_err = _normal_error(prep, ref_uv, ref_k, fast_n, fast_k, both & ~wrong)
    bad = np.flatnonzero(missed | false_hit | wrong)
    kinds = np.where(missed, "missed", np.where(false_hit, "false hit", "wrong depth"))
    return {
        "scene": prep.scene.name, "width": width, "height": height, "rays": n,
        "hits": int(proven_hit.sum()), "missed": int(missed.sum()),
        "false_hits": int(false_hit.sum()), "wrong_depth": int(wrong.sum()),
        "undecided": int((ref_status == UNDECIDED).sum()),
        "depth_error_max": depth_err,
        "depth_error_max_relative": depth_err / prep.size,
        "depth_excess_max": float(excess.max(initial=0.0)),
        "normal_error_deg_max": normal_err,
        "reference_boxes_per_ray": boxes / n if n else 0.0,
        "trace_seconds": fast_seconds, "verify_seconds": seconds,
        "pixels": [(int(i % width), int(i // width), str(kinds[i])) for i in bad[:20]],
        "passed": bool(not bad.size),
    }


def _combine(ref, k, status, lo, hi, uv, which):
    """Fold surface k's reference results into the nearest-over-surfaces knowledge."""
    for i in np.flatnonzero(ref.status != MISS):
        if ref.status[i] == HIT:
            if status[i] == MISS or ref.t_hi[i] < lo[i]:
                status[i], lo[i], hi[i] = HIT, ref.t_lo[i], ref.t_hi[i]
                uv[i] = (ref.u[i], ref.v[i])
                which[i] = k
            elif status[i] == HIT and ref.t_lo[i] > hi[i]:
                pass                              # farther than the known nearest
            else:                                 # overlapping: which is nearer is unknown
                status[i] = UNDECIDED
                lo[i] = min(lo[i], ref.t_lo[i])
        else:                                     # undecided: nothing before t_lo
            if status[i] == HIT and hi[i] < ref.t_lo[i]:
                continue
            status[i] = UNDECIDED
            lo[i] = min(lo[i], ref.t_lo[i])


def _normal_error(prep, ref_uv, ref_k, fast_n, fast_k, sel) -> float:
    """Largest angle (degrees) between the tracer's and the reference's normal lines."""
    worst = 0.0
    for k, placed in enumerate(prep.scene.surfaces):
        idx = np.flatnonzero(sel & (ref_k == k) & (fast_k == k))
        if not idx.size:
            continue
        params = prep.trees[k].params
        _, su, sv = placed.surface.kernels().evaluate(ref_uv[idx, 0], ref_uv[idx, 1], params)
        nr = np.cross(su, sv)
        nf = fast_n[idx]
        ok = (np.linalg.norm(nr, axis=1) > 0) & (np.linalg.norm(nf, axis=1) > 0)
        if not ok.any():
            continue
        # the angle between the lines, as atan2(|a × b|, |a · b|): accurate near 0
        cross = np.linalg.norm(np.cross(nr[ok], nf[ok]), axis=1)
        dot = np.abs(np.einsum("ij,ij->i", nr[ok], nf[ok]))
        worst = max(worst, float(np.degrees(np.arctan2(cross, dot)).max()))
    return worst if math.isfinite(worst) else 180.0
