"""Render, verify, tradeoff and animate on a Dask cluster (``--cluster``, issue 12).

``--cluster ADDRESS`` names a running Dask scheduler (``tcp://host:8786``), ``--cluster
local:N`` starts a :class:`distributed.LocalCluster` of N worker processes for the run;
``PARATRACE_CLUSTER`` sets the default. Without either, nothing here runs and nothing imports
Dask: this module imports ``distributed`` only inside :class:`Cluster`.

**What is sent.** A worker receives the scene as data, :class:`SceneData`: the text of the
scene (or surface) file and the text of every surface file it places, the render settings
and parameter values the command line changed, and the camera where the client fixed one —
never a path, which may exist only on the client. The worker parses the texts with the same
functions as the client, compiles or loads the kernels in its own cache, and **builds the
tree itself** (or loads it from its own tree cache). Measured for the cycloid
(``benchmarks/cluster.py``, README "Clusters"): building takes 1.2 s on one worker, loading it
from the tree cache 0.04 s, shipping it 17 MB pickled — 0.07 s over loopback, but through the
client's uplink once per worker (about 0.14 s a worker at 1 Gbit/s), which passes the
parallel build beyond about ten workers and is the one link that does not scale. Each worker
keeps the last prepared scenes (:data:`KEEP`) in memory, so a job's later tasks, and the
frames of a camera orbit, reuse its tree.

**Work units.** Bands of rows (:func:`core.render.bands`, grouped) for ``render``; bands of
rows of rays for ``verify`` and for the reference of ``tradeoff``; one setting per task for
``tradeoff``; one frame per task for ``animate``. The client puts bands in place and sums the
counters (:class:`core.render.Canvas`), joins the rays' hits (:meth:`core.verify.Fast.join`)
and judges them there: a picture or a verdict is bit for bit the one of a local run, because
every back end renders the same bands through the same functions of :mod:`core.render`.

**Faults.** A task whose worker dies runs again on another (Dask's own rescheduling); the
outputs are written by the client, once, after the last task. A scheduler that does not answer
within :data:`CONNECT_SECONDS`, workers that cannot import paratrace, or run another version
of it, raise :class:`ClusterError` (one line; the command line exits with status 2).

Examples
--------
>>> parse_address("local:2")
('local', 2)
>>> parse_address("tcp://10.0.0.5:8786")
('tcp://10.0.0.5:8786', 0)
>>> data = SceneData.of(load_scene("cycloid"))
>>> data.scene().surfaces[0].surface.name
'Cycloid surface'
"""

from __future__ import annotations

import collections
import hashlib
import math
import os
import pickle
import tempfile
import threading
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from ..core.cache import source_fingerprint
from ..core.config import TraceOptions, TreeOptions
from ..core.render import (
    Canvas,
    Prepared,
    bands,
    prepare,
    render,
    render_rows,
    summary,
    with_camera,
)
from ..core.scene import Camera, RenderSettings, Scene, load_scene, scene_from_dict

#: The environment variable that sets ``--cluster``'s default.
ENV = "PARATRACE_CLUSTER"
#: Seconds to wait for a scheduler to answer, and for its first worker.
CONNECT_SECONDS = 5.0
#: Prepared scenes each worker keeps in memory (their trees and kernels).
KEEP = 2
#: Verify and reference tasks per worker (the reference is slow: small tasks balance).
TASKS_PER_WORKER = 4


class ClusterError(Exception):
    """The cluster cannot be used: one line, exit status 2."""


def parse_address(text: str) -> tuple[str, int]:
    """``("local", N)`` for ``local:N``, else ``(address, 0)`` for a scheduler's address.

    Raises
    ------
    ClusterError
        For ``local:`` without a worker count in 1..256.
    """
    text = text.strip()
    if text.startswith("local"):
        _, sep, count = text.partition(":")
        if not sep or not count.isdigit() or not 1 <= int(count) <= 256:
            raise ClusterError(f"--cluster {text}: expected local:N with N workers in "
                               "1..256, or a scheduler's address such as tcp://host:8786")
        return "local", int(count)
    if not text:
        raise ClusterError("--cluster: empty address")
    return text, 0


def address_of(option: str | None) -> str | None:
    """The cluster to use: ``--cluster``, else ``$PARATRACE_CLUSTER``, else None (local)."""
    value = option if option is not None else os.environ.get(ENV, "")
    return value.strip() or None


# -- the scene as data -------------------------------------------------------------------

