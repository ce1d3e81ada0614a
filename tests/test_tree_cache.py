"""Built trees are cached on disk, checked before use, capped in size (issue 9, point 4).

- A second ``paratrace render klein`` loads the tree and does not call the builder.
- An entry that is truncated, junk, tampered with, or another key's is rebuilt with one
  warning; a loaded tree equals the built one in every field of the Tree dataclass.
- The key follows the kernels, the domain, the parameter values and the options; the folder
  stays below its cap, least recently used entries first; concurrent writers leave a valid
  entry.
- A build reports its levels as it goes, and its time without numba's compiling.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import threading
import time
import types
import uuid

import numpy as np
import pytest
from paratrace.app.cli import main
from paratrace.core import tree_cache
from paratrace.core.config import TreeOptions
from paratrace.core.scene import Surface, load_surface
from paratrace.core.tree import Tree

COARSE = TreeOptions(tolerance=0.5)


@pytest.fixture
def trees(tmp_path, monkeypatch):
    """A private tree cache folder, and a count of the builder's calls."""
    folder = tmp_path / "trees"
    monkeypatch.setattr(tree_cache, "tree_cache_dir", lambda: folder)
    monkeypatch.delenv(tree_cache.SIZE_ENV, raising=False)
    calls = []
    build = tree_cache.build_tree

    def counted(*args, **kw):
        calls.append(args[0].name)
        return build(*args, **kw)

    monkeypatch.setattr(tree_cache, "build_tree", counted)
    return types.SimpleNamespace(calls=calls, glob=folder.glob)


def _warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "paratrace"]


def _assert_same_tree(a: Tree, b: Tree) -> None:
    for f in dataclasses.fields(Tree):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):        # bit for bit (NaNs too, record arrays too)
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            assert x.tobytes() == y.tobytes(), f.name
        elif isinstance(x, dict):
            assert x.keys() == y.keys(), f.name
            for k in x:
                assert np.array_equal(x[k], y[k], equal_nan=True), (f.name, k)
        elif f.name != "build_seconds":
            assert x == y, f.name


def test_second_render_of_klein_does_not_call_the_builder(trees, tmp_path):
    first, second = tmp_path / "a.png", tmp_path / "b.png"
    args = ["render", "klein", "--size", "16x12", "--tolerance", "0.5", "--quiet"]
    assert main(args + ["-o", str(first)]) == 0
    assert len(trees.calls) == 1
    assert main(args + ["-o", str(second)]) == 0
    assert len(trees.calls) == 1                     # loaded, not rebuilt
    assert first.read_bytes() == second.read_bytes()
    assert len(list(trees.glob("*.npz"))) == 1


def test_loaded_tree_equals_the_built_one_in_every_field(trees):
    surface = load_surface("torus")
    built, how = tree_cache.cached_tree(surface, COARSE)
    assert not how.cached and how.path.is_file()
    loaded, how = tree_cache.cached_tree(surface, COARSE)
    assert how.cached and trees.calls == [surface.name]
    _assert_same_tree(built, loaded)
    with np.load(how.path, allow_pickle=False) as z:      # no pickle needed to read it
        assert set(z.files) >= {"meta"}


def _rewrite(path, change) -> None:
    """Rewrite an entry with ``change(meta, arrays)`` applied (a careful forger)."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(z["meta"].tobytes().decode())
        arrays = {k: z[k] for k in z.files if k != "meta"}
    change(meta, arrays)
    blob = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(path, "wb") as f:
        np.savez(f, meta=blob, **arrays)


def _flip_a_value(meta, arrays):
    a = arrays["a0"].copy()
    a.flat[0] = -a.flat[0] if a.flat[0] else 1
    arrays["a0"] = a


def _wrong_shape(meta, arrays):
    arrays["a0"] = arrays["a0"][:-1]
    meta["arrays"][0][1][0] -= 1


def _drop_a_field(meta, arrays):
    meta["fields"].pop(next(iter(meta["fields"])))


def _rename_a_record_field(meta, arrays):
    """A field of the node records renamed, the metadata made to match: only the Tree's own
    check of its records' fields is left to catch it."""
    i = next(i for i, (dtype, _, _) in enumerate(meta["arrays"])
             if isinstance(dtype, list) and dtype[0][0] == "directions")
    descr = [tuple(f) if len(f) == 2 else (f[0], f[1], tuple(f[2]))
             for f in meta["arrays"][i][0]]
    descr[0] = ("normals",) + descr[0][1:]
    arrays[f"a{i}"] = arrays[f"a{i}"].view(np.dtype(descr))
    meta["arrays"][i][0] = json.loads(json.dumps(descr))


