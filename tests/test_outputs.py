"""Nothing lost (issue 11): outputs on a full disk, outputs that fail late, device and pipe
targets, outputs that are inputs, signals while a command works, scene-relative surface files,
memory limits, huge integers, strict JSON, inspect of a scene.

The full disk is a 1 MiB tmpfs filled to its last 4 KiB where this machine lets the test mount
one (as root), else a file-size limit (``RLIMIT_FSIZE``) set in the child process after it has
loaded its kernels. Signals are sent by the test to a child process at chosen moments: a
marker file written by a wrapper (installed in the child by the test, not by paratrace) says
when the child is inside the render or the tree build.
"""

from __future__ import annotations

import ast
import json
import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from paratrace.app.cli import main
from paratrace.core.scene import load_scene

from .folders import read_only, writable_again

APP = Path(__file__).resolve().parent.parent / "app"
#: Bytes a file may have on the small disk.
SMALL = 4096

#: The child process: optional warm-up, file-size limit, wrappers that mark or signal.
CHILD = r"""
import json, os, resource, signal, sys
cfg = json.loads(sys.argv[1])
from paratrace.app.cli import main
if cfg.get("warm"):
    main(cfg["warm"])                   # load the kernels before the limit
if cfg.get("fsize"):
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # a write past the limit fails (EFBIG)
    resource.setrlimit(resource.RLIMIT_FSIZE, (cfg["fsize"], cfg["fsize"]))
if cfg.get("address_space"):
    resource.setrlimit(resource.RLIMIT_AS, (cfg["address_space"], cfg["address_space"]))
marker = cfg.get("marker")
if cfg.get("mark") == "render":
    import paratrace.core.render as R
    real_render = R.render
    def render(prep, *a, progress=None, **k):
        def mark(done, total):
            if not os.path.exists(marker):
                open(marker, "w").close()
            if progress is not None:
                progress(done, total)
        return real_render(prep, *a, progress=mark, **k)
    R.render = render
if cfg.get("mark") == "tree":
    import paratrace.core.tree as T
    real_build = T.build_tree
    def build_tree(*a, **k):
        open(marker, "w").close()
        return real_build(*a, **k)
    T.build_tree = build_tree
if cfg.get("mark") == "callback":      # as numba's compiler: Python called back from C
    import ctypes, time
    import paratrace.core.tree as T
    real_build = T.build_tree
    @ctypes.CFUNCTYPE(None)
    def compiling():
        open(marker, "w").close()
        time.sleep(3)
    def build_tree(*a, **k):
        compiling()
        return real_build(*a, **k)
    T.build_tree = build_tree
if cfg.get("signal_before") == "write_heatmap":
    import paratrace.app.images as I
    real_heatmap = I.write_heatmap
    def write_heatmap(*a, **k):         # the main picture is written: now the signal
        os.kill(os.getpid(), signal.SIGTERM)
        return real_heatmap(*a, **k)
    I.write_heatmap = write_heatmap
if cfg.get("signal_before") == "rename":
    import paratrace.app.files as F
    real_install = F._Entry.install
    def install(self):                  # the first rename is about to happen: now the signal
        if not F.installed:
            os.kill(os.getpid(), signal.SIGTERM)
        return real_install(self)
    F._Entry.install = install
sys.exit(main(cfg["argv"]))
"""