@dataclass(frozen=True)
class SceneData:
    """A scene as it travels to a worker: file texts and the client's changes, no paths.

    ``label`` is where the client read the scene (for names and messages only); ``files``
    holds ``(k, name, text)`` for every ``[[surface]]`` k that names a file; ``params`` the
    parameter values of every placed surface; ``camera`` a camera that replaces the scene's
    (None: the scene's own, or the one that frames it).
    """

    label: str
    text: str
    files: tuple[tuple[int, str, str], ...]
    render: RenderSettings
    params: tuple[tuple[tuple[str, float], ...], ...]
    camera: Camera | None = None

    @classmethod
    def of(cls, scene: Scene, camera: Camera | None = None) -> SceneData:
        """The data of a scene loaded from a file (:func:`core.scene.load_scene`), with its
        current render settings and parameter values."""
        if not scene.source:
            raise ClusterError("--cluster: the scene was not read from a file")
        text = Path(scene.source).read_text(encoding="utf-8")
        files = []
        parsed = tomllib.loads(text)
        if _is_scene(parsed):
            for k, table in enumerate(parsed.get("surface", [])):
                if isinstance(table, dict) and "file" in table:
                    path = Path(scene.surfaces[k].surface.source)
                    files.append((k, path.name, path.read_text(encoding="utf-8")))
        params = tuple(tuple(sorted(p.params.items())) for p in scene.surfaces)
        return cls(scene.source, text, tuple(files), scene.render, params, camera)

    def scene(self) -> Scene:
        """The scene, parsed from the texts as the client parsed its files."""
        with tempfile.TemporaryDirectory(prefix="paratrace-scene-") as tmp:
            main = Path(tmp) / Path(self.label).name
            main.write_text(self.text, encoding="utf-8")
            data = tomllib.loads(self.text)
            if _is_scene(data):
                for k, name, text in self.files:
                    folder = Path(tmp) / f"surface{k}"
                    folder.mkdir()
                    (folder / name).write_text(text, encoding="utf-8")
                    data["surface"][k]["file"] = str(folder / name)
                scene = scene_from_dict(data, main)
            else:
                scene = load_scene(main)
        # the client's names for messages
        scene.source = self.label
        for k, name, _ in self.files:
            scene.surfaces[k].surface.source = name
        if not self.files and not _is_scene(data):
            scene.surfaces[0].surface.source = self.label
        scene.render = self.render
        for placed, params in zip(scene.surfaces, self.params, strict=True):
            placed.params = dict(params)
        if self.camera is not None:
            scene.camera = self.camera
        return scene

    def key(self, *options) -> str:
        """A hash of the data without the camera, and of ``options``: what a prepared
        scene depends on."""
        what = (self.text, self.files, self.render, self.params, options)
        return hashlib.sha256(pickle.dumps(what)).hexdigest()


def _is_scene(data: dict) -> bool:
    """Whether a parsed file is a scene file (as :func:`core.scene.load_scene` decides)."""
    return "surface" in data or "light" in data or "render" in data


# -- on a worker -------------------------------------------------------------------------

_kept: collections.OrderedDict[str, Prepared] = collections.OrderedDict()
_lock = threading.Lock()


def prepared(data: SceneData, tree_options: TreeOptions, trace_options: TraceOptions,
             tree_cache: bool = True) -> Prepared:
    """The prepared scene of ``data`` (kernels and trees built here, or kept from an earlier
    task of this worker), seen from ``data.camera`` if it has one."""
    from ..core import tree_cache as trees

    key = data.key(tree_options, trace_options, tree_cache)
    with _lock:
        prep = _kept.get(key)
        if prep is None:
            with trees.settings(cache=tree_cache):
                prep = prepare(data.scene(), tree_options, trace_options)
            _kept[key] = prep
            while len(_kept) > KEEP:
                _kept.popitem(last=False)
        _kept.move_to_end(key)
    if data.camera is not None and data.camera != prep.camera:
        prep = with_camera(prep, data.camera)
    return prep


_rays: dict = {}


def _primary(prep: Prepared, width: int, height: int, samples: int):
    """The primary rays of the whole image, kept for the job's next band on this worker."""
    from ..core.camera import primary_rays

    key = (prep.camera, width, height, samples)
    with _lock:
        if key not in _rays:
            _rays.clear()
            _rays[key] = primary_rays(prep.camera, width, height, samples)
        return _rays[key]


