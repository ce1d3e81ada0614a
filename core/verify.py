"""Judging the fast tracer by the certified reference, ray by ray (``paratrace verify``).

Every primary ray of the image is traced twice: by the tree and Newton's iteration
(:mod:`core.intersect`), and by the interval branch-and-prune of :mod:`core.reference`, which
proves its answers. Per ray, over all surfaces of the scene:

* **missed** — the reference proves a hit, the tracer found none;
* **false hit** — the reference proves there is no hit, the tracer reports one;
* **wrong depth** — both hit, but the tracer's t lies outside the reference's certified
  enclosure ``[t_lo, t_hi]`` of the nearest hit by more than ``depth_tolerance`` times the
  scene's size (a farther root, the grazing-ray trap of docs/method.rst);
* **undecided** — the reference could not decide (an exactly tangent ray, a ray through a
  pole or a seam, a root on the edge of the set where the formulas are defined): not
  judged, counted.

The verdict: **passed** when no ray is missed, false or at a wrong depth *and* at most
:data:`UNDECIDED_SHARE` of the rays are undecided; with no failing ray but more undecided
rays than that, the check is **inconclusive** (``passed`` is False, ``verdict`` says why):
a picture that the reference could mostly not judge has not been verified.

The normal error is the angle between the tracer's normal and the surface normal at the
reference's (u, v), both taken as lines (the surfaces are two-sided), over rays where both
hit the same surface at the same depth.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .camera import primary_rays, row_norms
from .reference import HIT, MISS, UNDECIDED, ReferenceOptions, reference_trace
from .render import bands, nearest
from .scene import SceneError

#: A depth counts as right within this share of the scene's size (beyond the certified
#: enclosure of the reference).
DEPTH_TOLERANCE = 1e-9
#: Largest share of undecided rays (over all rays) with which a verify can pass.
UNDECIDED_SHARE = 0.02


@dataclass
class Reference:
    """The certified nearest hit of every ray over all surfaces of a scene."""

    status: np.ndarray      # (n,) int8: MISS, HIT or UNDECIDED
    t_lo: np.ndarray        # (n,) no hit before t_lo
    t_hi: np.ndarray        # (n,) for a HIT: the nearest hit is in [t_lo, t_hi]
    uv: np.ndarray          # (n, 2) parameters of the certified hit
    surface: np.ndarray     # (n,) index of its surface, -1 for none
    boxes: int              # work: boxes examined
    seconds: float

    @classmethod
    def join(cls, parts) -> Reference:
        """The references of consecutive sets of rays, as one (work and time summed)."""
        parts = list(parts)
        return cls(*(np.concatenate([getattr(r, f) for r in parts])
                     for f in ("status", "t_lo", "t_hi", "uv", "surface")),
                   sum(r.boxes for r in parts), sum(r.seconds for r in parts))


@dataclass
class Fast:
    """The tracer's nearest hit of every ray over all surfaces of a scene."""

    t: np.ndarray           # (n,) inf for a miss
    normal: np.ndarray      # (n, 3) unnormalised
    surface: np.ndarray     # (n,) -1 for a miss
    counts: np.ndarray      # (n, 4) per-ray counters of core.intersect
    seconds: float

    @classmethod
    def join(cls, parts) -> Fast:
        """The tracer's hits of consecutive sets of rays, as one (times summed)."""
        parts = list(parts)
        return cls(*(np.concatenate([getattr(r, f) for r in parts])
                     for f in ("t", "normal", "surface", "counts")),
                   sum(r.seconds for r in parts))