def _default_sigint():
    """In the child before it runs: SIGINT as a terminal delivers it. A shell without job
    control starts background jobs (``pytest &`` in a script) with SIGINT ignored, and an
    ignored SIGINT is inherited and, rightly, kept by paratrace (as under ``nohup``)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def child(cfg: dict, **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.Popen([sys.executable, "-c", CHILD, json.dumps(cfg)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint, **kw)


def finish(p: subprocess.Popen, timeout=900) -> tuple[int, str, str]:
    try:
        out, err = p.communicate(timeout=timeout)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    return p.returncode, out, err


def run_child(cfg: dict) -> tuple[int, str, str]:
    return finish(child(cfg))


def only_line(err: str) -> str:
    """stderr without the one-time compile note: exactly one line."""
    lines = [ln for ln in err.splitlines() if "compiling the numba kernels" not in ln]
    assert len(lines) == 1, err
    assert "Traceback" not in err, err
    return lines[0]


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def old_files(folder: Path, *names_: str) -> dict[str, bytes]:
    """Previous outputs with a recognisable content."""
    content = {}
    for name in names_:
        content[name] = f"previous {name}".encode()
        (folder / name).write_bytes(content[name])
    return content


def assert_untouched(folder: Path, content: dict[str, bytes], extra=()) -> None:
    assert names(folder) == sorted([*content, *extra]), names(folder)   # no temporaries
    for name, data in content.items():
        assert (folder / name).read_bytes() == data, name


# The small disk

class SmallDisk:
    """A folder on which only :data:`SMALL` more bytes fit (or files of at most that many)."""

    FILLER = "filler"

    def __init__(self, folder: Path, mounted: bool):
        self.folder, self.mounted = folder, mounted

    def fill(self) -> None:
        """Leave :data:`SMALL` bytes free (tmpfs), after the test wrote its old files."""
        if not self.mounted:
            return
        st = os.statvfs(self.folder)
        free = st.f_bavail * st.f_frsize
        with open(self.folder / self.FILLER, "wb") as f:
            f.write(b"\0" * max(0, free - SMALL))

    @property
    def extra(self) -> tuple[str, ...]:
        return (self.FILLER,) if self.mounted else ()

    def cfg(self, argv: list[str], warm_folder: Path) -> dict:
        """The child's settings: a warm-up render elsewhere, then the limit if not mounted."""
        warm = ["render", "sphere", "--size", "4x3", "--quiet", "-o",
                str(warm_folder / "warm.png"), "--heatmap", str(warm_folder / "warm-h.png")]
        return {"argv": argv, "warm": warm, "fsize": None if self.mounted else SMALL}


@pytest.fixture
def small_disk(tmp_path):
    folder = tmp_path / "disk"
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(folder)],
                             capture_output=True).returncode == 0
    try:
        yield SmallDisk(folder, mounted)
    finally:
        if mounted:
            subprocess.run(["umount", str(folder)], capture_output=True)


# 1. A full disk: the picture is checked complete before it replaces anything

def test_full_disk_png_fails_with_status_2_and_keeps_the_previous_picture(tmp_path,
                                                                          small_disk):
    """OpenImageIO's PNG writer reports no error when the disk is full: the file is read
    back before it replaces anything."""
    content = old_files(small_disk.folder, "pic.png")
    small_disk.fill()
    target = small_disk.folder / "pic.png"
    rc, out, err = run_child(small_disk.cfg(
        ["render", "sphere", "--size", "200x150", "--quiet", "-o", str(target)], tmp_path))
    assert rc == 2, (out, err)
    assert str(target) in only_line(err)
    assert_untouched(small_disk.folder, content, small_disk.extra)


# 2. A later output fails: no output is replaced

def test_a_later_output_on_a_full_disk_leaves_every_output_as_it_was(tmp_path, small_disk):
    content = old_files(small_disk.folder, "pic.png", "heat.png", "stats.json")
    small_disk.fill()
    d = small_disk.folder
    rc, out, err = run_child(small_disk.cfg(
        ["render", "sphere", "--size", "16x12", "--quiet", "-o", str(d / "pic.png"),
         "--heatmap", str(d / "heat.png"), "--stats", str(d / "stats.json")], tmp_path))
    assert rc == 2, (out, err)
    assert str(d / "heat.png") in only_line(err)
    assert_untouched(d, content, small_disk.extra)


def test_outputs_are_renamed_only_when_all_are_written(tmp_path):
    from paratrace.app.files import atomic_output, together

    content = old_files(tmp_path, "a.json", "b.json")
    with pytest.raises(RuntimeError, match="second"), together() as outputs:
        outputs.reserve(tmp_path / "a.json")
        outputs.reserve(tmp_path / "b.json")
        with atomic_output(tmp_path / "a.json", "w") as f:
            f.write("new a")
        with atomic_output(tmp_path / "b.json", "w") as f:
            raise RuntimeError("the second failed")
    assert_untouched(tmp_path, content)
    with together() as outputs:
        for name in ("a.json", "b.json"):
            with atomic_output(tmp_path / name, "w") as f:
                f.write(f"new {name}")
        assert_untouched(tmp_path, content, extra=[p.name for p in tmp_path.glob(".*")])
    assert names(tmp_path) == ["a.json", "b.json"]
    assert (tmp_path / "a.json").read_text() == "new a.json"