def render_task(data: SceneData, tree_options, trace_options, rows, tree_cache=True):
    """Render the bands ``rows`` (a list of ``(start, stop)``) of the scene: ``(bands,
    summary)``, the summary (:func:`core.render.summary`) with the trees' limit warnings."""
    prep = prepared(data, tree_options, trace_options, tree_cache)
    r = prep.scene.render
    rays = _primary(prep, r.width, r.height, r.samples)
    out = [render_rows(prep, a, b, r.width, r.height, r.samples, rays) for a, b in rows]
    info = summary(prep)
    info["warnings"] = [line for t in prep.trees for line in t.limit_warnings()]
    return out, info


def rays_task(data: SceneData, tree_options, trace_options, width, height, rows,
              fast=True, tree_cache=True):
    """The tracer's (if ``fast``) and the reference's hits of the primary rays of rows
    ``rows = (start, stop)`` (:func:`core.verify.primary`)."""
    from ..core.verify import fast_hits_in_bands, primary, reference_hits

    prep = prepared(data, tree_options, trace_options, tree_cache)
    origin, d = primary(prep, width, height, rows)
    return ((fast_hits_in_bands(prep, origin, d, width, rows) if fast else None),
            reference_hits(prep, origin, d))


def setting_task(data: SceneData, knob, value, tree_options, trace_options, camera, ref,
                 size, time_size):
    """One row of ``tradeoff`` (:func:`core.tradeoff.measure`)."""
    from ..core.tradeoff import measure

    return measure(data.scene(), knob, value, tree_options, trace_options, camera, ref,
                   size, time_size)


def frame_task(data: SceneData, tree_options, trace_options):
    """One frame of ``animate``: the whole image (:func:`core.render.render`)."""
    return render(prepared(data, tree_options, trace_options))


def camera_task(data: SceneData, tree_options, trace_options):
    """The camera the worker's prepared scene uses (the framing one if the scene has none)."""
    return prepared(data, tree_options, trace_options).camera


def probe() -> tuple[str, str]:
    """What a worker runs: paratrace's version and its core's source fingerprint."""
    return __version__, source_fingerprint()


# -- on the client -----------------------------------------------------------------------