def reference_hits(prep, origin, dirs, options: ReferenceOptions | None = None,
                   progress=None) -> Reference:
    """Certified nearest hits of rays ``origin + t dirs`` (one origin) in a prepared scene."""
    n = len(dirs)
    status = np.full(n, MISS, np.int8)
    lo = np.full(n, np.inf)
    hi = np.full(n, np.inf)
    uv = np.full((n, 2), np.nan)
    which = np.full(n, -1)
    boxes = 0
    start = time.perf_counter()
    for k, (placed, tree, kern) in enumerate(zip(prep.scene.surfaces, prep.trees,
                                                prep.kernels, strict=True)):
        # the very rays the tracer traces in the surface's frame (core.transform)
        o, d = placed.transform.to_surface(np.asarray(origin, dtype=np.float64)[None], dirs)
        s = placed.surface
        ref = reference_trace(kern, tree.params, (s.u[0], s.u[1], s.v[0], s.v[1]), o[0], d,
                              0.0, np.inf, options)
        boxes += int(ref.boxes.sum())
        _combine(ref, k, status, lo, hi, uv, which)
        if progress is not None:
            progress(k + 1, len(prep.scene.surfaces))
    return Reference(status, lo, hi, uv, which, boxes, time.perf_counter() - start)


def fast_hits(prep, origin, dirs) -> Fast:
    """The tracer's nearest hits of rays ``origin + t dirs`` in a prepared scene."""
    start = time.perf_counter()
    o = np.broadcast_to(np.asarray(origin, dtype=np.float64), dirs.shape)
    t, _, normal, which, counts = nearest(prep, o, dirs)
    return Fast(t, normal, which, counts, time.perf_counter() - start)


def fast_hits_in_bands(prep, origin, dirs, width: int, rows: tuple[int, int]) -> Fast:
    """:func:`fast_hits` of the primary rays ``dirs`` of image rows ``rows = (start, stop)``,
    traced in the image's render bands (:func:`core.render.bands`): the same batches of rays
    whichever rows a process is given, so that the tracer's counters (which depend on how
    rays are grouped into tiles) are the same here and on a cluster. ``rows`` starts and
    ends on band boundaries (or at the image's last row)."""
    start, stop = rows
    parts = []
    for a, b in bands(stop):
        a, b = max(a, start), min(b, stop)
        if a < b:
            parts.append(fast_hits(prep, origin, dirs[(a - start) * width:(b - start) * width]))
    return Fast.join(parts)