def test_stats_into_a_read_only_folder_leaves_the_picture_as_it_was(tmp_path, capsys):
    """``--stats`` into a folder that refuses writes (even root's: ``chattr +i``): one line
    naming the stats file, exit 2, the picture's previous content kept and no temporary left
    beside it (every output's temporary is created before the work starts: the picture's,
    made first, is removed again)."""
    d, locked = tmp_path / "out", tmp_path / "locked"
    d.mkdir()
    content = old_files(d, "pic.png")
    read_only(locked)
    try:
        rc = main(["render", "sphere", "--size", "16x12", "--quiet", "-o", str(d / "pic.png"),
                   "--stats", str(locked / "stats.json")])
        out, err = capsys.readouterr()
        assert rc == 2, (out, err)
        assert str(locked / "stats.json") in only_line(err)
        assert_untouched(d, content)
        assert names(locked) == []
    finally:
        writable_again(locked)


# 3. Outputs that are not regular files are written through, never renamed over

def _drain(fifo: Path, got: list) -> threading.Thread:
    def read():
        with open(fifo, "rb") as f:
            got.append(f.read())
    t = threading.Thread(target=read, daemon=True)
    t.start()
    return t


@pytest.mark.parametrize("command", ["stats", "export"])
def test_a_pipe_output_is_written_through_and_stays_a_pipe(tmp_path, command):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = _drain(fifo, got)
    if command == "stats":
        argv = ["render", "sphere", "--size", "8x6", "--quiet", "-o", str(tmp_path / "a.png"),
                "--stats", str(fifo)]
    else:
        argv = ["inspect", "sphere", "--tolerance", "0.5", "--export", str(fifo)]
    try:
        rc = main(argv)
    finally:
        if not stat.S_ISFIFO(os.stat(fifo).st_mode):     # today's code replaced it: unblock
            with open(os.open(fifo, os.O_RDONLY | os.O_NONBLOCK), "rb"):
                pass
    reader.join(timeout=60)
    assert rc == 0
    assert stat.S_ISFIFO(os.stat(fifo).st_mode), "the pipe was replaced by a regular file"
    assert got and got[0], "nothing came through the pipe"
    if command == "stats":
        assert json.loads(got[0])["width"] == 8
    else:
        assert got[0][:2] == b"PK"                          # an npz (zip) archive
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_the_same_pipe_twice_is_not_refused(tmp_path):
    """Two outputs into one non-regular file (``/dev/null`` twice) are not a clash."""
    from paratrace.app.files import Outputs

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    outputs = Outputs()
    outputs.reserve(fifo, "--heatmap")
    outputs.reserve(fifo, "--stats")
    outputs.discard()
    assert names(tmp_path) == ["pipe"]


# 4. An output that is an input, two outputs that are one file

def _write_scene(folder: Path) -> Path:
    (folder / "plane.toml").write_text('x = "u"\ny = "v"\nz = "0.2*u*v"\nu = [-1, 1]\n'
                                       'v = [-1, 1]\n')
    scene = folder / "my.toml"
    scene.write_text('[camera]\nposition = [0, -3, 3]\nlook_at = [0, 0, 0]\n'
                     '[[surface]]\nfile = "plane.toml"\n[[light]]\nposition = [2, -2, 5]\n')
    return scene


@pytest.mark.parametrize("argv", [
    ["render", "{d}/my.toml", "--size", "8x6", "-o", "{d}/a.png", "--stats", "{d}/my.toml"],
    ["render", "{d}/my.toml", "--size", "8x6", "-o", "{d}/a.png", "--stats", "{d}/plane.toml"],
    ["render", "{d}/my.toml", "--size", "8x6", "-o", "{d}/a.png", "--heatmap", "{d}/a.png"],
    ["render", "{d}/my.toml", "--size", "8x6", "-o", "{d}/a.png", "--heatmap", "{d}/./a.png"],
    ["render", "{d}/my.toml", "--size", "8x6", "-o", "{d}/a.png", "--heatmap", "{d}/link.png"],
    ["render", "{d}/my.toml", "--size", "8x6", "-o", "{d}/a.png", "--heatmap", "{d}/b.png",
     "--nodes-heatmap", "{d}/b.png"],
    ["inspect", "{d}/plane.toml", "--export", "{d}/plane.toml"],
    ["tradeoff", "{d}/my.toml", "-o", "{d}/p.png", "--csv", "{d}/p.png"],
])
def test_an_output_that_is_an_input_or_another_output_is_refused(tmp_path, capsys, argv):
    _write_scene(tmp_path)
    content = old_files(tmp_path, "a.png")
    os.symlink(tmp_path / "a.png", tmp_path / "link.png")
    content.update({p: (tmp_path / p).read_bytes() for p in ("my.toml", "plane.toml")})
    rc = main([a.format(d=tmp_path) for a in argv])
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    assert out == ""
    line = only_line(err)
    assert "is an input" in line or "is the same file as" in line, line
    assert_untouched(tmp_path, content, extra=["link.png"])


