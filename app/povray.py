"""A second outside reference on the trade-off's axes: POV-Ray's ``parametric`` object.

POV-Ray 3.7 (the ``povray`` program; Debian package ``povray``) ray-traces a parametric
surface by subdividing its (u, v) rectangle until a part is smaller than its ``accuracy`` knob,
bounding each part by the values at its corners widened with a user-given ``max_gradient``
(``core/shape/parametric.cpp``: a Lipschitz guess, not an enclosure). This module writes the
POV-Ray scene of a prepared paratrace scene — the same formulas, translated from the parsed
expression graph (never evaluated), the same camera ray for every pixel, each surface's
``max_gradient`` taken from paratrace's own interval derivatives over its leaves, so that POV-Ray
is not starved of a bound — runs ``povray`` on one thread with a timeout, and reads the
image back.

The picture is not shaded: every surface is painted with its distance from the camera in three
16-bit channels (coarse, ×256, ×65536), so the depth of every pixel comes back to about 1e-10 of
the scene's extent and is judged ray by ray against the certified reference like paratrace's
own hits and Embree's (:func:`core.verify.judge`). POV-Ray gives no normal: the rows' normal
error is undefined.

Examples
--------
>>> pov_vector((1.0, 2.0, 3.0))      # right-handed z-up (x, y, z) -> POV-Ray's <x, z, y>
'<1.0, 3.0, 2.0>'
>>> from paratrace.core.expr import Graph
>>> g = Graph(("a",))
>>> formula(g, g.parse("log(u) + a*v**2"), [2.5])
'(ln(u) + (2.5 * pow(v, 2)))'
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.camera import frame
from ..core.tradeoff import Row
from ..core.verify import Fast, judge

#: The ``accuracy`` values put on the trade-off's axes by default.
ACCURACIES = (0.01, 0.001, 0.0001)
#: Seconds one POV-Ray render may take before it is stopped (a warning, no row).
TIMEOUT = 120.0
#: ``precompute`` depth of the parametric objects (POV-Ray's own bounds on 2^depth parts).
PRECOMPUTE = 12
#: Longest translated formula, in characters (the graph is a DAG; its text a tree).
MAX_TEXT = 200_000

#: paratrace's function names -> POV-Ray's (``log`` is POV-Ray's base-10 logarithm).
_FUNCTIONS = {"log": "ln", "sqrt": "sqrt", "exp": "exp", "sin": "sin", "cos": "cos",
              "tan": "tan", "asin": "asin", "acos": "acos", "atan": "atan", "sinh": "sinh",
              "cosh": "cosh", "tanh": "tanh", "abs": "abs", "atan2": "atan2", "pow": "pow",
              "min": "min", "max": "max"}
_INFIX = {"add": "+", "sub": "-", "mul": "*", "div": "/"}
#: Distance codes: channel k holds frac(SCALES[k] * d / range) (red: offset, see _decode).
_SCALES = (1.0, 256.0, 65536.0)
_RED_OFFSET = 0.25          # red = 0.25 + 0.75 * d / range: 0 only for the background


class PovrayError(RuntimeError):
    """POV-Ray failed, could not run, or ran out of time (the message is one line)."""


def available() -> bool:
    """Whether a ``povray`` program is on the PATH."""
    return shutil.which("povray") is not None


def pov_vector(p) -> str:
    """Our right-handed z-up ``(x, y, z)`` as POV-Ray's left-handed y-up ``<x, z, y>``."""
    return f"<{float(p[0])!r}, {float(p[2])!r}, {float(p[1])!r}>"


#: Our (x, y, z) as POV-Ray's (x, z, y): the swap that :func:`pov_vector` makes.
_SWAP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def pov_matrix(transform) -> str:
    """A placement ``p ↦ A·p + b`` (:class:`core.transform.Transform`) as POV-Ray's
    ``matrix <…>`` in its swapped axes: M = S·A·S and S·b, written row-vector style
    (POV-Ray's ``x' = M00 x + M10 y + M20 z + M30``, so its value (i, j) is M[j, i]).

    Examples
    --------
    >>> from paratrace.core.transform import Transform, euler
    >>> pov_matrix(Transform.compose(translate=(1, 2, 3)))
    'matrix <1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 3.0, 2.0>'
    """
    m = _SWAP @ np.asarray(transform.linear, dtype=np.float64) @ _SWAP
    b = _SWAP @ np.asarray(transform.offset, dtype=np.float64)
    vals = [m[j, i] for i in range(3) for j in range(3)] + list(b)
    return "matrix <" + ", ".join(repr(float(v)) for v in vals) + ">"


