"""Built trees kept on disk, so that a second run of the same surface does not rebuild.

A tree (:class:`core.tree.Tree`, Sect. 4 of Barth, Lieger and Schindler 1994) depends only on
the surface's formulas, its parameter rectangle and parameter values, the
:class:`core.config.TreeOptions` and the code that builds it. The cache key is a hash of
exactly these: the compiled kernels' key (:attr:`core.codegen.Kernels.key`, a hash of the
generated source), ``u``, ``v`` and the parameter values (bit for bit), the options, and the
fingerprint of every ``core/*.py`` file (:func:`core.cache.source_fingerprint`), so that any
change of the tree code starts afresh.

An entry is one ``.npz`` file under ``cache_root()/trees`` (the kernels' cache root, see
:mod:`core.cache`), written generically from the fields of the Tree dataclass: numpy arrays
as arrays, everything else (numbers, strings, dicts, the options) as JSON in the ``meta``
array, no pickle anywhere (``np.load(allow_pickle=False)``). It is never trusted blindly: the
key, the fingerprint, the field names, every array's dtype (for the tree's records, their
fields: :class:`core.tree.Tree` checks them against :data:`core.tree.NODE` and
:data:`core.tree.LEAF`), shape and SHA-256 must match what the entry's own metadata and the
caller expect; an entry that fails any of these, or cannot be read at all (truncated, junk),
is rebuilt with one warning. Entries are written to a temporary name, synced and renamed
(``os.replace``), so processes sharing the folder only ever see whole entries. The folder is
kept below ``$PARATRACE_TREE_CACHE_SIZE`` (default ``1G``; ``0`` turns the tree cache off),
the least recently used entries (by mtime, touched on each hit) removed first.

Build times exclude compile time: numba compiles lazily on first use, so the compile events
during a build are timed (numba's ``numba:compile`` events) and reported apart
(:class:`Built`).
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import hashlib
import json
import os
import re
import tempfile
import time
from pathlib import Path

import numpy as np
from numba.core import event

from .cache import cache_root, log, source_fingerprint
from .config import TraceOptions, TreeOptions
from .tree import Tree, build_tree

#: Bump when the layout of an entry changes (2: the tree's nodes and leaves as records).
FORMAT_VERSION = 2
#: Default size cap of the tree cache folder, bytes.
DEFAULT_MAX_BYTES = 1 << 30
#: Environment variable for the cap: bytes, or a number with K, M, G; 0 turns the cache off.
SIZE_ENV = "PARATRACE_TREE_CACHE_SIZE"

#: Dataclasses an entry may hold (by class name): anything else makes the entry invalid.
_DATACLASSES = {cls.__name__: cls for cls in (TreeOptions, TraceOptions)}
_SIZE = re.compile(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([kKmMgGtT]?)i?[bB]?\s*$")
_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


@dataclasses.dataclass(frozen=True)
class Built:
    """How a tree was obtained.

    Attributes
    ----------
    cached : bool
        Loaded from the disk cache (the builder was not called).
    build_seconds : float
        Time spent here building (or loading) the tree, numba compile time excluded.
    compile_seconds : float
        Time numba spent compiling during the build (first use of a kernel).
    path : Path or None
        The cache entry, if there is one.
    """

    cached: bool
    build_seconds: float
    compile_seconds: float
    path: Path | None


_settings: contextvars.ContextVar = contextvars.ContextVar("tree_cache", default=(True, None))


@contextlib.contextmanager
def settings(cache: bool = True, progress=None):
    """Within this block, :func:`cached_tree` uses these defaults (thread and task local).

    Parameters
    ----------
    cache : bool
        False: always build, never read or write the disk cache.
    progress : callable ``(name) -> reporter``, optional
        Called when a build starts; ``reporter(levels_done, parts_so_far)`` is then called once
        per level, and ``reporter.close()`` (if it has one) at the end.
    """
    token = _settings.set((cache, progress))
    try:
        yield
    finally:
        _settings.reset(token)


def max_bytes() -> int:
    """The size cap of the tree cache (``$PARATRACE_TREE_CACHE_SIZE``), bytes."""
    text = os.environ.get(SIZE_ENV)
    if not text:
        return DEFAULT_MAX_BYTES
    m = _SIZE.match(text)
    if not m:
        log.warning("paratrace: warning: %s=%r is not a size (such as 500M or 2G); using 1G",
                    SIZE_ENV, text)
        return DEFAULT_MAX_BYTES
    return int(float(m.group(1)) * _UNITS[m.group(2).lower()])


def tree_cache_dir() -> Path:
    """The folder of the tree cache: ``cache_root()/trees``."""
    return cache_root() / "trees"


def tree_key(surface, options: TreeOptions, params=None) -> str:
    """The cache key of the tree of ``surface`` (see the module docstring), 32 hex digits."""
    values = np.asarray(surface._values(params), dtype=np.float64).ravel()
    text = json.dumps({
        "format": FORMAT_VERSION, "core": source_fingerprint(), "kernels": surface.kernels().key,
        "u": [float(x).hex() for x in surface.u], "v": [float(x).hex() for x in surface.v],
        "params": [float(x).hex() for x in values],
        "options": _encode(options, [])}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def cached_tree(surface, options: TreeOptions | None = None, params=None, *, cache=None,
                progress=None) -> tuple[Tree, Built]:
    """The tree of ``surface`` (:func:`core.tree.build_tree`), from the disk cache if there.

    Parameters
    ----------
    surface : core.scene.Surface
    options : TreeOptions, default ``TreeOptions()``
    params : parameter values (dict or sequence); default the surface's own.
    cache : bool, optional
        Whether to use the disk cache (default: :func:`settings`, else True).
    progress : callable ``(name) -> reporter``, optional
        See :func:`settings`.

    Returns
    -------
    tree : Tree
    built : Built

    Examples
    --------
    >>> from paratrace.core.scene import load_surface
    >>> sphere = load_surface("sphere")
    >>> tree, built = cached_tree(sphere)
    >>> again, built = cached_tree(sphere)
    >>> built.cached, again.parts == tree.parts
    (True, True)
    """
    options = options or TreeOptions()
    default_cache, default_progress = _settings.get()
    cache = default_cache if cache is None else cache
    progress = default_progress if progress is None else progress
    cap = max_bytes() if cache else 0
    path = None
    if cap > 0:
        start = time.perf_counter()
        key = tree_key(surface, options, params)
        path = tree_cache_dir() / f"{key}.npz"
        tree = _load(path, key, options)
        if tree is not None:
            with contextlib.suppress(OSError):
                os.utime(path)
            return tree, Built(True, time.perf_counter() - start, 0.0, path)
    tree, built = _build(surface, options, params, progress)
    if cap > 0:
        if _store(path, key, tree, cap):
            _trim(path.parent, cap)
        else:
            path = None
    return tree, dataclasses.replace(built, path=path)


def _build(surface, options, params, progress) -> tuple[Tree, Built]:
    """Build, timing numba's compiling apart."""
    reporter = progress(surface.name) if progress is not None else None
    compiled = []
    start = time.perf_counter()
    try:
        with event.install_timer("numba:compile", compiled.append):
            surface.kernels()
            tree = build_tree(surface, options, params, progress=reporter)
    finally:
        if reporter is not None and hasattr(reporter, "close"):
            reporter.close()
    compile_s = float(sum(compiled))
    build_s = max(0.0, time.perf_counter() - start - compile_s)
    if hasattr(tree, "build_seconds"):
        tree.build_seconds = build_s
    return tree, Built(False, build_s, compile_s, None)