# 5 and 13. Signals: one line, 128 + the signal, every output as it was, no temporary left

def _wait_for(marker: Path, p: subprocess.Popen) -> None:
    while not marker.exists():
        if p.poll() is not None:
            raise AssertionError(f"the child ended first: {p.communicate()}")
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_render_removes_temporaries_and_keeps_outputs(tmp_path, sig):
    d = tmp_path / "out"
    d.mkdir()
    content = old_files(d, "pic.exr", "heat.png", "stats.json")
    marker = tmp_path / "rendering"
    p = child({"mark": "render", "marker": str(marker), "argv": [
        "render", "sphere", "--size", "640x480", "--samples", "16", "--quiet",
        "-o", str(d / "pic.exr"), "--heatmap", str(d / "heat.png"),
        "--stats", str(d / "stats.json")]})
    try:
        _wait_for(marker, p)
        p.send_signal(sig)
    finally:
        rc, out, err = finish(p)
    assert rc == 128 + sig, (rc, err)
    assert out == ""
    assert "interrupted" in only_line(err)
    assert_untouched(d, content)


def test_sigterm_between_two_outputs_keeps_the_first_one_unreplaced(tmp_path):
    d = tmp_path / "out"
    d.mkdir()
    content = old_files(d, "pic.exr", "heat.png")
    rc, out, err = run_child({"signal_before": "write_heatmap", "argv": [
        "render", "sphere", "--size", "32x24", "--quiet", "-o", str(d / "pic.exr"),
        "--heatmap", str(d / "heat.png")]})
    assert rc == 128 + signal.SIGTERM, (rc, err)
    assert "interrupted by SIGTERM" in only_line(err)
    assert_untouched(d, content)


def test_a_signal_while_outputs_are_renamed_waits_until_all_are(tmp_path):
    """The renames are all or none: a signal that comes during them is handled after."""
    d = tmp_path / "out"
    d.mkdir()
    content = old_files(d, "pic.png", "heat.png", "stats.json")
    rc, out, err = run_child({"signal_before": "rename", "argv": [
        "render", "sphere", "--size", "32x24", "--quiet", "-o", str(d / "pic.png"),
        "--heatmap", str(d / "heat.png"), "--stats", str(d / "stats.json")]})
    assert rc == 128 + signal.SIGTERM, (rc, err)
    assert "interrupted by SIGTERM: stopped; after writing" in only_line(err)
    assert names(d) == sorted(content)
    assert all((d / name).read_bytes() != old for name, old in content.items())
    assert json.loads((d / "stats.json").read_text())["width"] == 32


def test_ctrl_c_during_a_tree_build_is_one_line_and_status_130(tmp_path):
    marker = tmp_path / "building"
    d = tmp_path / "out"
    d.mkdir()
    content = old_files(d, "tree.npz")
    p = child({"mark": "tree", "marker": str(marker), "argv": [
        "inspect", "cycloid", "--tolerance", "0.02",
        "--export", str(d / "tree.npz")]})
    try:
        _wait_for(marker, p)
        time.sleep(0.2)                 # inside the build's kernel
        p.send_signal(signal.SIGINT)
    finally:
        rc, out, err = finish(p)
    assert rc == 130, (rc, err)
    assert "interrupted by SIGINT" in only_line(err)
    assert_untouched(d, content)