def _number(x: float) -> str:
    if not math.isfinite(x):
        raise PovrayError(f"a constant {x!r} has no POV-Ray literal")
    return repr(float(x)) if x >= 0 else f"({float(x)!r})"


def formula(graph, node: int, values) -> str:
    """POV-Ray function text of ``node`` of an expression graph (:mod:`core.expr`), the
    parameters replaced by ``values``; operands come before each node, so the text is built
    in id order without recursion. Raises :class:`PovrayError` beyond :data:`MAX_TEXT`."""
    text: dict[int, str] = {}
    for i in graph.reachable([node]):
        n = graph.nodes[i]
        a = [text[j] for j in n.args]
        if n.op == "const":
            t = _number(n.value)
        elif n.op in ("u", "v"):
            t = n.op
        elif n.op == "param":
            t = _number(values[n.attr])
        elif n.op in _INFIX:
            t = f"({a[0]} {_INFIX[n.op]} {a[1]})"
        elif n.op == "neg":
            t = f"(-{a[0]})"
        elif n.op == "pown":
            t = f"pow({a[0]}, {n.attr})"
        elif n.op in _FUNCTIONS:
            t = f"{_FUNCTIONS[n.op]}({', '.join(a)})"
        else:
            raise PovrayError(f"no POV-Ray translation of '{n.op}'")
        if len(t) > MAX_TEXT:
            raise PovrayError(f"a formula is longer than {MAX_TEXT} characters in POV-Ray's "
                              "syntax")
        text[i] = t
    return text[node]


def _leaf_bounds(tree) -> tuple[np.ndarray, np.ndarray, float]:
    """Axis box of a surface (mean value form over each leaf: S0 ± |S_u|·h_u ± |S_v|·h_v)
    and the largest |∂/∂u|, |∂/∂v| of any coordinate (POV-Ray's ``max_gradient``), both from
    the leaves' interval enclosures; undefined (infinite) leaves are left out."""
    nodes = np.flatnonzero(tree.leaf_index >= 0)
    rows = tree.leaf_index[nodes]
    dom = tree.domain[nodes]
    hu = 0.5 * (dom[:, 1] - dom[:, 0])
    hv = 0.5 * (dom[:, 3] - dom[:, 2])
    tan = tree.tangents[rows].reshape(-1, 2, 3, 2)        # (leaf, u|v, x|y|z, lo|hi)
    mag = np.abs(tan).max(axis=3)                          # (leaf, u|v, xyz)
    c = tree.centre[rows].reshape(-1, 3, 2)
    with np.errstate(invalid="ignore"):
        half = mag[:, 0] * hu[:, None] + mag[:, 1] * hv[:, None]
        lo, hi = c[..., 0] - half, c[..., 1] + half
    ok = np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)
    if not ok.any():
        raise PovrayError("the surface has no finite part to bound")
    grad = float(mag[ok].max())
    return lo[ok].min(axis=0), hi[ok].max(axis=0), max(grad, 1e-12)


def depth_range(prep) -> float:
    """An upper bound of the distance from the camera to any surface point (the depth code's
    range)."""
    pos = np.asarray(prep.camera.position, dtype=np.float64)
    far = 0.0
    for placed, tree in zip(prep.scene.surfaces, prep.trees, strict=True):
        lo, hi, _ = _leaf_bounds(tree)
        tr = placed.transform
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])]) @ np.asarray(tr.linear).T + tr.offset
        far = max(far, float(np.linalg.norm(corners - pos, axis=1).max()))
    return 1.01 * far + 1e-9


