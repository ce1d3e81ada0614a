"""The kernel caches survive damage, unusable folders, several processes and huge formulas.

- A truncated or junk numba cache file (``.nbi``, ``.nbc``) is discarded and recompiled with
  one warning line (issue 11, point 7).
- A cache folder that is a regular file, lies below one, or is read-only (``chattr +i``
  when run as root, ``chmod`` otherwise) gives one warning naming ``PARATRACE_CACHE_DIR`` and
  a private temporary cache; numba never writes into ``core/__pycache__`` (point 8).
- Processes writing one cache entry at once never lose or mismatch an overload, and three
  processes compiling into one cold cache leave a cache a fourth loads without compiling
  anything (point 9).
- A formula too large to compile in seconds is refused with one line naming the limit and
  how to raise it (point 10).
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import textwrap
import uuid
from pathlib import Path

import numpy as np
import pytest
from numba.core import caching
from paratrace.app.cli import main
from paratrace.core import cache, codegen
from paratrace.core.expr import COMPILE_LIMIT_ENV, FormulaError, check_compile_size, compile_limit
from paratrace.core.scene import Surface, load_surface, sample_names

import paratrace

from .folders import read_only, writable_again

CORE = Path(paratrace.__file__).resolve().parent / "core"


def _fresh_surface(tag: str = "") -> Surface:
    """A tiny surface whose kernels no earlier run compiled (a random constant in z)."""
    c = int(uuid.uuid4().int % 10**9) / 10**9 + 1.0
    return Surface.from_formulas("u", "v", f"{c!r}*u*v", name=f"fresh{tag}")


def _same(surface: Surface) -> Surface:
    """A new Surface object with the same kernels (name included: it is in their source)."""
    return Surface.from_formulas(surface.x, surface.y, surface.z, name=surface.name)


def _forget(kernels) -> None:
    """Drop this process's copy of compiled kernels, so the next compile reads the disk."""
    codegen._loaded.pop(kernels.key, None)
    sys.modules.pop(f"paratrace_kernels.k_{kernels.key}", None)


def _warnings(caplog) -> list[str]:
    """The warning lines (not the first-run notice) logged by paratrace."""
    return [r.getMessage() for r in caplog.records
            if r.name == "paratrace" and "warning:" in r.getMessage()]


# -- point 7: damaged entries -----------------------------------------------------------