def test_ctrl_c_stops_a_tree_build_soon_not_when_it_ends(tmp_path):
    """Ctrl-C 10 % into a tree build stops the run within a small share of the build's own
    time (the build checks for it between levels), not when the build ends (13.7 s once).
    The bound is a share of the same build run uninterrupted in this test, never a
    wall-clock threshold."""
    argv = ["inspect", "cycloid", "--tolerance", "0.02", "--no-tree-cache"]
    marker = tmp_path / "whole"
    p = child({"mark": "tree", "marker": str(marker), "argv": argv})
    _wait_for(marker, p)
    t0 = time.monotonic()
    rc, out, err = finish(p)
    whole = time.monotonic() - t0
    assert rc == 0, err
    marker = tmp_path / "stopped"
    p = child({"mark": "tree", "marker": str(marker), "argv": argv})
    try:
        _wait_for(marker, p)
        time.sleep(0.1 * whole)
        t1 = time.monotonic()
        p.send_signal(signal.SIGINT)
    finally:
        rc, out, err = finish(p)
    stopped = time.monotonic() - t1
    assert rc == 130, (rc, err)
    assert "interrupted by SIGINT" in only_line(err)
    assert stopped < 0.25 * whole, (stopped, whole)


def test_ctrl_c_inside_a_compile_callback_is_one_line_and_writes_nothing(tmp_path):
    """A signal that comes while numba's compiler has called back into Python (a cold
    cache) cannot be raised there: it is kept quiet and raised at the next level of the
    build, so the run stops with the one line and the outputs untouched."""
    marker = tmp_path / "compiling"
    d = tmp_path / "out"
    d.mkdir()
    content = old_files(d, "tree.npz")
    p = child({"mark": "callback", "marker": str(marker), "argv": [
        "inspect", "cycloid", "--tolerance", "0.02", "--no-tree-cache",
        "--export", str(d / "tree.npz")]})
    try:
        _wait_for(marker, p)
        time.sleep(0.2)                 # inside the callback
        p.send_signal(signal.SIGINT)
    finally:
        rc, out, err = finish(p)
    assert rc == 130, (rc, err)
    assert "interrupted by SIGINT: stopped; output files left as they were" in only_line(err)
    assert_untouched(d, content)


def test_an_exception_caused_by_an_interrupt_counts_as_the_interrupt():
    from paratrace.app.cli import _interrupt_of

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as inner:
            raise SystemError("CPUDispatcher(...) returned a result with an exception set") \
                from inner
    except SystemError as err:
        assert _interrupt_of(err) == signal.SIGINT
    assert _interrupt_of(ValueError("unrelated")) == 0


# 6. A scene's surface files are relative to the scene, never to the working folder

def test_a_relative_surface_file_is_found_beside_the_scene_not_in_the_cwd(tmp_path,
                                                                          monkeypatch):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (scenes / "torus.toml").write_text('name = "beside the scene"\nx = "u"\ny = "v"\n'
                                       'z = "0"\nu = [0, 1]\nv = [0, 1]\n')
    (scenes / "s.toml").write_text('[[surface]]\nfile = "torus.toml"\n'
                                   '[[surface]]\nfile = "sphere"\n')
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    (cwd / "torus.toml").write_text('name = "in the cwd"\nx = "u"\ny = "v"\nz = "1"\n'
                                    'u = [0, 1]\nv = [0, 1]\n')
    monkeypatch.chdir(cwd)
    scene = load_scene(scenes / "s.toml")
    assert scene.surfaces[0].surface.name == "beside the scene"
    assert scene.surfaces[1].surface.name == "Sphere"          # a sample name stays one
    monkeypatch.chdir(scenes)
    assert load_scene("s.toml").surfaces[0].surface.name == "beside the scene"


# 11. Memory limits, up front