# -- entries ----------------------------------------------------------------------------

def _encode(value, arrays: list):
    """JSON-able form of ``value``; numpy arrays are appended to ``arrays`` by reference."""
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise TypeError("object arrays are not stored")
        arrays.append(value)
        return {"array": len(arrays) - 1}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        name = type(value).__name__
        if _DATACLASSES.get(name) is not type(value):
            raise TypeError(f"dataclass {name} is not stored")
        return {"dataclass": name, "fields": {f.name: _encode(getattr(value, f.name), arrays)
                                              for f in dataclasses.fields(value)}}
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise TypeError("dict keys must be strings")
        return {"dict": {k: _encode(v, arrays) for k, v in value.items()}}
    if isinstance(value, (list, tuple)):
        return {"list" if isinstance(value, list) else "tuple":
                [_encode(v, arrays) for v in value]}
    if isinstance(value, (bool, np.bool_)):
        return {"bool": bool(value)}
    if isinstance(value, (int, np.integer)):
        return {"int": int(value)}
    if isinstance(value, (float, np.floating)):
        return {"float": float(value).hex()}
    if value is None or isinstance(value, str):
        return {"str": value}
    raise TypeError(f"{type(value).__name__} is not stored")


def _decode(obj, arrays: list):
    if "dataclass" in obj:
        return _DATACLASSES[obj["dataclass"]](**_decode({"dict": obj["fields"]}, arrays))
    (kind, value), = obj.items()
    if kind == "array":
        return arrays[value]
    if kind == "dict":
        return {k: _decode(v, arrays) for k, v in value.items()}
    if kind in ("list", "tuple"):
        items = [_decode(v, arrays) for v in value]
        return items if kind == "list" else tuple(items)
    if kind == "bool":
        return bool(value)
    if kind == "int":
        return int(value)
    if kind == "float":
        return float.fromhex(value)
    if kind == "str":
        return value if value is None else str(value)
    raise ValueError(f"unknown entry kind {kind!r}")