@pytest.mark.parametrize("suffix", [".nbi", ".nbc"])
@pytest.mark.parametrize("damage", ["truncated", "junk"])
def test_damaged_cache_file_is_discarded_and_recompiled(suffix, damage, caplog, monkeypatch):
    monkeypatch.setattr(cache, "_warned", set())
    surface = _fresh_surface()
    k = surface.kernels()
    assert not k.cached
    files = sorted((k.path.parent / "numba").glob(f"k_{k.key}.*{suffix}"))
    assert len(files) == 2          # point and interval
    for path in files:
        data = path.read_bytes()
        path.write_bytes(data[:len(data) // 2] if damage == "truncated"
                         else os.urandom(len(data)))
    _forget(k)
    with caplog.at_level(logging.WARNING, logger="paratrace"):
        again = _same(surface).kernels()
    assert not again.cached                                   # compiled afresh
    lines = _warnings(caplog)
    assert len(lines) == 1 and "damaged numba cache entry" in lines[0], lines
    assert again.point(2.0, 3.0, np.zeros(1))[6] == k.point(2.0, 3.0, np.zeros(1))[6]
    # the rewritten entry is whole: the next process (here: a fresh load) uses it
    _forget(again)
    caplog.clear()
    third = _same(surface).kernels()
    assert third.cached and not _warnings(caplog)


# -- point 8: unusable cache folders ----------------------------------------------------

def _unusable(kind: str, tmp_path: Path) -> Path:
    if kind == "regular file":
        bad = tmp_path / "cache"
        bad.write_text("not a folder")
    elif kind == "below a regular file":
        (tmp_path / "file").write_text("not a folder")
        bad = tmp_path / "file" / "cache"
    else:
        bad = tmp_path / "cache"
        read_only(bad)
    return bad


def _pycache_entries() -> set[str]:
    return {p.name for p in (CORE / "__pycache__").glob("*.nb*")}


@pytest.mark.parametrize("kind", ["regular file", "below a regular file", "read-only folder"])
def test_unusable_cache_folder_falls_back_to_a_private_one(kind, tmp_path, monkeypatch,
                                                           caplog):
    bad = _unusable(kind, tmp_path)
    try:
        with pytest.raises(OSError):            # it really cannot be written
            (bad / "probe").write_text("x")
        monkeypatch.setattr(cache, "_warned", set())
        monkeypatch.setenv("PARATRACE_CACHE_DIR", str(bad))
        before = _pycache_entries()
        with caplog.at_level(logging.WARNING, logger="paratrace"):
            root = cache.cache_root()
            k = _fresh_surface("ro").kernels()
        lines = _warnings(caplog)
        assert len(lines) == 1 and "PARATRACE_CACHE_DIR" in lines[0] and str(bad) in lines[0]
        assert root != bad and root.is_dir() and oct(root.stat().st_mode)[-3:] == "700"
        assert root in k.path.parents                          # kernels generated there
        assert list((root / "kernels" / "numba").glob(f"k_{k.key}.*.nbi"))
        # core's own functions are located there too, never in core/__pycache__
        py_func = codegen._evaluate_points.py_func
        locator = cache.ParatraceLocator.from_function(py_func, codegen.__file__)
        assert Path(locator.get_cache_path()).is_relative_to(root)
        assert _pycache_entries() == before
    finally:
        writable_again(bad)


def test_unusable_numba_cache_dir_falls_back_too(tmp_path, monkeypatch, caplog):
    bad = _unusable("regular file", tmp_path)
    monkeypatch.setattr(cache, "_warned", set())
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(bad))
    with caplog.at_level(logging.WARNING, logger="paratrace"):
        locator = cache.ParatraceLocator.from_function(codegen._evaluate_points.py_func,
                                                       codegen.__file__)
    path = Path(locator.get_cache_path())
    assert not path.is_relative_to(bad) and not path.is_relative_to(CORE) and path.is_dir()
    lines = _warnings(caplog)
    assert len(lines) == 1 and "PARATRACE_CACHE_DIR" in lines[0]


# -- point 9: several processes ---------------------------------------------------------

_WRITER = textwrap.dedent("""
    import sys
    from paratrace.core.cache import GuardedCacheFile
    folder, who, rounds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    for i in range(rounds):
        GuardedCacheFile(folder, "entry", "stamp", guarded=True).save(
            f"{who}-{i}", (who, i, bytes(2000)))
""")


def test_concurrent_writers_of_one_entry_lose_no_overload(tmp_path):
    """Four processes save 40 overloads each into one entry (numba's own class loses about
    one in ten here: two read-modify-writes of the index overlap, or two signatures get one
    data file — the mismatch that ended in ``LLVM ERROR: Symbol not found``)."""
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path), str(w), "40"])
             for w in range(4)]
    assert [p.wait(timeout=300) for p in procs] == [0] * 4
    entry = cache.GuardedCacheFile(str(tmp_path), "entry", "stamp", guarded=True)
    wrong = [(w, i) for w in range(4) for i in range(40)
             if entry.load(f"{w}-{i}") != (w, i, bytes(2000))]
    assert wrong == []
    assert not list(tmp_path.glob("*.tmp.*"))          # every write completed by a rename


def test_guarded_cache_is_used_for_paratrace_folders_only(tmp_path):
    assert caching.IndexDataCacheFile is cache.GuardedCacheFile
    k = _fresh_surface().kernels()
    numba_folder = str(k.path.parent / "numba")
    assert cache._ours(numba_folder) and not cache._ours(str(tmp_path))
    # elsewhere it is numba's class: a damaged index is numba's own error there
    (tmp_path / "f.nbi").write_bytes(b"junk")
    with pytest.raises(Exception):  # noqa: B017 - whatever numba raises
        cache.GuardedCacheFile(str(tmp_path), "f", "stamp").load("key")