def _refused(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2 and out == "", (out, err)
    return only_line(err)


@pytest.mark.parametrize("argv", [
    ["render", "sphere", "--size", "16384x16384"],
    ["inspect", "sphere", "--tolerance", "1e-6", "--min-size", "0", "--max-parts",
     "1000000000"],
    ["verify", "sphere", "--max-parts", "1000000000"],
])
def test_resource_abuse_is_refused_up_front_by_the_default_limit(tmp_path, argv):
    """In a child whose address space is capped: a run that starts anyway fails, not the
    machine."""
    rc, out, err = run_child({"argv": argv + ["-o", str(tmp_path / "x.png")]
                              if argv[0] == "render" else argv,
                              "address_space": 6 * 2**30})
    assert rc == 2, (rc, err[-2000:])
    line = only_line(err)
    assert "needs about" in line and "--max-memory" in line, line
    assert names(tmp_path) == []


def test_max_memory_is_an_explicit_limit(tmp_path, capsys):
    line = _refused(["render", "sphere", "--size", "2000x2000", "--max-memory", "64M",
                     "-o", str(tmp_path / "a.png")], capsys)
    assert "more than --max-memory 64 MiB" in line and "--size" in line, line
    line = _refused(["render", "sphere", "--max-parts", "2000000", "--max-memory", "1G",
                     "-o", str(tmp_path / "a.png")], capsys)
    assert "--max-parts" in line, line
    assert names(tmp_path) == []
    assert main(["render", "sphere", "--size", "8x6", "--quiet", "--max-memory", "2G",
                 "-o", str(tmp_path / "a.png")]) == 0
    assert names(tmp_path) == ["a.png"]


@pytest.mark.parametrize(("argv", "message"), [
    (["render", "sphere", "--samples", "10000"], "must be in 1..256"),
    (["render", "sphere", "--samples", "257"], "must be in 1..256"),
    (["render", "sphere", "--max-memory", "lots"], "expected a size such as 4G"),
    (["render", "sphere", "--max-memory", "0"], "at least 1 byte"),
])
def test_samples_are_capped_as_in_a_scene_file(capsys, argv, message):
    assert message in _refused(argv, capsys)


# 12. Huge integers in options

@pytest.mark.parametrize("argv", [
    ["render", "sphere", "--max-parts", "99999999999999999999999"],
    ["render", "sphere", "--samples", "99999999999999999999"],
    ["inspect", "sphere", "--max-parts", "9223372036854775808"],
    ["render", "sphere", "--retry-depth", "99999999999999999999"],
    ["verify", "sphere", "--max-parts", "1" + "0" * 5000],
])
def test_huge_integers_are_one_line_and_status_2(capsys, argv):
    line = _refused(argv, capsys)
    assert "too large" in line, line


# 14. Strict JSON everywhere

def _strict(text: str):
    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")
    return json.loads(text, parse_constant=refuse)


def test_enclose_json_writes_undefined_bounds_as_null(capsys):
    assert main(["enclose", "sqrt(u)", "--u", "-2", "-1", "--v", "0", "1", "--json"]) == 0
    out = _strict(capsys.readouterr().out)
    assert out["value"] == [None, None] and out["defined_everywhere"] is False
    assert main(["enclose", "1/u", "--u", "0", "1", "--v", "0", "1", "--json"]) == 0
    out = _strict(capsys.readouterr().out)
    assert out["value"] == [1.0, "inf"] and out["du"][0] == "-inf"


def test_every_json_call_in_app_forbids_nan():
    """``json.dump(s)`` in app/ passes ``allow_nan=False`` (or goes through json_text)."""
    offenders = []
    for path in sorted(APP.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                    node.func.attr in ("dump", "dumps") and \
                    isinstance(node.func.value, ast.Name) and node.func.value.id == "json":
                ok = any(k.arg == "allow_nan" and isinstance(k.value, ast.Constant)
                         and k.value.value is False for k in node.keywords)
                if not ok:
                    offenders.append(f"{path.name}:{node.lineno}")
    assert offenders == []


def test_json_ready_follows_the_convention():
    from paratrace.app.files import json_text

    text = json_text({"a": np.float32("nan"), "b": [np.inf, -np.inf, 1.5], "c": np.int64(2)})
    assert _strict(text) == {"a": None, "b": ["inf", "-inf", 1.5], "c": 2}


# 15. inspect of a scene inspects every surface

def test_inspect_of_a_scene_inspects_each_surface(tmp_path, capsys):
    scene = tmp_path / "two.toml"
    scene.write_text('[render]\nwidth = 8\nheight = 6\n'
                     '[[surface]]\nname = "first"\nx = "u"\ny = "v"\nz = "0"\n'
                     'u = [0, 1]\nv = [0, 1]\n'
                     '[[surface]]\nfile = "sphere"\n')
    assert main(["inspect", str(scene), "--json", "--tolerance", "0.5"]) == 0
    out = _strict(capsys.readouterr().out)
    assert [s["surface"] for s in out["surfaces"]] == ["first", "Sphere"]
    assert all(s["parts"] >= 1 and s["levels"] for s in out["surfaces"])
    assert main(["inspect", str(scene), "--tolerance", "0.5"]) == 0
    text = capsys.readouterr().out
    assert "first:" in text and "Sphere:" in text
    line = _refused(["inspect", str(scene), "--export", str(tmp_path / "t.npz")], capsys)
    assert "has 2 surfaces" in line