@pytest.mark.parametrize("damage", ["truncated", "junk", "empty", "value changed",
                                    "shape changed", "field missing", "record field renamed",
                                    "another key"])
def test_damaged_entry_is_rebuilt_with_one_warning(damage, trees, caplog):
    surface = load_surface("sphere")
    built, how = tree_cache.cached_tree(surface, COARSE)
    path = how.path
    data = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(data[:len(data) // 2])
    elif damage == "junk":
        path.write_bytes(os.urandom(len(data)))
    elif damage == "empty":
        path.write_bytes(b"")
    elif damage == "another key":
        other, _ = tree_cache.cached_tree(surface, TreeOptions(tolerance=0.6))
        path.write_bytes(tree_cache.tree_cache_dir().joinpath(
            f"{tree_cache.tree_key(surface, TreeOptions(tolerance=0.6))}.npz").read_bytes())
    else:
        _rewrite(path, {"value changed": _flip_a_value, "shape changed": _wrong_shape,
                        "field missing": _drop_a_field,
                        "record field renamed": _rename_a_record_field}[damage])
    calls = len(trees.calls)
    with caplog.at_level(logging.WARNING, logger="paratrace"):
        again, how = tree_cache.cached_tree(surface, COARSE)
    assert not how.cached and len(trees.calls) == calls + 1       # rebuilt
    lines = _warnings(caplog)
    assert len(lines) == 1 and "damaged" in lines[0] and str(path) in lines[0], lines
    if damage == "record field renamed":                 # caught by the Tree's own check
        assert "Tree.nodes" in lines[0], lines
    _assert_same_tree(built, again)
    caplog.clear()
    third, how = tree_cache.cached_tree(surface, COARSE)           # and stored again
    assert how.cached and not _warnings(caplog)


def test_key_follows_kernels_domain_params_and_options():
    s = Surface.from_formulas("u", "v", "a*u*v", params={"a": 1.0}, name="key test")
    key = tree_cache.tree_key(s, COARSE)
    assert tree_cache.tree_key(Surface.from_formulas("u", "v", "a*u*v", params={"a": 1.0},
                                                     name="key test"), COARSE) == key
    others = [
        tree_cache.tree_key(s, TreeOptions(tolerance=0.5, reduce=False)),
        tree_cache.tree_key(s, COARSE, {"a": np.nextafter(1.0, 2.0)}),
        tree_cache.tree_key(Surface.from_formulas("u", "v", "a*u*v", u=(0, 2),
                                                  params={"a": 1.0}, name="key test"), COARSE),
        tree_cache.tree_key(Surface.from_formulas("u", "v", "a*u*u", params={"a": 1.0},
                                                  name="key test"), COARSE),
    ]
    assert len({key, *others}) == 5


def test_folder_is_capped_least_recently_used_first(trees, monkeypatch):
    surface = load_surface("sphere")
    paths = []
    for i, tol in enumerate((0.5, 0.45, 0.4)):
        _, how = tree_cache.cached_tree(surface, TreeOptions(tolerance=tol))
        os.utime(how.path, (1000 + i, 1000 + i))
        paths.append(how.path)
    _, how = tree_cache.cached_tree(surface, TreeOptions(tolerance=0.5))   # a hit: touched
    assert how.cached and how.path.stat().st_mtime > 2000
    sizes = [p.stat().st_size for p in paths]
    cap = sizes[0] + sizes[2] + max(sizes) // 2       # room for two entries, not three
    monkeypatch.setenv(tree_cache.SIZE_ENV, str(cap))
    _, how = tree_cache.cached_tree(surface, TreeOptions(tolerance=0.35))
    left = set(trees.glob("*.npz"))
    assert sum(p.stat().st_size for p in left) <= cap
    assert paths[0] in left and how.path in left          # the used ones stay
    assert paths[1] not in left                           # the least recently used goes


def test_cache_off_by_size_zero_or_setting(trees, monkeypatch):
    surface = load_surface("sphere")
    with tree_cache.settings(cache=False):
        tree_cache.cached_tree(surface, COARSE)
        tree_cache.cached_tree(surface, COARSE)
    monkeypatch.setenv(tree_cache.SIZE_ENV, "0")
    tree_cache.cached_tree(surface, COARSE)
    assert len(trees.calls) == 3 and not list(trees.glob("*"))


def test_concurrent_writers_leave_a_valid_entry(trees):
    surface = load_surface("sphere")
    tree, how = tree_cache.cached_tree(surface, COARSE)
    key = tree_cache.tree_key(surface, COARSE)
    errors = []

    def write():
        try:
            for _ in range(5):
                tree_cache._store(how.path, key, tree, 1 << 30)
        except Exception as err:  # noqa: BLE001
            errors.append(err)

    threads = [threading.Thread(target=write) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == [] and not list(trees.glob("*.tmp"))
    loaded, how = tree_cache.cached_tree(surface, COARSE)
    assert how.cached
    _assert_same_tree(tree, loaded)


def test_progress_is_reported_once_per_level():
    seen, closed = [], []

    class Reporter:
        def __call__(self, levels, parts):
            seen.append((levels, parts))

        def close(self):
            closed.append(True)

    tree, _ = tree_cache.cached_tree(load_surface("torus"), COARSE, cache=False,
                                     progress=lambda name: Reporter())
    levels = [lv for lv, _ in seen]
    assert levels == list(range(1, len(levels) + 1)) and len(levels) >= tree.depth
    assert [p for _, p in seen] == sorted(p for _, p in seen)
    assert seen[-1][1] == tree.parts and closed == [True]


def test_build_time_excludes_compile_time():
    c = int(uuid.uuid4().int % 10**9) / 10**9 + 1.0     # kernels no run compiled before
    surface = Surface.from_formulas("u", "v", f"{c!r}*u*v", name="fresh tree")
    start = time.perf_counter()
    tree, how = tree_cache.cached_tree(surface, COARSE, cache=False)
    wall = time.perf_counter() - start
    assert how.compile_seconds > 0                      # its kernels were compiled here
    assert how.build_seconds + how.compile_seconds <= wall
    assert tree.build_seconds == how.build_seconds


def test_no_tree_cache_option_builds_afresh_and_progress_is_offered(trees, tmp_path):
    seen = []
    build = tree_cache.build_tree

    def spy(*args, progress=None, **kw):
        seen.append(progress)
        return build(*args, progress=progress, **kw)

    tree_cache.build_tree = spy
    try:
        out = str(tmp_path / "s.png")
        base = ["render", "sphere", "--size", "8x6", "--tolerance", "0.5", "-o", out]
        assert main(base + ["--no-tree-cache"]) == 0
        assert main(base + ["--no-tree-cache", "--quiet"]) == 0
    finally:
        tree_cache.build_tree = build
    assert len(seen) == 2 and not list(trees.glob("*.npz"))     # built twice, nothing stored
    # a bar unless --quiet; quiet, a reporter without a bar that only lets Ctrl-C through
    assert seen[0].__qualname__.startswith("_tree_bar")
    assert seen[1].__qualname__.startswith("_tree_checkpoints")