_COLD = textwrap.dedent("""
    import json, sys
    from numba.core import event
    def _lifted(dispatcher):
        # build_tree's progress callback is an object-mode block, which numba lifts (in
        # Python, no machine code) on every run and never caches
        return type(dispatcher).__name__ == "ObjModeLiftedWith"
    with event.install_recorder("numba:compile") as rec:
        from paratrace.core import tree_cache
        from paratrace.core.render import prepare, render
        from dataclasses import replace
        from paratrace.core.scene import load_scene
        scene = load_scene(sys.argv[1])
        scene.render = replace(scene.render, width=8, height=6)
        with tree_cache.settings(cache=False):
            prep = prepare(scene)
        image = render(prep)
    from paratrace.core.cache import source_fingerprint
    print(json.dumps({"hits": int((image.surface_index >= 0).sum()),
                      "compiled": sum(1 for _, ev in rec.buffer
                                      if ev.status == event.EventStatus.START
                                      and not _lifted(ev.data["dispatcher"])),
                      "core": source_fingerprint()}))
""")


def test_three_processes_on_one_cold_cache(tmp_path):
    """Three processes compile paratrace's kernels into one empty cache at the same time
    (minutes of compiling each); a fourth then compiles nothing."""
    scene = tmp_path / "plane.toml"
    scene.write_text('x = "u"\ny = "v"\nz = "0.25*u*v"\nu = [-1, 1]\nv = [-1, 1]\n')
    env = {**os.environ, "PARATRACE_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_CACHE_DIR", None)
    cmd = [sys.executable, "-c", _COLD, str(scene)]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(3)]
    results = [p.communicate(timeout=1800) + (p.returncode,) for p in procs]
    for out, err, rc in results:
        assert rc == 0 and "LLVM ERROR" not in err, err
        assert err.count("compiling the numba kernels") <= 1, err
        assert json.loads(out.splitlines()[-1])["hits"] > 0
    warm = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    assert warm.returncode == 0, warm.stderr
    last = json.loads(warm.stdout.splitlines()[-1])
    cores = {json.loads(out.splitlines()[-1])["core"] for out, _, _ in results}
    assert cores == {last["core"]}, "core/*.py changed while the test ran: run it again"
    assert last["compiled"] == 0, warm.stderr
    assert "compiling" not in warm.stderr


# -- point 10: formulas too large to compile --------------------------------------------

def _balanced(terms: list[str]) -> str:
    if len(terms) == 1:
        return terms[0]
    h = len(terms) // 2
    return f"({_balanced(terms[:h])} + {_balanced(terms[h:])})"


_HUGE = _balanced([f"sin({k}*u+v)" for k in range(1, 1001)])


def test_huge_formula_is_refused_before_compiling():
    assert len(_HUGE) > 15_000
    surface = Surface.from_formulas("u", "v", _HUGE, name="thousand sines")
    with pytest.raises(FormulaError) as err:
        surface.kernels()
    text = str(err.value)
    assert "\n" not in text and "thousand sines" in text and COMPILE_LIMIT_ENV in text
    assert f"limit {compile_limit()}" in text


def test_huge_formula_on_the_command_line_is_one_line_exit_2(tmp_path, capsys):
    path = tmp_path / "huge.toml"
    path.write_text(f'x = "u"\ny = "v"\nz = "{_HUGE}"\nu = [0, 1]\nv = [0, 1]\n')
    out = tmp_path / "out.png"
    assert main(["render", str(path), "--size", "4x3", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and COMPILE_LIMIT_ENV in err
    assert not out.exists()


def test_compile_limit_is_raised_by_its_variable(monkeypatch):
    surface = Surface.from_formulas("u", "v", _HUGE)
    size = len(surface.graph.reachable(surface.outputs))
    monkeypatch.setenv(COMPILE_LIMIT_ENV, str(size))
    assert check_compile_size(surface.graph, surface.outputs) == size
    monkeypatch.setenv(COMPILE_LIMIT_ENV, str(size - 1))
    with pytest.raises(FormulaError):
        check_compile_size(surface.graph, surface.outputs)


def test_every_sample_is_well_below_the_compile_limit():
    for name in sample_names():
        s = load_surface(name)
        assert check_compile_size(s.graph, s.outputs) < compile_limit() / 4, name