def _dtype(a: np.ndarray):
    """An array's dtype as JSON holds it: its ``str`` (``<f8``), or for records the list of
    ``[name, type, shape]`` of their fields (``descr``), which ``str`` (``|V128``) omits."""
    return json.loads(json.dumps(np.lib.format.dtype_to_descr(a.dtype)))


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).view(np.uint8).ravel()).hexdigest()


def _store(path: Path, key: str, tree: Tree, cap: int) -> bool:
    """Write ``tree`` to ``path`` atomically; False (with a warning) if it cannot be stored."""
    arrays: list[np.ndarray] = []
    fields = {f.name: _encode(getattr(tree, f.name), arrays)
              for f in dataclasses.fields(tree) if f.init}
    if sum(a.nbytes for a in arrays) > cap:
        return False
    meta = {"format": FORMAT_VERSION, "key": key, "core": source_fingerprint(),
            "fields": fields,
            "arrays": [[_dtype(a), list(a.shape), _digest(a)] for a in arrays]}
    blob = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{key}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, meta=blob, **{f"a{i}": a for i, a in enumerate(arrays)})
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    except OSError as err:
        log.warning("paratrace: warning: tree cache '%s' cannot be written (%s); the tree is "
                    "not cached", path.parent, err.strerror or type(err).__name__)
        return False
    return True


def _load(path: Path, key: str, options: TreeOptions) -> Tree | None:
    """The tree stored at ``path``, checked; None (rebuild) if absent or not valid."""
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(z["meta"].tobytes().decode())
            if meta["format"] != FORMAT_VERSION or meta["key"] != key \
                    or meta["core"] != source_fingerprint():
                raise ValueError("written for another key or version")
            arrays = []
            for i, (dtype, shape, digest) in enumerate(meta["arrays"]):
                a = z[f"a{i}"]
                if _dtype(a) != dtype or list(a.shape) != shape or _digest(a) != digest:
                    raise ValueError(f"array {i} does not match its dtype, shape or checksum")
                arrays.append(a)
        names = {f.name for f in dataclasses.fields(Tree) if f.init}
        if set(meta["fields"]) != names:
            raise ValueError("fields differ from the Tree's")
        values = {k: _decode(v, arrays) for k, v in meta["fields"].items()}
        if values.get("options", options) != options:
            raise ValueError("built with other options")
        return Tree(**values)
    except Exception as err:           # noqa: BLE001 - anything unreadable is rebuilt
        log.warning("paratrace: warning: tree cache entry '%s' is damaged (%s); rebuilding "
                    "it", path, f"{type(err).__name__}: {err}"[:120])
        with contextlib.suppress(OSError):
            path.unlink()
        return None


def _trim(folder: Path, cap: int) -> None:
    """Remove the least recently used entries until the folder holds at most ``cap`` bytes
    (and temporary files left by killed processes, after an hour)."""
    entries = []
    now = time.time()
    for p in folder.iterdir():
        with contextlib.suppress(OSError):
            st = p.stat()
            if p.suffix == ".tmp" and now - st.st_mtime > 3600:
                p.unlink()
            elif p.suffix == ".npz":
                entries.append((st.st_mtime, st.st_size, p))
    total = sum(size for _, size, _ in entries)
    for _, size, p in sorted(entries):
        if total <= cap:
            break
        with contextlib.suppress(OSError):
            p.unlink()
        total -= size