def scene_text(prep, width: int, height: int, accuracy: float) -> str:
    """The POV-Ray 3.7 scene of ``prep``: every surface a ``parametric`` object with the
    given ``accuracy``, painted with its distance from the camera, seen through the pixel
    rays of :func:`core.camera.primary_rays` (pixel centres: ``direction`` + x·``right`` +
    y·``up`` as POV-Ray's perspective camera takes them).

    Examples
    --------
    >>> from paratrace.core.render import prepare
    >>> from paratrace.core.scene import load_scene
    >>> text = scene_text(prepare(load_scene("sphere")), 16, 12, 0.001)
    >>> "parametric {" in text and "accuracy 0.001" in text
    True
    """
    f, r, w = frame(prep.camera)
    t = math.tan(math.radians(prep.camera.fov) / 2.0)
    reach = depth_range(prep)
    pos = [float(x) for x in prep.camera.position]
    c = pov_vector(pos)
    # distance from the camera over its range, then the three channels' codes
    dist = (f"sqrt(pow(x - ({pos[0]!r}), 2) + pow(y - ({pos[2]!r}), 2) + "
            f"pow(z - ({pos[1]!r}), 2)) / {reach!r}")
    codes = [f"{_RED_OFFSET!r} + {1 - _RED_OFFSET!r} * D(x, y, z)"] + [
        f"{k!r} * D(x, y, z) - floor({k!r} * D(x, y, z))" for k in _SCALES[1:]]
    chan = ["<3, 0, 0>", "<0, 3, 0>", "<0, 0, 3>"]      # averaged over three: 1 each
    pigment = "\n".join(f"    [1 function {{ {code} }} color_map {{ [0 rgb 0] [1 rgb {ch}] }}]"
                        for code, ch in zip(codes, chan, strict=True))
    objects = []
    for k, (placed, tree) in enumerate(zip(prep.scene.surfaces, prep.trees, strict=True)):
        s = placed.surface
        g, out = s.graph, s.outputs
        x, y, z = (formula(g, out[i], tree.params) for i in (0, 3, 6))
        lo, hi, grad = _leaf_bounds(tree)
        # POV-Ray bounds f - accuracy, not f (parametric.cpp): leave room for the shift
        pad = 1e-2 * float(np.max(hi - lo)) + 4.0 * accuracy
        objects.append(f"""// surface {k}: {s.name}
parametric {{
  function {{ {x} }}
  function {{ {z} }}
  function {{ {y} }}
  <{s.u[0]!r}, {s.v[0]!r}>, <{s.u[1]!r}, {s.v[1]!r}>
  contained_by {{ box {{ {pov_vector(lo - pad)}, {pov_vector(hi + pad)} }} }}
  max_gradient {1.0001 * grad!r}
  accuracy {accuracy!r}
  precompute {PRECOMPUTE} x, y, z
  {pov_matrix(placed.transform)}
  texture {{ Depth }}
}}
""")
    return f"""#version 3.7;
// paratrace: {prep.scene.name} at {width}x{height}, POV-Ray parametric accuracy {accuracy!r}
global_settings {{ assumed_gamma 1.0 }}
camera {{ perspective location {c}
  direction {pov_vector(f)}
  right {pov_vector(2.0 * (width / height) * t * r)}
  up {pov_vector(2.0 * t * w)} }}
background {{ color rgb 0 }}
#declare D = function(x, y, z) {{ {dist} }};
#declare Depth = texture {{
  pigment {{ average pigment_map {{
{pigment}
  }} }}
  finish {{ emission 1 ambient 0 diffuse 0 specular 0 }}
}};
{"".join(objects)}"""


@dataclass
class Render:
    """What one POV-Ray run gave: the 16-bit picture and its times."""

    rgb: np.ndarray             # (H, W, 3) float64 in [0, 1]
    parse_seconds: float        # parsing, precompute and bounding (POV-Ray's statistics)
    trace_seconds: float        # tracing the pixels, one thread
    wall_seconds: float         # the whole run, start-up included


def _seconds(stats: str, label: str) -> float | None:
    m = re.search(label + r":[^(\n]*\(([0-9.]+) seconds\)", stats)
    return float(m.group(1)) if m else None


def read_ppm(data: bytes) -> np.ndarray:
    """A binary PPM (P6, 8 or 16 bits) as (H, W, 3) floats in [0, 1].

    Examples
    --------
    >>> read_ppm(b"P6\\n# a comment\\n1 1\\n65535\\n\\xff\\xff\\x00\\x00\\x80\\x00").round(3)
    array([[[1. , 0. , 0.5]]])
    """
    fields, i = [], 0
    while len(fields) < 4:
        while i < len(data) and data[i:i + 1].isspace():
            i += 1
        if data[i:i + 1] == b"#":
            i = data.index(b"\n", i)
            continue
        j = i
        while j < len(data) and not data[j:j + 1].isspace():
            j += 1
        fields.append(data[i:j])
        i = j
    if fields[0] != b"P6":
        raise PovrayError("POV-Ray's picture is not a binary PPM")
    w, h, top = (int(x) for x in fields[1:])
    dtype = ">u2" if top > 255 else "u1"
    pixels = np.frombuffer(data, dtype=dtype, count=w * h * 3, offset=i + 1)
    return pixels.reshape(h, w, 3) / float(top)


