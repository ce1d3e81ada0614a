"""What accuracy costs in time: sweeps of the knobs that trade one for the other.

Each setting of one knob (the others at their defaults) is timed — compiling the kernels,
building the tree, tracing the primary rays — and judged against the certified reference
(:mod:`core.verify`), which is computed once per scene and size since it does not depend on
the knobs. The knobs: the subdivision tolerance (Sect. 4), the maximum depth, the maximum
number of Newton iterations (the paper's Fig. 11), the Newton tolerance, the enclosure kind
(Sect. 2), the reduction and the retries. :func:`pareto` marks the settings no other beats
in both time and error. The error of a setting is the mean over the primary rays of its depth
error relative to the scene's size, a missed or false hit counting as 1 (``error_mean`` of
:func:`core.verify.judge`); the counts of missed, false and wrong-depth hits are kept too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .camera import primary_rays
from .config import TraceOptions, TreeOptions
from .render import prepare
from .verify import fast_hits, judge, reference_hits

#: The default sweep: knob name -> values (one knob varied at a time).
SWEEP = {
    "tolerance": [0.4, 0.2, 0.1, 0.05, 0.025],
    "max_depth": [4, 8, 12, 16],
    "max_iterations": [1, 2, 3, 5, 10],
    "newton_tolerance": [1e-4, 1e-8, 1e-12],
    "enclosure": ["box"],
    "reduce": [False],
    "retry_depth": [0, 1],
}
_TRACE_KNOBS = set(TraceOptions.names())


@dataclass
class Row:
    """One measured setting."""

    method: str              # "paratrace", "embree" or "povray"
    knob: str                # the knob varied ("default" for the defaults)
    value: object
    compile_seconds: float
    build_seconds: float
    trace_seconds: float
    missed: int
    false_hits: int
    wrong_depth: int
    rays: int
    depth_error_max: float
    normal_error_deg_max: float
    newton_iterations_per_hit: float
    leaves: int
    error: float             # mean relative depth error, a wrong hit or miss counting as 1

    @property
    def seconds(self) -> float:
        """Time to a picture once compiled: build + trace."""
        return self.build_seconds + self.trace_seconds

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["seconds"] = self.seconds
        return d


def settings(sweep: dict | None = None):
    """``(knob, value, TreeOptions, TraceOptions)`` for the defaults, then every setting."""
    tree, trace = TreeOptions(), TraceOptions()
    yield "default", "", tree, trace
    for knob, values in (sweep or SWEEP).items():
        for value in values:
            if knob in _TRACE_KNOBS:
                yield knob, value, tree, replace(trace, **{knob: value})
            else:
                yield knob, value, replace(tree, **{knob: value}), trace


def run_sweep(scene, width: int, height: int, sweep: dict | None = None, progress=None,
              reference_options=None, time_size=(640, 480)) -> tuple[list[Row], object]:
    """Measure every setting of ``sweep`` on ``scene``; returns the rows and the reference.

    Errors are judged on ``width`` × ``height`` primary rays (the reference is slow); the
    trace time is taken on ``time_size`` rays (the picture a user would make)."""
    base = prepare(scene)
    origin, dirs = primary_rays(base.camera, width, height)
    d = np.ascontiguousarray(dirs.reshape(-1, 3))
    ref = reference_hits(base, origin, d, reference_options)
    todo = list(settings(sweep))
    rows = []
    for k, (knob, value, tree_opts, trace_opts) in enumerate(todo):
        rows.append(measure(scene, knob, value, tree_opts, trace_opts, base.camera, ref,
                            (width, height), time_size))
        if progress is not None:
            progress(k + 1, len(todo))
    return rows, ref


def measure(scene, knob: str, value, tree_opts: TreeOptions, trace_opts: TraceOptions,
            camera, ref, size: tuple[int, int], time_size: tuple[int, int]) -> Row:
    """One setting: prepared and timed, its ``size`` primary rays from ``camera`` judged
    against ``ref`` (the reference's hits of the same rays), its ``time_size`` rays timed."""
    width, height = size
    t0 = time.perf_counter()
    prep = prepare(scene, tree_opts, trace_opts)
    prep.camera = camera
    elapsed = time.perf_counter() - t0
    origin, dirs = primary_rays(camera, width, height)
    d = np.ascontiguousarray(dirs.reshape(-1, 3))
    _, big = primary_rays(camera, *time_size)
    big = np.ascontiguousarray(big.reshape(-1, 3))
    fast = fast_hits(prep, origin, d)
    j = judge(prep, fast, ref, width)
    timed = fast_hits(prep, origin, big)       # compiled by now: the trace alone
    return Row("paratrace", knob, value, prep.compile_seconds,
               min(prep.build_seconds, elapsed), timed.seconds, j["missed"],
               j["false_hits"], j["wrong_depth"], j["rays"], j["depth_error_max"],
               j["normal_error_deg_max"], j["newton_iterations_per_hit"],
               sum(t.leaves for t in prep.trees), j["error_mean"])


def pareto(rows: list[Row]) -> list[bool]:
    """For each row, whether no other row is at least as good in time and error and better
    in one of them."""
    out = []
    for r in rows:
        dominated = any((o.seconds <= r.seconds and o.error <= r.error)
                        and (o.seconds < r.seconds or o.error < r.error) for o in rows)
        out.append(not dominated)
    return out