def judge(prep, fast: Fast, ref: Reference, width: int) -> dict:
    """Missed hits, false hits, wrong depths and the largest errors of ``fast`` against
    ``ref`` (see the module docstring); ``pixels`` lists up to 20 failing pixels."""
    n = len(fast.t)
    fast_hit = np.isfinite(fast.t)
    proven_hit = ref.status == HIT
    missed = proven_hit & ~fast_hit
    false_hit = (ref.status == MISS) & fast_hit
    both = proven_hit & fast_hit
    excess = np.zeros(n)
    excess[both] = np.maximum(0.0, np.maximum(fast.t[both] - ref.t_hi[both],
                                              ref.t_lo[both] - fast.t[both]))
    wrong = both & (excess > DEPTH_TOLERANCE * prep.size)
    depth_err = float(np.max(np.abs(fast.t[both] - 0.5 * (ref.t_lo[both] + ref.t_hi[both])),
                             initial=0.0))
    normal_err = _normal_error(prep, ref.uv, ref.surface, fast.normal, fast.surface,
                               both & ~wrong)
    bad = np.flatnonzero(missed | false_hit | wrong)
    kinds = np.where(missed, "missed", np.where(false_hit, "false hit", "wrong depth"))
    hit_iterations = fast.counts[fast_hit, 0]
    # one number for the trade-off: the mean over rays of the depth error relative to the
    # scene's size (0 within DEPTH_TOLERANCE), a missed or false hit counting as 1
    err = np.zeros(n)
    err[both] = np.abs(fast.t[both] - 0.5 * (ref.t_lo[both] + ref.t_hi[both])) / prep.size
    err[err <= DEPTH_TOLERANCE] = 0.0            # right within the tolerance: exact
    err[missed | false_hit] = 1.0
    undecided = int((ref.status == UNDECIDED).sum())
    if bad.size:
        verdict = "failed"
    elif undecided > UNDECIDED_SHARE * n:
        verdict = "inconclusive"
    else:
        verdict = "passed"
    return {
        "rays": n, "hits": int(proven_hit.sum()), "missed": int(missed.sum()),
        "false_hits": int(false_hit.sum()), "wrong_depth": int(wrong.sum()),
        "undecided": undecided,
        "undecided_share": undecided / n if n else 0.0,
        "undecided_share_max": UNDECIDED_SHARE,
        "depth_error_max": depth_err,
        "depth_error_max_relative": depth_err / prep.size,
        "depth_excess_max": float(excess.max(initial=0.0)),
        "normal_error_deg_max": normal_err,
        "newton_iterations_per_hit": float(hit_iterations.mean()) if fast_hit.any() else 0.0,
        "error_mean": float(err.mean()) if n else 0.0,
        "pixels": [(int(i % width), int(i // width), str(kinds[i])) for i in bad[:20]],
        "passed": verdict == "passed",
        "verdict": verdict,
    }


def verify(prep, width: int, height: int, reference_options: ReferenceOptions | None = None,
           progress=None) -> dict:
    """Compare the tracer with the reference on the primary rays of a prepared scene.

    Returns the statistics of docs/formats.rst's ``verify --json`` (``missed``, ``false_hits``,
    ``depth_error_max``, ``normal_error_deg_max``) and more, with ``pixels`` listing up to 20
    failing pixels ``(column, row, kind)``, ``verdict`` (``"passed"``, ``"failed"`` or
    ``"inconclusive"``, see the module docstring) and ``passed``.

    Raises
    ------
    core.scene.SceneError
        When the camera's rays are not finite (a camera beyond the range of doubles).
    """
    origin, d = primary(prep, width, height)
    fast = fast_hits_in_bands(prep, origin, d, width, (0, height))
    ref = reference_hits(prep, origin, d, reference_options, progress)
    return report(prep, fast, ref, width, height)


def primary(prep, width: int, height: int, rows: tuple[int, int] | None = None):
    """The origin and the ``(n, 3)`` unit directions of the primary rays that verify judges
    (of the rows ``rows = (start, stop)`` only, if given), checked finite.

    Raises
    ------
    core.scene.SceneError
        When the camera's rays are not finite (a camera beyond the range of doubles).
    """
    origin, dirs = primary_rays(prep.camera, width, height)
    if rows is not None:
        dirs = dirs[rows[0]:rows[1]]
    d = np.ascontiguousarray(dirs.reshape(-1, 3))
    if not (np.all(np.isfinite(origin)) and np.all(np.isfinite(d))):
        raise SceneError(f"camera: its rays are not finite (position {prep.camera.position}, "
                         f"look_at {prep.camera.look_at}): move it within 1e300 of the origin")
    return origin, d


def report(prep, fast: Fast, ref: Reference, width: int, height: int) -> dict:
    """The result of :func:`verify` from the tracer's and the reference's hits of all its
    primary rays (in this process or gathered from elsewhere, :meth:`Fast.join`)."""
    n = len(fast.t)
    out = {"scene": prep.scene.name, "width": width, "height": height}
    out.update(judge(prep, fast, ref, width))
    out["reference_boxes_per_ray"] = ref.boxes / n if n else 0.0
    out["trace_seconds"] = fast.seconds
    out["verify_seconds"] = ref.seconds + fast.seconds
    return out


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
        with np.errstate(over="ignore", invalid="ignore"):
            nr = placed.transform.normal(np.cross(su, sv))
        nf = fast_n[idx]
        lr, lf = row_norms(nr), row_norms(nf)
        ok = (lr > 0) & (lf > 0) & np.isfinite(lr) & np.isfinite(lf)
        if not ok.any():
            continue
        # the angle between the lines, as atan2(|a × b|, |a · b|): accurate near 0 (of the
        # unit normals: no overflow where s_u × s_v is 1e300)
        a, b = nr[ok] / lr[ok, None], nf[ok] / lf[ok, None]
        cross = np.linalg.norm(np.cross(a, b), axis=1)
        dot = np.abs(np.einsum("ij,ij->i", a, b))
        worst = max(worst, float(np.degrees(np.arctan2(cross, dot)).max()))
    return worst if math.isfinite(worst) else 180.0