def run(text: str, width: int, height: int, timeout: float = TIMEOUT) -> Render:
    """Render scene ``text`` with ``povray`` on one thread (``+WT1``), no antialiasing, as a
    linear 16-bit PPM; raises :class:`PovrayError` (one line) when it fails or takes longer
    than ``timeout`` seconds (the process is killed)."""
    exe = shutil.which("povray")
    if exe is None:
        raise PovrayError("povray is not installed")
    with tempfile.TemporaryDirectory(prefix="paratrace-povray-") as tmp:
        Path(tmp, "scene.pov").write_text(text)
        cmd = [exe, "+Iscene.pov", "+Oscene.ppm", "+FP16", f"+W{width}", f"+H{height}",
               "-D", "-A", "+WT1", "File_Gamma=1.0", "-P"]
        t0 = time.perf_counter()
        try:
            done = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True,
                                  timeout=timeout, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            raise PovrayError(f"POV-Ray took longer than {timeout:g} s and was stopped") \
                from None
        except OSError as err:
            raise PovrayError(f"povray could not run: {err.strerror or err}") from None
        wall = time.perf_counter() - t0
        out = Path(tmp, "scene.ppm")
        if done.returncode != 0 or not out.exists():
            lines = [ln.strip() for ln in done.stderr.splitlines() if ln.strip()]
            why = next((ln for ln in reversed(lines) if "rror" in ln), lines[-1] if lines
                       else "no message")
            raise PovrayError(f"povray failed (exit status {done.returncode}): {why}")
        rgb = read_ppm(out.read_bytes())
    parse = sum(x or 0.0 for x in (_seconds(done.stderr, "Parse Time"),
                                   _seconds(done.stderr, "Bounding Time")))
    trace = _seconds(done.stderr, "Trace Time")
    if trace is None:                      # no statistics: the whole run
        parse, trace = 0.0, wall
    return Render(rgb, parse, trace, wall)


def depths(rgb: np.ndarray, reach: float) -> np.ndarray:
    """The distance from the camera of every pixel of a depth-coded picture (inf where the
    background shows), each finer channel fixing the coarser's last digits."""
    red, fine = rgb[..., 0], rgb[..., 1:]
    hit = red > 0.5 * _RED_OFFSET
    s = (red - _RED_OFFSET) / (1 - _RED_OFFSET)
    for k, scale in enumerate(_SCALES[1:]):
        code = fine[..., k]
        s = (np.round(scale * s - code) + code) / scale
    return np.where(hit, s * reach, np.inf)


def povray_rows(prep, ref, width: int, height: int, accuracies=ACCURACIES,
                time_size=None, timeout: float = TIMEOUT, warn=None) -> list[Row]:
    """One row per ``accuracy``: POV-Ray's picture of ``prep`` at ``width`` × ``height``
    judged against ``ref`` (the reference's hits of the same primary rays). Build time is
    POV-Ray's parse and precompute; the trace time is measured at this size, one thread, and
    scaled by pixel count to ``time_size`` where given (the trade-off's timed picture).
    A render that fails or times out is left out with one line to ``warn``."""
    reach = depth_range(prep)
    scale = 1.0 if time_size is None else time_size[0] * time_size[1] / (width * height)
    rows = []
    for acc in accuracies:
        try:
            got = run(scene_text(prep, width, height, acc), width, height, timeout)
        except PovrayError as err:
            if warn is not None:
                warn(f"POV-Ray at accuracy {acc:g} left out: {err}")
            continue
        t = depths(got.rgb, reach).reshape(-1)
        hit = np.isfinite(t)
        n = len(t)
        fast = Fast(t, np.full((n, 3), np.nan), np.where(hit, 0, -1), np.zeros((n, 4), int),
                    got.trace_seconds)
        j = judge(prep, fast, ref, width)
        rows.append(Row("povray", "accuracy", acc, 0.0, got.parse_seconds,
                        got.trace_seconds * scale, j["missed"], j["false_hits"],
                        j["wrong_depth"], j["rays"], j["depth_error_max"], math.nan, 0.0, 0,
                        j["error_mean"]))
    return rows
