"""Expression graph to numba kernels, generated as source, compiled once, cached on disk.

The paper's system was interpretative (Sect. 3.2); here each surface's three formulas and
their tangents (:mod:`core.autodiff`) become two specialised numba functions:

``point(u, v, p) -> (x, x_u, x_v, y, y_u, y_v, z, z_u, z_v)``
    real arithmetic, for Newton's iteration (Sect. 4);
``interval(u_lo, u_hi, v_lo, v_hi, p) -> (X, X_u, X_v, Y, …, Z_v as 18 bounds, flag)``
    outward-rounded interval arithmetic (:mod:`core.interval`) over a box U×V, giving the
    intervals of Eq. (2.2) for the enclosures of Sect. 2.  ``flag`` is 1.0 when some point
    of the box lies outside an operation's domain or on a discontinuity
    (:data:`core.ops.DOMAIN`): the bounds still enclose every defined value, but the mean
    value form (2.7) is not proven there.

``second(u, v, p) -> (x_uu, x_uv, x_vv, y_uu, …, z_vv)``
    the second derivatives (:func:`core.autodiff.second_tangents`) in real arithmetic, for
    the curvatures the shading may colour by; its own module, compiled only when asked
    (:func:`compile_second`).

``p`` is the array of parameter values, so changing a parameter never recompiles.  Both
functions have fixed signatures (:data:`POINT_SIG`, :data:`INTERVAL_SIG`), so the tree
builder and the tracer, compiled once, take them as first-class function arguments
(:data:`POINT_FN`, :data:`INTERVAL_FN`) for any surface, and the numba cache of those
callers stays valid across surfaces.

The generated module lives in the kernel cache (:func:`core.cache.cache_root`) under a name made
from the hash of its text.  numba's on-disk cache (``cache=True``) keeps its machine code, so a
second process only loads it.  The text includes a fingerprint of the interval modules it
calls, so editing those invalidates the cache (numba itself only watches the file it
compiles).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
from numba import types

from . import ops
from .autodiff import second_tangents, tangents
from .cache import cache_root
from .expr import Graph, check_compile_size


def njit_first_class(sig, **options):
    """``numba.njit(sig, **options)`` for a function that takes the kernels as first-class
    functions (``POINT_FN``, ``INTERVAL_FN``), as paratrace does on purpose: numba's
    "first-class function type is experimental" warning is silenced while this one function
    compiles, and nowhere else (no global warning filter)."""
    def decorate(fn):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", numba.NumbaExperimentalFeatureWarning)
            return numba.njit(sig, **options)(fn)
    return decorate


# -- the kernels' outputs ------------------------------------------------------------------
# Module constants, so that numba folds every offset below into the code it compiles (a
# global int is a compile-time constant there): named, they cost nothing.

#: The point kernel's outputs ``(x, x_u, x_v, y, y_u, y_v, z, z_u, z_v)``: coordinate c of s
#: (0, 1, 2 for x, y, z) starts at ``POINT_STRIDE * c``, that is at ``POINT_X``, ``POINT_Y``,
#: ``POINT_Z``; within it, its value, u- and v-derivative are at ``VALUE``, ``D_U``, ``D_V``:
#: ``q[POINT_Y + D_U]`` is y_u.
POINT_STRIDE = 3
POINT_X, POINT_Y, POINT_Z = 0, POINT_STRIDE, 2 * POINT_STRIDE
VALUE, D_U, D_V = 0, 1, 2
POINT_OUTPUTS = 3 * POINT_STRIDE
#: The interval kernel's outputs: the same nine quantities as ``(lo, hi)`` pairs, then the
#: domain flag: coordinate c starts at ``INTERVAL_STRIDE * c`` (``INTERVAL_X``, ...), and the
#: lower bounds of its value, u- and v-derivative are at ``2 * VALUE``, ``2 * D_U``,
#: ``2 * D_V`` within it, named ``LO_VALUE``, ``LO_D_U``, ``LO_D_V`` (each upper bound right
#: after its lower: ``r[INTERVAL_Z + LO_D_V + 1]`` is the upper bound of Z_v);
#: ``r[INTERVAL_FLAG]`` is the flag.
INTERVAL_STRIDE = 2 * POINT_STRIDE
INTERVAL_X, INTERVAL_Y, INTERVAL_Z = 0, INTERVAL_STRIDE, 2 * INTERVAL_STRIDE
LO_VALUE, LO_D_U, LO_D_V = 2 * VALUE, 2 * D_U, 2 * D_V
INTERVAL_FLAG = 3 * INTERVAL_STRIDE
INTERVAL_OUTPUTS = INTERVAL_FLAG + 1

#: Signature of the point kernel (value and both tangents of x, y, z).
POINT_SIG = types.UniTuple(types.float64, POINT_OUTPUTS)(
    types.float64, types.float64, types.float64[::1])
#: Signature of the interval kernel (18 bounds and the domain flag).
INTERVAL_SIG = types.UniTuple(types.float64, INTERVAL_OUTPUTS)(
    types.float64, types.float64, types.float64, types.float64, types.float64[::1])
#: First-class function types, for kernels that take a surface as an argument.
POINT_FN = types.FunctionType(POINT_SIG)
INTERVAL_FN = types.FunctionType(INTERVAL_SIG)

#: Bump when the shape of the generated code changes.
FORMAT_VERSION = 1

_FINGERPRINT_FILES = ("rounding.py", "interval.py", "interval_elementary.py", "ops.py",
                      "codegen.py")
_lock = threading.Lock()
_loaded: dict[str, Kernels] = {}


def _fingerprint() -> str:
    here = Path(__file__).parent
    h = hashlib.sha256(f"{FORMAT_VERSION} numba {numba.__version__} "
                       f"{sys.version_info[:2]}".encode())
    for name in _FINGERPRINT_FILES:
        path = here / name
        if path.exists():
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


@dataclass
class Kernels:
    """The compiled kernels of one surface.

    Attributes
    ----------
    point, interval : numba dispatcher
        See the module docstring; pass them to other numba functions as ``POINT_FN`` /
        ``INTERVAL_FN`` arguments.
    key : str
        Hash of the generated source (the cache key).
    seconds : float
        Time to generate and compile (or load from the cache) in this process.
    cached : bool
        Whether numba loaded both kernels from its disk cache instead of compiling.
    path : Path
        The generated module, for the curious.
    """

    point: object
    interval: object
    key: str
    seconds: float
    cached: bool
    path: Path

    def evaluate(self, u, v, params=()):
        """s, s_u, s_v at the points ``(u, v)`` (arrays of any equal shape).

        Returns
        -------
        s, su, sv : ndarray, shape ``u.shape + (3,)``
        """
        u, v = np.broadcast_arrays(np.asarray(u, np.float64), np.asarray(v, np.float64))
        shape = u.shape
        out = np.empty((u.size, POINT_OUTPUTS))
        _evaluate_points(self.point, np.ascontiguousarray(u.ravel()),
                         np.ascontiguousarray(v.ravel()), _params(params), out)
        out = out.reshape(shape + (3, POINT_STRIDE))
        return out[..., VALUE], out[..., D_U], out[..., D_V]

    def enclose(self, u, v, params=()):
        """Interval enclosures over the box ``u × v`` (each a ``(lo, hi)`` pair).

        Returns
        -------
        value, du, dv : ndarray, shape (3, 2)
            Enclosures of (x, y, z), of their u- and of their v-derivatives.
        flag : bool
            True when the mean value form is not proven (see the module docstring).
        """
        r = self.interval(float(u[0]), float(u[1]), float(v[0]), float(v[1]),
                          _params(params))
        b = np.array(r[:INTERVAL_FLAG]).reshape(3, 3, 2)
        return (b[:, VALUE], b[:, D_U], b[:, D_V], bool(r[INTERVAL_FLAG]))


def _params(params) -> np.ndarray:
    p = np.ascontiguousarray(np.asarray(params, dtype=np.float64).ravel())
    return p if p.size else np.zeros(1)


@njit_first_class(types.void(POINT_FN, types.float64[::1], types.float64[::1], types.float64[::1],
                       types.float64[:, ::1]), cache=True, error_model="numpy")
def _evaluate_points(point, u, v, p, out):
    for k in range(u.size):
        r = point(u[k], v[k], p)
        for j in range(POINT_OUTPUTS):
            out[k, j] = r[j]


# -- source generation ------------------------------------------------------------------

def surface_outputs(g: Graph, xyz: list[int]) -> list[int | None]:
    """The nine outputs ``x, x_u, x_v, y, …, z_v`` of a surface, tangents added to ``g``, in
    the order the offsets :data:`POINT_X`, :data:`D_U`, ... name."""
    out: list[int | None] = []
    for node, (du, dv) in zip(xyz, tangents(g, xyz), strict=True):
        out += [node, du, dv]
    return out


def second_outputs(g: Graph, xyz: list[int]) -> list[int | None]:
    """The nine second derivatives ``x_uu, x_uv, x_vv, y_uu, …, z_vv``, added to ``g``."""
    return [d for triple in second_tangents(g, xyz) for d in triple]


def _point_source(g: Graph, outputs: list[int | None], name: str = "point") -> list[str]:
    lines = ["@njit(POINT_SIG, cache=True, error_model='numpy')", f"def {name}(u, v, p):"]
    for i in g.reachable(outputs):
        n = g.nodes[i]
        if n.op == "u" or n.op == "v":
            continue
        if n.op == "const":
            expr = repr(n.value) if np.isfinite(n.value) else f"math.{n.value!r}".replace(
                "math.-inf", "-math.inf")
        elif n.op == "param":
            expr = f"p[{n.attr}]"
        elif n.op == "pown":
            expr = ops.point_pown(_pname(g, n.args[0]), n.attr)
        else:
            expr = ops.POINT[n.op].format(*(_pname(g, a) for a in n.args))
        lines.append(f"    {_pname(g, i)} = {expr}")
    ret = ", ".join("0.0" if o is None else _pname(g, o) for o in outputs)
    lines.append(f"    return ({ret})")
    return lines


def _pname(g: Graph, i: int) -> str:
    op = g.nodes[i].op
    return op if op in ("u", "v") else f"t{i}"


def _iname(g: Graph, i: int) -> tuple[str, str]:
    op = g.nodes[i].op
    return (f"{op}_lo", f"{op}_hi") if op in ("u", "v") else (f"l{i}", f"h{i}")


def _interval_source(g: Graph, outputs: list[int | None]) -> list[str]:
    lines = ["@njit(INTERVAL_SIG, cache=True, error_model='numpy')",
             "def interval(u_lo, u_hi, v_lo, v_hi, p):", "    flag = 0.0"]
    for i in g.reachable(outputs):
        n = g.nodes[i]
        lo, hi = _iname(g, i)
        if n.op in ("u", "v"):
            continue
        if n.op == "const":
            lines.append(f"    {lo}, {hi} = {_lit(n.lo)}, {_lit(n.hi)}")
            continue
        if n.op == "param":
            lines.append(f"    {lo} = {hi} = p[{n.attr}]")
            continue
        args = [b for a in n.args for b in _iname(g, a)]
        if n.op in ops.WITH_ATTR:
            args.append(str(n.attr))
        lines.append(f"    {lo}, {hi} = {ops.INTERVAL[n.op]}({', '.join(args)})")
        test = ops.DOMAIN.get(n.op)
        if n.op == "pown" and n.attr < 0:
            test = ops.DOMAIN_POWN_NEGATIVE
        if test:
            names = {"rl": lo, "rh": hi}
            for k, a in enumerate(n.args):
                names[f"{k}l"], names[f"{k}h"] = _iname(g, a)
            lines.append(f"    if {test.format(**names)}:")
            lines.append("        flag = 1.0")
    ret = []
    for o in outputs:
        ret += ["0.0", "0.0"] if o is None else list(_iname(g, o))
    lines.append(f"    return ({', '.join(ret)}, flag)")
    return lines


def _lit(x: float) -> str:
    if x == np.inf:
        return "math.inf"
    if x == -np.inf:
        return "-math.inf"
    return repr(float(x))


def generate_source(g: Graph, outputs: list[int | None], title: str = "") -> str:
    """The text of the kernel module for the nine ``outputs`` of ``g``."""
    used = sorted({ops.INTERVAL[g.nodes[i].op] for i in g.reachable(outputs)
                   if g.nodes[i].op in ops.INTERVAL})
    head = [
        "# Generated by paratrace (core/codegen.py); do not edit: it is rebuilt on demand.",
        f"# surface: {title.encode('ascii', 'replace').decode()[:80]!r}",
        f"# interval modules: {_fingerprint()}",
        "import math",
        "",
        "from numba import njit",
        "",
        f"from {__package__}.codegen import INTERVAL_SIG, POINT_SIG",
    ]
    if used:
        head.append(f"from {__package__}.interval import {', '.join(used)}")
    body = _point_source(g, outputs) + [""] + _interval_source(g, outputs)
    return "\n".join(head + ["", ""] + body) + "\n"


# -- compiling and caching --------------------------------------------------------------

def compile_kernels(g: Graph, outputs: list[int | None], title: str = "") -> Kernels:
    """Generate, compile (or load from the disk cache) and return the surface's kernels.

    Raises :class:`core.expr.FormulaError` (one line) for a graph larger than
    :func:`core.expr.compile_limit` operations, which LLVM would take minutes to compile.

    Examples
    --------
    >>> from paratrace.core.expr import Graph
    >>> g = Graph()
    >>> xyz = [g.parse(f) for f in ("u", "v", "u*v")]
    >>> k = compile_kernels(g, surface_outputs(g, xyz))
    >>> k.point(2.0, 3.0, np.zeros(1))[6:]
    (6.0, 3.0, 2.0)
    """
    t0 = time.perf_counter()
    check_compile_size(g, outputs, title or "surface")   # before LLVM spends minutes on it
    source = generate_source(g, outputs, title)
    key = hashlib.sha256(source.encode()).hexdigest()[:24]
    with _lock:
        if key in _loaded:
            return _loaded[key]
        module, path = _load(source, key)
        cached = all(sum(f.stats.cache_hits.values()) > 0
                     for f in (module.point, module.interval))
        k = Kernels(module.point, module.interval, key, time.perf_counter() - t0, cached,
                    path)
        _loaded[key] = k
        return k


def compile_second(g: Graph, xyz: list[int], title: str = ""):
    """The compiled second-derivative kernel ``second(u, v, p)`` of the surface ``xyz``
    (see the module docstring; signature :data:`POINT_SIG`), compiled once, cached on disk.

    Examples
    --------
    >>> from paratrace.core.expr import Graph
    >>> g = Graph()
    >>> second = compile_second(g, [g.parse(f) for f in ("u", "v", "u*u*v")])
    >>> second(2.0, 3.0, np.zeros(1))[6:]
    (6.0, 4.0, 0.0)
    """
    outputs = second_outputs(g, xyz)
    check_compile_size(g, outputs, title or "surface")
    source = "\n".join([
        "# Generated by paratrace (core/codegen.py): second derivatives; do not edit.",
        f"# surface: {title.encode('ascii', 'replace').decode()[:80]!r}",
        f"# interval modules: {_fingerprint()}",
        "import math", "", "from numba import njit", "",
        f"from {__package__}.codegen import POINT_SIG", "", "",
        *_point_source(g, outputs, "second")]) + "\n"
    key = "s" + hashlib.sha256(source.encode()).hexdigest()[:23]
    with _lock:
        if key not in _loaded:
            _loaded[key] = _load(source, key)[0].second
        return _loaded[key]


def evaluate_second(second, u, v, params=()):
    """s_uu, s_uv, s_vv at the points ``(u, v)`` (arrays of equal shape) from
    :func:`compile_second`'s kernel; each of shape ``u.shape + (3,)``."""
    u, v = np.broadcast_arrays(np.asarray(u, np.float64), np.asarray(v, np.float64))
    out = np.empty((u.size, POINT_OUTPUTS))
    _evaluate_points(second, np.ascontiguousarray(u.ravel()), np.ascontiguousarray(v.ravel()),
                     _params(params), out)
    out = out.reshape(u.shape + (3, POINT_STRIDE))
    return out[..., VALUE], out[..., D_U], out[..., D_V]


def _load(source: str, key: str):
    """Import the generated module ``source`` from the kernel cache (written atomically
    under the name ``k_<key>.py``); returns the module and its path."""
    folder = cache_root() / "kernels"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"k_{key}.py"
    if not path.exists() or path.read_text() != source:
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(source)
        os.replace(tmp, path)
    name = f"paratrace_kernels.k_{key}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module, path