class Cluster:
    """A connection to a Dask cluster for one command, as a context manager.

    ``address`` is ``local:N`` or a scheduler's address (:func:`parse_address`). Entering
    connects (or starts the local cluster), waits for a worker and checks that the workers
    run this paratrace; leaving closes what was opened.
    """

    def __init__(self, address: str):
        self.address = address
        self.where, self.local_workers = parse_address(address)
        self.client = None
        self._local = None

    def __enter__(self) -> Cluster:
        try:
            import distributed
        except ImportError:
            raise ClusterError(f"--cluster {self.address}: Dask is not installed here "
                               "(pip install \"paratrace[cluster]\")") from None
        try:
            self._connect(distributed)
            self._check()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _connect(self, distributed) -> None:
        import logging

        if self.where == "local":
            threads = os.environ.get("NUMBA_NUM_THREADS") or str(
                max(1, (os.cpu_count() or 1) // self.local_workers))
            self._local = distributed.LocalCluster(
                n_workers=self.local_workers, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR,
                env={"NUMBA_NUM_THREADS": threads})
            self.client = distributed.Client(self._local, set_as_default=False)
            return
        try:
            self.client = distributed.Client(self.where, timeout=f"{CONNECT_SECONDS}s",
                                             set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            reason = _first_line(err) or type(err).__name__
            raise ClusterError(f"--cluster {self.address}: no Dask scheduler answers there "
                               f"within {CONNECT_SECONDS:g} s ({reason})") from None

    def _check(self) -> None:
        try:
            self.client.wait_for_workers(1, timeout=CONNECT_SECONDS)
        except (TimeoutError, OSError):
            raise ClusterError(f"--cluster {self.address}: the scheduler has no workers "
                               f"(start one: dask worker {self.where})") from None
        try:
            answers = self.client.run(probe)
        except Exception as err:       # a worker that cannot import paratrace
            raise ClusterError(f"--cluster {self.address}: the workers cannot run paratrace "
                               f"({type(err).__name__}: {_first_line(err)}); install the "
                               "same paratrace on every worker") from None
        mine = probe()
        for worker, theirs in answers.items():
            if tuple(theirs) != mine:
                raise ClusterError(f"--cluster {self.address}: worker {worker} runs paratrace "
                                   f"{theirs[0]} (core {theirs[1][:12]}), this is {mine[0]} "
                                   f"(core {mine[1][:12]}): install the same version")

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self._local is not None:
            self._local.close()
            self._local = None

    @property
    def workers(self) -> int:
        """The number of workers now."""
        return max(1, len(self.client.scheduler_info(n_workers=-1)["workers"]))

    def run(self, tasks, done, progress=None):
        """Submit ``tasks`` (``(function, args...)`` tuples), call ``done(k, result)`` as
        each finishes (in any order) and ``progress(finished, total)``."""
        import distributed

        futures = {}
        for k, (fn, *args) in enumerate(tasks):
            futures[self.client.submit(fn, *args, pure=False)] = k
        try:
            for n, fut in enumerate(distributed.as_completed(futures, loop=self.client.loop),
                                    start=1):
                try:
                    result = fut.result()
                except distributed.client.FutureCancelledError as err:
                    raise ClusterError(f"--cluster {self.address}: a task was cancelled "
                                       f"({_first_line(err)})") from None
                except distributed.KilledWorker as err:
                    raise ClusterError(f"--cluster {self.address}: a task killed its workers "
                                       f"again and again ({_first_line(err)})") from None
                done(futures[fut], result)
                fut.release()
                if progress is not None:
                    progress(n, len(futures))
        finally:
            for fut in futures:
                fut.cancel()

    def scatter(self, value):
        """``value`` sent once to every worker; pass the result as a task argument."""
        return self.client.scatter(value, broadcast=True)

    # -- the commands' work ---------------------------------------------------------

    def render(self, data: SceneData, tree_options, trace_options, progress=None,
               tree_cache=True):
        """The image of ``data``'s scene, rendered band by band on the cluster; returns
        ``(image, warnings)``."""
        import time

        r = data.render
        groups = _groups(bands(r.height), 1)
        canvas = Canvas(r.width, r.height, r.samples)
        info = {}
        start = time.perf_counter()

        def done(k, result):
            out, info_k = result
            for band in out:
                canvas.add(band)
            if not info:
                info.update(info_k)

        self.run([(render_task, data, tree_options, trace_options, g, tree_cache)
                  for g in groups], done, progress)
        warnings = info.pop("warnings", [])
        return canvas.image(info, time.perf_counter() - start), warnings

    def rays(self, data: SceneData, tree_options, trace_options, width, height,
             progress=None, fast=True, tree_cache=True):
        """``(fast, reference)`` of the primary rays of a ``width`` × ``height`` image,
        computed in bands of rows on the cluster and joined in order."""
        from ..core.verify import Fast, Reference

        # whole render bands per task, so that the tracer sees the batches of rays it sees
        # in one process (core.verify.fast_hits_in_bands)
        todo = bands(height)
        per = max(1, math.ceil(len(todo) / (TASKS_PER_WORKER * self.workers)))
        spans = [(todo[k][0], todo[min(len(todo), k + per) - 1][1])
                 for k in range(0, len(todo), per)]
        parts: list = [None] * len(spans)

        def done(k, result):
            parts[k] = result

        self.run([(rays_task, data, tree_options, trace_options, width, height, s, fast,
                   tree_cache) for s in spans], done, progress)
        fasts = Fast.join(p[0] for p in parts) if fast else None
        return fasts, Reference.join(p[1] for p in parts)

    def settings(self, data: SceneData, todo, camera, ref, size, time_size, progress=None):
        """The rows of ``tradeoff`` for ``todo`` (:func:`core.tradeoff.settings`)."""
        rows: list = [None] * len(todo)
        shared = self.scatter(ref)

        def done(k, row):
            rows[k] = row

        self.run([(setting_task, data, knob, value, tree, trace, camera, shared, size,
                   time_size) for knob, value, tree, trace in todo], done, progress)
        return rows

    def camera(self, data: SceneData, tree_options, trace_options) -> Camera:
        """The camera a worker frames ``data``'s scene with (its own if it has one)."""
        out = []
        self.run([(camera_task, data, tree_options, trace_options)],
                 lambda k, cam: out.append(cam))
        return out[0]

    def frames(self, frames, tree_options, trace_options, done, progress=None):
        """Render ``frames`` (a list of :class:`SceneData`), ``done(k, image)`` as each
        finishes."""
        self.run([(frame_task, f, tree_options, trace_options) for f in frames], done,
                 progress)


def _first_line(err: BaseException) -> str:
    """The first line of an error's text (a worker's error may be a page long)."""
    text = str(err).strip()
    return text.splitlines()[0] if text else ""


def _groups(spans, size: int) -> list[list]:
    """``spans`` in consecutive groups of ``size``.

    Examples
    --------
    >>> _groups([1, 2, 3], 2)
    [[1, 2], [3]]
    """
    return [list(spans[k:k + size]) for k in range(0, len(spans), size)]

