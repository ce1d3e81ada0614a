"""The ``paratrace`` command line (docs/formats.rst, "Command line").

Exit status: 0 done, 1 a check failed, 2 bad input — then one line on stderr says what and
where, and no traceback is shown; 130 (SIGINT, Ctrl-C) or 143 (SIGTERM) interrupted — one
line, every output file as it was, no temporary left behind.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import math
import os
import signal
import sys
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.coloring import MAPPED
from ..core.config import ENCLOSURES, Enclosure, TraceOptions, TreeOptions
from ..core.expr import FormulaError, Graph, printable
from ..core.scene import COLOR_MODES, SceneError, Surface, load_surface, resolve, sample_names
from . import files
from .files import atomic_output, json_text, remove_temporaries, together
from .limits import MAX_SAMPLES, check_memory, default_max_memory, memory_needed, parse_bytes

#: Joins the two values of ``--u LO HI`` into one argparse token (see :func:`_join_pairs`).
_SEP = "\x1f"


class UsageError(Exception):
    """A bad command-line option; reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not argparse's usage block
        raise UsageError(f"{self.prog}: {message} (see --help)")


def _join_pairs(argv: list[str], options=("--u", "--v")) -> list[str]:
    """Let ``--u -pi pi`` through: argparse would take ``-pi`` for an option."""
    out, k = [], 0
    while k < len(argv):
        a = argv[k]
        if a in options:
            pair = argv[k + 1:k + 3]
            if len(pair) < 2:
                raise UsageError(f"paratrace: {a} needs two values: {a} LO HI")
            out.append(f"{a}={pair[0]}{_SEP}{pair[1]}")
            k += 3
        else:
            out.append(a)
            k += 1
    return out


def _bound_pair(text: str) -> tuple[str, str]:
    parts = text.split(_SEP)
    if len(parts) != 2:
        raise argparse.ArgumentTypeError("needs two values: LO HI")
    return parts[0], parts[1]


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="paratrace", description="Ray tracing general parametric surfaces "
                "with interval arithmetic (Barth, Lieger and Schindler 1994).")
    p.add_argument("--version", action="version", version=f"paratrace {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    e = sub.add_parser(
        "enclose", help="interval enclosure of a formula and its two derivatives over a box",
        description="Print the interval enclosure of FORMULA and of its partial derivatives "
        "over the box u x v (interval arithmetic and automatic differentiation made visible, "
        "Sect. 3 of the paper). FORMULA may also be a surface file or a sample surface name "
        "(e.g. cycloid): then x, y and z are enclosed, over the surface's domain unless "
        "--u/--v are given.")
    e.add_argument("formula", metavar="FORMULA")
    e.add_argument("--u", type=_bound_pair, metavar="LO HI",
                   help="the u interval (numbers or constant formulas such as 5*pi)")
    e.add_argument("--v", type=_bound_pair, metavar="LO HI",
                   help="the v interval")
    e.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter value (may repeat)")
    e.add_argument("--json", action="store_true", help="print JSON")
    e.set_defaults(run=cmd_enclose)

    i = sub.add_parser(
        "inspect", help="the tree of parts and its enclosures, level by level",
        description="Subdivide the surface into parts (Sect. 4 of the paper), enclose each by "
        "a parallelepiped (Sect. 2) and by the axis-aligned interval box of the same part, and "
        "print per tree level the summed volumes: parallelepipeds with and without the "
        "bottom-up reduction, and boxes. SCENE is a surface file or a sample surface name.")
    i.add_argument("scene", metavar="SCENE")
    i.add_argument("--json", action="store_true", help="print JSON")
    i.add_argument("--export", metavar="TREE.npz",
                   help="write the tree's arrays (level, parent, children, domain, origin, "
                   "edges, ...) to an .npz file")
    i.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter value (may repeat)")
    add_tree_options(i)
    add_memory_option(i)
    i.set_defaults(run=cmd_inspect)

    r = sub.add_parser(
        "render", help="ray-trace a scene to PNG or EXR, with statistics and a heatmap",
        description="Ray-trace SCENE (a scene file, a surface file or a sample surface name): "
        "the tree of enclosures leads every ray to small parts, where Newton's iteration finds "
        "the hit (Sect. 4 of the paper). Only the effects the scene calls for are simulated.")
    r.add_argument("scene", metavar="SCENE")
    r.add_argument("-o", "--output", metavar="OUT.png|OUT.exr",
                   help="the picture (PNG, 8-bit sRGB) or all channels (EXR, float); "
                   "default: the scene's name with .png")
    r.add_argument("--size", type=_size, metavar="WxH", help="image size (default: the "
                   "scene's [render] size, 640x480)")
    r.add_argument("--samples", type=_samples, metavar="N",
                   help=f"rays per pixel, 1..{MAX_SAMPLES} as a scene's [render] samples "
                   "(default: the scene's; > 1 antialiases)")
    r.add_argument("--heatmap", metavar="OUT.png",
                   help="Newton iterations per pixel, with a colour scale")
    r.add_argument("--nodes-heatmap", metavar="OUT.png",
                   help="tree nodes visited per pixel, with a colour scale")
    r.add_argument("--stats", metavar="OUT.json", help="the statistics (docs/formats.rst) as JSON")
    r.add_argument("--legend", metavar="OUT.png",
                   help="colour bars of the surfaces coloured by a number (color_by "
                   "curvature, area, iterations, nodes)")
    r.add_argument("--color-by", choices=COLOR_MODES, metavar="MODE",
                   help="colour every surface by MODE instead of its scene's color_by: "
                   f"{', '.join(COLOR_MODES)}")
    r.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter value of the (first) surface (may repeat)")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    add_tree_options(r)
    add_trace_options(r)
    add_memory_option(r)
    add_cluster_option(r)
    r.set_defaults(run=cmd_render)

    v = sub.add_parser(
        "verify", help="every primary ray against the certified reference",
        description="Trace every primary ray of SCENE with the tree and Newton's iteration, "
        "and again with the certified interval branch-and-prune reference; report missed "
        "hits, false hits, depths outside the certified enclosure, and the largest depth and "
        "normal errors. Exit status 1 when any ray is judged wrong.")
    v.add_argument("scene", metavar="SCENE")
    v.add_argument("--size", type=_size, default=(160, 120), metavar="WxH",
                   help="image size (default 160x120: the reference is slow)")
    v.add_argument("--json", action="store_true", help="print JSON")
    v.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter value of the (first) surface (may repeat)")
    add_tree_options(v)
    add_trace_options(v)
    add_memory_option(v)
    add_cluster_option(v)
    v.set_defaults(run=cmd_verify)

    o = sub.add_parser(
        "tradeoff", help="what accuracy costs in time",
        description="Sweep the knobs that trade accuracy for time (tolerance, maximum depth, "
        "Newton iterations and tolerance, enclosure kind, reduction, retries), one at a time "
        "around the defaults; time each setting (compile, build, trace) and judge it against "
        "the certified reference; print a table, write the CSV and a plot of error against "
        "time with the Pareto front. Embree on N x N tessellations goes on the same axes when "
        "the optional embreex package is installed, and POV-Ray's parametric object at a few "
        "accuracies when povray is installed (rendered on this machine, one thread, at --size, "
        "its trace time scaled to --time-size).")
    o.add_argument("scene", metavar="SCENE")
    o.add_argument("-o", "--output", metavar="PLOT.png", help="the plot (default: none)")
    o.add_argument("--csv", metavar="TABLE.csv", help="the table as CSV")
    o.add_argument("--size", type=_size, default=(120, 90), metavar="WxH",
                   help="image size where every setting is judged ray by ray against the "
                   "reference (default 120x90)")
    o.add_argument("--time-size", type=_size, default=(640, 480), metavar="WxH",
                   help="image size whose primary rays are timed (default 640x480)")
    o.add_argument("--meshes", type=_count_positive, nargs="*", default=[16, 64, 256],
                   metavar="N", help="Embree tessellation sizes (default 16 64 256)")
    o.add_argument("--povray", type=_positive, nargs="*", default=[0.01, 0.001, 0.0001],
                   metavar="A", help="POV-Ray parametric accuracies (default 0.01 0.001 "
                   "0.0001; none: no POV-Ray)")
    o.add_argument("--povray-timeout", type=_positive, default=120.0, metavar="S",
                   help="seconds one POV-Ray render may take (default 120)")
    add_cluster_option(o)
    o.set_defaults(run=cmd_tradeoff)

    from .animate import add_parser as add_animate_parser
    add_animate_parser(sub)

    m = sub.add_parser(
        "mesh", help="a crack-free tessellation within a proven distance of the surface",
        description="Tessellate every surface of SCENE and write one triangle mesh with "
        "normals and (u, v) as point data: adaptive, crack-free and within distance E of the "
        "true surface both ways (proven from the interval derivatives of each cell), or a "
        "uniform N x N grid of (u, v).")
    m.add_argument("scene", metavar="SCENE")
    m.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="the mesh: .vtp, .vtk, .ply, .obj, .stl or .glb")
    kind = m.add_mutually_exclusive_group()
    kind.add_argument("--max-error", type=_positive, metavar="E",
                      help="largest distance between mesh and surface, in scene units "
                      "(default: 1e-3 of the scene's size)")
    kind.add_argument("--grid", type=_count_positive, metavar="N",
                      help="a uniform N x N grid of (u, v) instead (no error bound)")
    m.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter value of the (first) surface (may repeat)")
    m.set_defaults(run=cmd_mesh)

    g = sub.add_parser(
        "gui", help="the interactive application",
        description="The pyvista application: the surface with the parallelepipeds of a tree "
        "level (Figs. 6-7), the ray-traced image and its per-pixel iteration heatmap from "
        "the same camera; sliders for the level, the tree and the surface's parameters; click "
        "a box or a pixel to see how it was done. With --screenshot, draw the window "
        "off-screen once, save it and exit.")
    g.add_argument("scene", metavar="SCENE", nargs="?",
                   help="a scene or surface file or a sample name (default: the goblet)")
    g.add_argument("--screenshot", metavar="OUT.png", help="save the window and exit")
    g.add_argument("--level", type=_count, metavar="N", help="tree level shown at first")
    g.add_argument("--size", type=_size, metavar="WxH", help="size of the full render pass "
                   "(default: one ray per pixel of the traced panel)")
    add_view_options(g)
    add_tree_options(g)
    add_trace_options(g)
    g.set_defaults(run=cmd_gui)

    w = sub.add_parser(
        "web", help="the interactive application in a browser",
        description="The application of 'paratrace gui' as a web page (trame): the same "
        "three views and controls, plus text fields for the formulas, domains and defs, a "
        "slider and a box per parameter, a surface picker and downloads (PNG, EXR, TOML). "
        "Serves until interrupted; one server holds one user's state (run one per student, "
        "each on its own --port).")
    w.add_argument("scene", metavar="SCENE", nargs="?",
                   help="a scene or surface file or a sample name (default: the goblet)")
    w.add_argument("--port", type=_port, default=8080, metavar="N",
                   help="the port to serve on (default 8080)")
    w.add_argument("--host", default="localhost", metavar="H",
                   help="the address to listen on (default localhost; 0.0.0.0 for a room)")
    w.add_argument("--level", type=_count, metavar="N", help="tree level shown at first")
    w.add_argument("--size", type=_size, metavar="WxH", help="size of the full render pass")
    add_tree_options(w)
    add_trace_options(w)
    w.set_defaults(run=cmd_web)
    return p


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 < port < 65536:
        raise argparse.ArgumentTypeError(f"needs a port number 1-65535, got {text!r}")
    return port


def cmd_web(args) -> int:
    from importlib.util import find_spec

    missing = [m for m in ("trame", "trame_vuetify", "trame_pyvista", "tomli_w")
               if find_spec(m) is None]
    if missing:
        raise OSError(f"paratrace web needs the web extra (pip install 'paratrace[web]'); "
                      f"missing {', '.join(missing)}")
    from .web import run

    return run(args.scene, port=args.port, host=args.host, level=args.level, size=args.size,
               **tree_options(args).as_dict(), **trace_options(args).as_dict())


def cmd_tradeoff(args) -> int:
    import csv
    import io

    from ..core.camera import primary_rays
    from ..core.scene import load_scene
    from ..core.tradeoff import pareto, run_sweep
    from . import plots, povray, tessellation

    scene = load_scene(args.scene)
    with together() as outputs:            # the plot and the table renamed together
        _stage_outputs(outputs, "tradeoff", [("-o", args.output), ("--csv", args.csv)],
                       _inputs(scene))
        width, height = args.size
        from tqdm import tqdm
        bar = tqdm(desc="tradeoff", unit="setting", leave=False, disable=None)

        def progress(done, total):
            checkpoint()
            bar.total = total
            bar.update(done - bar.n)

        address = cluster_address(args)
        if address:
            with on_cluster(args, address) as cluster:
                rows, ref = cluster_sweep(cluster, scene, width, height, args.time_size,
                                          progress)
        else:
            rows, ref = run_sweep(scene, width, height, progress=progress,
                                  time_size=args.time_size)
        bar.close()
        base = None
        if (args.meshes and tessellation.available()) or (args.povray and povray.available()):
            from ..core.render import prepare
            base = prepare(scene)             # the outside references run here, cluster or not
        if args.meshes and tessellation.available():
            origin, dirs = primary_rays(base.camera, width, height)
            _, big = primary_rays(base.camera, *args.time_size)
            rows += tessellation.embree_rows(base, origin, dirs.reshape(-1, 3), ref, width,
                                             args.meshes, big.reshape(-1, 3))
        elif args.meshes:
            print("paratrace: note: embreex is not installed (pip install \".[bench]\"): no "
                  "tessellation on the axes", file=sys.stderr)
        if args.povray and povray.available():
            checkpoint()
            rows += povray.povray_rows(
                base, ref, width, height, args.povray, args.time_size, args.povray_timeout,
                warn=lambda line: print(f"paratrace: warning: {line}", file=sys.stderr))
        elif args.povray:
            print("paratrace: note: povray is not installed (Debian: apt-get install povray): "
                  "no POV-Ray points on the axes", file=sys.stderr)
        front = pareto(rows)
        print(f"{scene.name}: errors on {width}x{height} primary rays (reference in "
              f"{ref.seconds:.1f} s, {int((ref.status == 2).sum())} undecided), trace times on "
              f"{args.time_size[0]}x{args.time_size[1]}")
        print(plots.table(rows, front))
        if args.csv:
            buf = io.StringIO()
            fields = list(rows[0].as_dict()) + ["pareto"]
            w = csv.DictWriter(buf, fieldnames=fields)
            w.writeheader()
            for r, f in zip(rows, front, strict=True):
                w.writerow({**r.as_dict(), "pareto": f})
            with atomic_output(args.csv, "w") as fh:
                fh.write(buf.getvalue())
        if args.output:
            plots.write_tradeoff_plot(
                args.output, rows, front, f"{scene.name}: error on {width}x{height} rays against "
                f"time for {args.time_size[0]}x{args.time_size[1]}")
    if args.output:
        print(f"wrote {args.output}")
    return 0


def cmd_mesh(args) -> int:
    from ..core.scene import load_scene
    from ..core.tree import surface_scale
    from . import mesh

    scene = load_scene(args.scene)
    if Path(args.output).suffix.lower() not in mesh.FORMATS:
        raise UsageError(f"paratrace mesh: -o {args.output}: unsupported mesh format "
                         f"'{Path(args.output).suffix}' (use {', '.join(mesh.FORMATS)})")
    _check_writable(args.output, "-o")
    _apply_params(scene, args)
    error = args.max_error
    if error is None and args.grid is None:
        error = 1e-3 * max(surface_scale(p.surface.kernels(), p.surface.u, p.surface.v,
                                         p.surface._values(p.params or None))
                           for p in scene.surfaces)
    poly = mesh.scene_mesh(scene, max_error=error, grid=args.grid)
    mesh.write_mesh(args.output, poly)
    what = f"{args.grid}x{args.grid} grid" if args.grid else \
        f"within {error:.3g} (largest cell bound {poly.field_data['error_bound'][0]:.3g})"
    print(f"{scene.name}: {poly.n_cells} triangles, {poly.n_points} points, {what}; "
          f"wrote {args.output}")
    unproven = int(poly.field_data["unproven_cells"][0]) if "unproven_cells" in \
        poly.field_data else 0
    if unproven:
        print(f"paratrace: warning: {unproven} cell(s) stayed above {error:.3g} at a limit "
              "(a formula undefined there, or the deepest halving)", file=sys.stderr)
    return 0


def cmd_gui(args) -> int:
    if args.screenshot:
        _check_writable(args.screenshot, "--screenshot")
        if not os.environ.get("DISPLAY"):
            # without a display VTK tries X, warns, then falls back to Mesa's EGL: go there
            os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    from dataclasses import replace

    from .gui import WINDOW_SIZE, run

    tree = tree_options(args)
    if args.axis_boxes:
        tree = replace(tree, enclosure=Enclosure.BOX.value)
    view = {"colour_by": args.colour, "heat_quantity": args.heatmap, "cover": args.cover,
            "show_boxes": args.show_boxes, "show_parallelograms": args.parallelograms,
            "color_by": args.color_by}
    return run(args.scene, screenshot=args.screenshot, window_size=args.window or WINDOW_SIZE,
               level=args.level, size=args.size, **tree.as_dict(),
               **trace_options(args).as_dict(), **view)


#: Sides of a GUI window that ``--window`` accepts (its texts fit from 1200x500 up).
GUI_WINDOW_MIN = (320, 200)


def _window(text: str) -> tuple[int, int]:
    w, h = _size(text)
    if w < GUI_WINDOW_MIN[0] or h < GUI_WINDOW_MIN[1]:
        raise argparse.ArgumentTypeError(f"expected a window of at least "
                                         f"{GUI_WINDOW_MIN[0]}x{GUI_WINDOW_MIN[1]}, got "
                                         f"'{text}'")
    return w, h


def add_view_options(p: argparse.ArgumentParser) -> None:
    """What ``paratrace gui`` shows at first (:class:`app.model.ViewOptions`): every view
    mode of the window's controls, for a screenshot too."""
    g = p.add_argument_group("view (what the window shows at first; all are controls too)")
    g.add_argument("--window", type=_window, metavar="WxH",
                   help="the window's size in pixels (default 1500x600; texts fit from "
                   "1200x500 up)")
    g.add_argument("--color-by", choices=COLOR_MODES, metavar="MODE",
                   help="colour the traced surfaces by MODE instead of their scene's color_by: "
                   f"{', '.join(COLOR_MODES)}")
    # the choices of app.model.ENCLOSURE_COLOURS and HEAT_QUANTITIES (not imported: that
    # would load pyvista for every command; tests/gui/test_cli_view.py checks they agree)
    g.add_argument("--colour", choices=("level", "tightness"), default="level",
                   help="colour the enclosures by tree level (default) or by tightness, "
                   "axis box volume over enclosure volume")
    g.add_argument("--heatmap", choices=("iterations", "nodes"), default="iterations",
                   help="the heatmap counts Newton iterations (default) or tree nodes visited "
                   "per pixel")
    g.add_argument("--cover", action="store_true",
                   help="also show the leaves above the level, so the boxes cover the surface")
    g.add_argument("--axis-boxes", action="store_true",
                   help="axis-aligned boxes instead of parallelepipeds (as --enclosure box)")
    g.add_argument("--parallelograms", action="store_true",
                   help="the leaves' parallelograms (Fig. 7) instead of the surface preview")
    g.add_argument("--no-enclosures", dest="show_boxes", action="store_false",
                   help="hide the enclosures")


def add_trace_options(p: argparse.ArgumentParser) -> None:
    """The options of :class:`core.config.TraceOptions`, with its defaults."""
    d = TraceOptions()
    g = p.add_argument_group("iteration (Sect. 4)")
    g.add_argument("--max-iterations", type=_count_positive, default=d.max_iterations,
                   metavar="N", help=f"Newton steps per start (default {d.max_iterations})")
    g.add_argument("--newton-tolerance", type=_positive, default=d.newton_tolerance,
                   metavar="E", help="relative residual of a converged hit "
                   f"(default {d.newton_tolerance:g})")
    g.add_argument("--retry-depth", type=_count, default=d.retry_depth, metavar="N",
                   help="levels a leaf is split for a ray whose iteration failed "
                   f"(default {d.retry_depth}; 0: no retries)")


def trace_options(args) -> TraceOptions:
    """The :class:`TraceOptions` of parsed command-line options."""
    names = [n for n in TraceOptions.names() if hasattr(args, n)]
    try:
        return TraceOptions(**{k: getattr(args, k) for k in names})
    except ValueError as err:
        raise UsageError(f"paratrace {args.command}: {err}") from None


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    try:
        size = int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH such as 640x480, got '{text}'") \
            from None
    if not sep or not all(1 <= s <= 16384 for s in size):
        raise argparse.ArgumentTypeError(f"expected WxH with sides in 1..16384, got '{text}'")
    return size


def _count_positive(text: str) -> int:
    n = _count(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return n


def _samples(text: str) -> int:
    n = _count_positive(text)
    if n > MAX_SAMPLES:
        raise argparse.ArgumentTypeError(f"must be in 1..{MAX_SAMPLES} (as a scene's "
                                         f"[render] samples), got {text}")
    return n


def add_tree_options(p: argparse.ArgumentParser) -> None:
    """The options of :class:`core.config.TreeOptions`, with its defaults."""
    d = TreeOptions()
    g = p.add_argument_group("tree (Sect. 4)")
    g.add_argument("--tolerance", type=_positive, default=d.tolerance, metavar="R",
                   help=f"largest corner-box size / part size of a leaf (default {d.tolerance})")
    g.add_argument("--max-corner", type=_positive, default=d.max_corner, metavar="C",
                   help="corner-box size, relative to the surface, above which a part is "
                   f"halved whatever its ratio (default {d.max_corner:g})")
    g.add_argument("--min-size", type=_nonnegative, default=d.min_size, metavar="S",
                   help="corner-box size, relative to the surface, below which a part is not "
                   f"halved (default {d.min_size:g})")
    g.add_argument("--max-depth", type=_count, default=d.max_depth, metavar="N",
                   help=f"limit: deepest tree level (default {d.max_depth})")
    g.add_argument("--min-width", type=_nonnegative, default=d.min_width, metavar="W",
                   help="limit: smallest parameter width of a part, relative to the domain "
                   f"(default {d.min_width:g})")
    g.add_argument("--max-parts", type=_count, default=d.max_parts, metavar="N",
                   help=f"limit: most parts in the tree (default {d.max_parts})")
    g.add_argument("--singular-width", type=_nonnegative, default=d.singular_width,
                   metavar="W", help="limit: parameter width, relative to the domain, below "
                   f"which a part that stays unbounded is not halved (default "
                   f"{d.singular_width:g})")
    g.add_argument("--enclosure", choices=ENCLOSURES, default=d.enclosure,
                   help=f"enclosure of a part (default {d.enclosure})")
    g.add_argument("--no-reduce", dest="reduce", action="store_false",
                   help="skip the bottom-up reduction of parents")
    g.add_argument("--no-box-if-tighter", dest="box_if_tighter", action="store_false",
                   help="keep every node's parallelepiped, even where its axis box is "
                   "tighter (the paper's enclosures, Figs. 6-7)")
    g.add_argument("--no-tree-cache", dest="tree_cache", action="store_false",
                   help="build the tree afresh and do not store it (render, verify; the cache "
                   "is PARATRACE_CACHE_DIR/trees, capped by PARATRACE_TREE_CACHE_SIZE, "
                   "default 1G)")


def add_memory_option(p: argparse.ArgumentParser) -> None:
    """``--max-memory``: the estimate of :mod:`app.limits` must stay below it."""
    p.add_argument("--max-memory", type=_bytes, default=None, metavar="SIZE",
                   help="refuse up front a run estimated to need more memory than this, e.g. "
                   "4G or 512M (default: 4G, or half the machine's memory where less)")


def _bytes(text: str) -> int:
    try:
        return parse_bytes(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _check_memory(args, *, pixels: int = 0, rays: int = 0, trees: int = 0,
                  image_what: str = "") -> None:
    """Refuse (exit 2, one line) a run whose memory estimate exceeds ``--max-memory``."""
    limit = args.max_memory or default_max_memory()
    need = memory_needed(pixels=pixels, rays=rays, trees=trees, max_parts=args.max_parts)
    message = check_memory(need, limit, args.command, image_what)
    if message:
        raise UsageError(message)


def tree_options(args) -> TreeOptions:
    """The :class:`TreeOptions` of parsed command-line options."""
    try:
        return TreeOptions(**{k: getattr(args, k) for k in TreeOptions.names()})
    except ValueError as err:
        raise UsageError(f"paratrace {args.command}: {err}") from None


def _number(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: '{text}'") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"not a finite number: '{text}'")
    return x


def _positive(text: str) -> float:
    x = _number(text)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return x


def _nonnegative(text: str) -> float:
    x = _number(text)
    if not x >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return x


#: The largest count an option takes (counts reach numba kernels as 32-bit integers).
_COUNT_MAX = 2**31 - 1


def _count(text: str) -> int:
    digits = text.strip().lstrip("+-").lstrip("0")
    if len(digits) > len(str(_COUNT_MAX)) and digits.isdigit():
        raise argparse.ArgumentTypeError(f"too large: at most {_COUNT_MAX}, got "
                                         f"{len(digits)} digits")
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: '{text}'") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    if n > _COUNT_MAX:
        raise argparse.ArgumentTypeError(f"too large: at most {_COUNT_MAX}, got {text}")
    return n


def _box_bounds(pair, name: str) -> tuple[float, float]:
    """The box edge ``[LO, HI]``, each bound enclosed outward (``pi`` is not a double)."""
    g = Graph()
    nodes = []
    for k, text in enumerate(pair):
        node = g.nodes[g.parse(text, field=f"--{name} {'LO' if k == 0 else 'HI'}")]
        if node.op != "const":
            raise UsageError(f"paratrace enclose: --{name} bounds must be constants, "
                             f"got '{text}'")
        nodes.append(node)
    lo, hi = nodes[0].lo, nodes[1].hi
    if not (math.isfinite(lo) and math.isfinite(hi)) or not lo <= hi:
        raise UsageError(f"paratrace enclose: --{name} needs finite LO <= HI, "
                         f"got [{pair[0]}, {pair[1]}]")
    return lo, hi


def _looks_like_surface(text: str) -> bool:
    """Whether FORMULA names a surface file or a sample surface (a near miss raises)."""
    if text.endswith(".toml") or text in sample_names():
        return True
    if text.isidentifier() and text not in ("u", "v", "pi", "e") and \
            difflib.get_close_matches(text, sample_names(), n=1, cutoff=0.75):
        resolve(text)  # raises SceneError with "did you mean"
    try:
        return Path(text).is_file()
    except (OSError, ValueError):
        return False


def _param_texts(args) -> dict[str, str]:
    params = {}
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            raise UsageError(f"paratrace {args.command}: --param needs NAME=VALUE, "
                             f"got '{item}'")
        params[name.strip()] = value.strip()
    return params


def _param_values(surface: Surface, params: dict[str, str], command: str) -> np.ndarray:
    """The surface's parameter values with ``--param`` overrides (constant formulas)."""
    values = surface.param_values.copy()
    names = list(surface.params)
    for name, text in params.items():
        if name not in names:
            near = difflib.get_close_matches(name, names, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else \
                f" (it has {', '.join(names) or 'none'})"
            raise UsageError(f"paratrace {command}: unknown parameter '{name}'{hint}")
        g = Graph()
        node = g.nodes[g.parse(text, field=f"--param {name}")]
        if node.op != "const":
            raise UsageError(f"paratrace {command}: --param {name} must be a constant")
        spec = surface.params[name]
        if not spec.min <= node.value <= spec.max:
            raise UsageError(f"paratrace {command}: --param {name} = {node.value:g} is outside "
                             f"[{spec.min:g}, {spec.max:g}]")
        values[names.index(name)] = node.value
    return values


def _apply_params(scene, args) -> None:
    """``--param NAME=VALUE`` overrides for the scene's first surface."""
    if args.param:
        first = scene.surfaces[0]
        values = _param_values(first.surface, _param_texts(args), args.command)
        first.params = dict(zip(first.surface.params, values.tolist(), strict=True))


def cmd_enclose(args) -> int:
    params = _param_texts(args)
    if _looks_like_surface(args.formula):
        surface = load_surface(args.formula)
        fields = ["x", "y", "z"]
        formulas = [surface.x, surface.y, surface.z]
    else:
        names = {k: 0.0 for k in params}
        Graph(names).parse(args.formula, field="formula")  # errors name the field
        surface = Surface.from_formulas(args.formula, "0", "0", params=names, name="formula")
        fields, formulas = ["formula"], [args.formula]
    u = _box_bounds(args.u, "u") if args.u else surface.u
    v = _box_bounds(args.v, "v") if args.v else surface.v
    values = _param_values(surface, params, "enclose")
    value, du, dv, flag = surface.enclose(u, v, values)
    results = {f: {"value": value[k].tolist(), "du": du[k].tolist(), "dv": dv[k].tolist()}
               for k, f in enumerate(fields)}
    if args.json:                     # +-inf as "inf"/"-inf", undefined (NaN) as null
        out = {"u": list(u), "v": list(v), "defined_everywhere": not flag}
        if fields == ["formula"]:
            out.update(results["formula"])
        else:
            out.update(results)
        print(json_text(out))
        return 0
    print(f"box: u in [{u[0]!r}, {u[1]!r}], v in [{v[0]!r}, {v[1]!r}]")
    for f, text in zip(fields, formulas, strict=True):
        r = results[f]
        label = "" if f == "formula" else f"{f} = "
        print(f"{label}{text}")
        for key, name in (("value", "value"), ("du", "d/du "), ("dv", "d/dv ")):
            lo, hi = r[key]
            print(f"  {name:6s} [{lo!r}, {hi!r}]")
    if flag:
        print("note: part of the box lies outside a function's domain (or on a "
              "discontinuity); the bounds enclose every defined value")
    return 0


def cmd_inspect(args) -> int:
    from ..core.scene import load_scene

    options = tree_options(args)
    scene = load_scene(args.scene)             # a surface, or every surface of a scene
    _apply_params(scene, args)
    _check_memory(args, trees=2)               # a surface's tree and its twin at a time
    several = len(scene.surfaces) > 1
    if args.export and several:
        raise UsageError(f"paratrace inspect: --export {args.export}: the scene "
                         f"'{args.scene}' has {len(scene.surfaces)} surfaces; export the "
                         "tree of one surface file")
    with together() as outputs:
        _stage_outputs(outputs, "inspect", [("--export", args.export)], _inputs(scene))
        reports = [_inspect_surface(placed.surface,
                                    placed.surface._values(placed.params or None), options)
                   for placed in scene.surfaces]
        if args.export:
            with atomic_output(args.export) as f:
                np.savez_compressed(f, **reports[0][1].arrays())
    summaries = [summary for summary, _ in reports]
    if args.json:
        out = {"scene": scene.name, "surfaces": summaries} if several else summaries[0]
        print(json_text(out))
        return 0
    for k, summary in enumerate(summaries):
        if k:
            print()
        _print_inspect(summary, options)
    if args.export:
        print(f"wrote {args.export}")
    return 0


def _inspect_surface(surface, values, options: TreeOptions):
    """The summary of one surface's tree (and the tree): its per-level volumes against the
    twin tree of the other enclosure kind, built on the same parts."""
    from dataclasses import replace

    from ..core.tree import build_tree

    kernels = surface.kernels()
    # the same subdivision for every kind: only the enclosures differ
    trees = {kind: build_tree(surface, replace(options, enclosure=kind.value), values)
             for kind in Enclosure}
    tree = trees[Enclosure(options.enclosure)]
    pp, box = trees[Enclosure.PARALLELEPIPED], trees[Enclosure.BOX]
    levels = []
    for a, b in zip(pp.levels(), box.levels(), strict=True):
        levels.append({"level": a["level"], "nodes": a["nodes"],
                       "volume_parallelepiped": a["volume_parallelepiped"],
                       "volume_parallelepiped_unreduced": a["volume_unreduced"],
                       "volume_box": b["volume_unreduced"],
                       "volume_box_reduced": b["volume_parallelepiped"]})
    for line in tree.limit_warnings():
        print(f"paratrace: warning: {surface.name}: {line}", file=sys.stderr)
    summary = {
        "surface": surface.name, "parts": tree.parts, "leaves": tree.leaves,
        "depth": tree.depth, "build_seconds": tree.build_seconds,
        "compile_seconds": kernels.seconds, "kernels_cached": kernels.cached,
        "bytes": tree.nbytes, "bytes_per_part": tree.nbytes / tree.parts,
        "limits": tree.limits, "options": options.as_dict(),
        "params": dict(zip(surface.params, np.asarray(values).tolist(), strict=True)),
        "levels": levels,
    }
    return summary, tree


def _print_inspect(summary: dict, options: TreeOptions) -> None:
    s = summary
    print(f"{s['surface']}: {s['parts']} parts ({s['leaves']} leaves), depth {s['depth']}, "
          f"built in {s['build_seconds']:.3f} s, {s['bytes_per_part']:.0f} bytes/part")
    print(f"tolerance {options.tolerance:g}, enclosure {options.enclosure}, reduction "
          f"{'on' if options.reduce else 'off'}; kernels "
          f"{'loaded' if s['kernels_cached'] else 'compiled'} in "
          f"{s['compile_seconds']:.2f} s")
    print("summed enclosure volumes per level (the same parts; box/pp = how much larger the "
          "axis boxes are)")
    head = ("level", "nodes", "parallelepipeds", "unreduced", "boxes", "boxes reduced",
            "box/pp")
    print(f"{head[0]:>5} {head[1]:>7} {head[2]:>15} {head[3]:>11} {head[4]:>11} "
          f"{head[5]:>13} {head[6]:>8}")
    for lv in s["levels"]:
        p, b = lv["volume_parallelepiped"], lv["volume_box"]
        ratio = b / p if p > 0 else math.inf
        print(f"{lv['level']:5d} {lv['nodes']:7d} {p:15.4g} "
              f"{lv['volume_parallelepiped_unreduced']:11.4g} {b:11.4g} "
              f"{lv['volume_box_reduced']:13.4g} {ratio:8.3g}")


def _prepare(args, scene, tree_opts, trace_opts):
    """:func:`core.render.prepare` with the tree cache unless ``--no-tree-cache``, and a
    progress bar for tree builds that take more than a second (on a terminal)."""
    from ..core import tree_cache
    from ..core.render import prepare

    progress = _tree_checkpoints if getattr(args, "quiet", False) else _tree_bar
    with tree_cache.settings(cache=getattr(args, "tree_cache", True), progress=progress):
        return prepare(scene, tree_opts, trace_opts)


def _tree_bar(name: str):
    """A reporter for :func:`core.tree_cache.cached_tree`: levels done, parts so far."""
    from tqdm import tqdm

    bar = tqdm(desc=f"tree of {name}", unit=" levels", delay=1.0, disable=None, leave=False,
               file=sys.stderr)

    def update(levels: int, parts: int) -> None:
        checkpoint()
        bar.set_postfix_str(f"{parts} parts", refresh=False)
        bar.update(levels - bar.n)

    update.close = bar.close
    return update


def _tree_checkpoints(name: str):
    """The quiet reporter for :func:`core.tree_cache.cached_tree`: no bar, only
    :func:`checkpoint` after every level."""
    def update(levels: int, parts: int) -> None:
        checkpoint()

    update.close = lambda: None
    return update


def cmd_render(args) -> int:
    from dataclasses import replace

    from ..core.scene import load_scene

    tree_opts, trace_opts = tree_options(args), trace_options(args)
    scene = load_scene(args.scene)
    output = args.output or f"{Path(scene.source or 'render').stem}.png"
    if Path(output).suffix.lower() not in (".png", ".exr"):
        raise UsageError(f"paratrace render: -o {output}: unsupported image format "
                         f"'{Path(output).suffix}' (use .png or .exr)")
    _apply_params(scene, args)
    if args.color_by:
        if cluster_address(args):
            raise UsageError("paratrace render: --color-by is not sent to a cluster; set "
                             "color_by in the scene file instead")
        for placed in scene.surfaces:
            placed.color_by = args.color_by
    if args.legend and not any(p.color_by in MAPPED for p in scene.surfaces):
        raise UsageError(f"paratrace render: --legend {args.legend}: no surface is coloured "
                         f"by a number (color_by {', '.join(MAPPED)}; or --color-by)")
    width, height = args.size or (scene.render.width, scene.render.height)
    samples = args.samples or scene.render.samples
    scene.render = replace(scene.render, width=width, height=height, samples=samples)
    _check_memory(args, pixels=width * height, rays=width * height * samples,
                  trees=len(scene.surfaces),
                  image_what=f"{width}x{height} pixels x {samples} samples")
    with together() as outputs:            # every output renamed at the end, or none
        _stage_outputs(outputs, "render", [
            ("-o", output), ("--heatmap", args.heatmap),
            ("--nodes-heatmap", args.nodes_heatmap), ("--stats", args.stats),
            ("--legend", args.legend)],
            _inputs(scene))
        address = cluster_address(args)
        if address:
            image = _render_on_cluster(args, address, scene, tree_opts, trace_opts)
        else:
            image = _render_image(args, _prepare(args, scene, tree_opts, trace_opts))
        _write_render_outputs(args, image, output, _inputs(scene))
    st = image.stats
    _warn_framing(st.get("framing"))
    if st.get("unsettled_rays"):
        print(f"paratrace: warning: {st['unsettled_rays']} ray(s) unsettled: a nearer hit than "
              "the one drawn is not ruled out for them (beside a singular line or a "
              "tangency, neither the retries nor the certified search decided)",
              file=sys.stderr)
    if st.get("primary_rays") and not st.get("hits"):
        print("paratrace: warning: no primary ray hit a surface: the picture is the background "
              "alone (the camera misses the surface, or it is thinner than a pixel; "
              "`paratrace verify` says which rays are proven misses)", file=sys.stderr)
    if not args.quiet:
        print(f"{scene.name}: {width}x{height}x{samples}, {st['rays']} rays "
              f"({st['primary_rays']} primary, {st['shadow_rays']} shadow, "
              f"{st['reflection_rays']} reflection), {st['hits']} hits; "
              f"{st['newton_iterations_per_hit']:.2f} Newton iterations per hit, "
              f"{st['nodes_visited_per_ray']:.1f} nodes per ray; "
              f"tree {st['leaves']} leaves, depth {st['tree_depth']}, "
              f"built in {st['build_seconds']:.2f} s; traced in {st['trace_seconds']:.2f} s "
              f"({st['rays_per_second'] / 1e6:.2f} M rays/s); wrote {output}")
    return 0


def _warn_framing(framing: dict | None) -> None:
    """One warning line where the automatic camera frames only part of the surface
    (:class:`core.camera.Framing`, the statistics' ``framing``): what it left out, and how
    to frame the rest."""
    if framing and not framing["whole"]:
        print(f"paratrace: warning: the automatic camera frames part of the surface: "
              f"{framing['note']}; to frame another part, give the surface or scene file a "
              "[camera] table (position, look_at, up, fov)", file=sys.stderr)


def _render_image(args, prep):
    """Trace the prepared scene in this process, with a progress bar over rows."""
    from ..core.render import render

    for tree in prep.trees:
        for line in tree.limit_warnings():
            print(f"paratrace: warning: {line}", file=sys.stderr)
    with _progress_bar(args, "render", "rows") as progress:
        return render(prep, progress=progress)


def _render_on_cluster(args, address: str, scene, tree_opts, trace_opts):
    """Render on a Dask cluster (:mod:`app.cluster`), with a progress bar over tasks."""
    from .cluster import SceneData

    data = SceneData.of(scene)
    with on_cluster(args, address) as cluster, \
            _progress_bar(args, "render", "tasks") as progress:
        image, warnings = cluster.render(data, tree_opts, trace_opts, progress,
                                         tree_cache=getattr(args, "tree_cache", True))
    for line in warnings:
        print(f"paratrace: warning: {line}", file=sys.stderr)
    image.stats["scene"] = scene.name
    return image


@contextlib.contextmanager
def _progress_bar(args, desc: str, unit: str):
    """A ``progress(done, total)`` for a bar on a terminal (none with ``--quiet``) that also
    calls :func:`checkpoint`."""
    bar = None
    if not getattr(args, "quiet", False):
        from tqdm import tqdm
        bar = tqdm(unit=unit, desc=desc, leave=False, disable=None)

    def progress(done, total):
        checkpoint()
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        yield progress
    finally:
        if bar is not None:
            bar.close()


def add_cluster_option(p: argparse.ArgumentParser) -> None:
    """``--cluster ADDRESS|local:N`` (:mod:`app.cluster`; default ``$PARATRACE_CLUSTER``)."""
    p.add_argument("--cluster", metavar="ADDRESS|local:N",
                   help="run the work on a Dask cluster: a scheduler's address "
                   "(tcp://host:8786) or local:N for N local worker processes; the results "
                   "are the same bit for bit (default: $PARATRACE_CLUSTER, else this "
                   "process)")


def cluster_address(args) -> str | None:
    """The cluster a command runs on: ``--cluster``, else ``$PARATRACE_CLUSTER``, else None."""
    value = args.cluster if getattr(args, "cluster", None) is not None else \
        os.environ.get("PARATRACE_CLUSTER", "")
    return value.strip() or None


@contextlib.contextmanager
def on_cluster(args, address: str):
    """:class:`app.cluster.Cluster` for a command; its errors as one line, exit 2."""
    from .cluster import Cluster, ClusterError

    try:
        with Cluster(address) as cluster:
            yield cluster
    except ClusterError as err:
        raise UsageError(f"paratrace {args.command}: {err}") from None


def cluster_sweep(cluster, scene, width: int, height: int, time_size, progress):
    """:func:`core.tradeoff.run_sweep` on a cluster: the reference in bands of rays, then
    one task per setting."""
    from ..core.config import TraceOptions, TreeOptions
    from ..core.render import prepare
    from ..core.tradeoff import settings
    from .cluster import SceneData

    base = prepare(scene)
    data = SceneData.of(scene, camera=base.camera)
    _, ref = cluster.rays(data, TreeOptions(), TraceOptions(), width, height, fast=False)
    todo = list(settings())
    rows = cluster.settings(data, todo, base.camera, ref, (width, height), time_size,
                            progress)
    return rows, ref


def _write_render_outputs(args, image, output: str, inputs=()) -> None:
    """Write every output of ``render`` asked for (to their temporaries, inside
    :func:`cmd_render`'s :func:`app.files.together`)."""
    from ..core.coloring import colormap
    from . import images

    st = image.stats
    data = {k: v for k, v in image.channels().items() if k not in ("R", "G", "B")}
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", images.Float32RangeWarning)
        attributes = images.render_attributes(st, inputs) \
            if Path(output).suffix.lower() == ".exr" else None
        images.write_image(output, image.rgb, data, attributes)
    for w in caught:                   # values beyond float32: one line each (README)
        if issubclass(w.category, images.Float32RangeWarning):
            print(f"paratrace: warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    hit = image.surface_index >= 0
    if args.heatmap:
        images.write_heatmap(args.heatmap, image.iterations, mask=hit,
                             vmax=_scale_top(image.iterations[hit]))
    if args.nodes_heatmap:
        images.write_heatmap(args.nodes_heatmap, image.nodes, mask=None,
                             label="tree nodes visited per pixel",
                             vmax=_scale_top(image.nodes.ravel()), hits=hit)
    if args.stats:
        images.write_json(args.stats, st)
    if args.legend:
        names = st.get("surfaces") or []
        images.write_legend(args.legend, [
            (name, c["label"], tuple(c["range"]), colormap(c["color_by"]))
            for name, c in zip(names, st["colorings"], strict=True) if "range" in c])


def cmd_verify(args) -> int:
    from ..core.render import summary
    from ..core.scene import load_scene
    from ..core.verify import verify

    tree_opts, trace_opts = tree_options(args), trace_options(args)
    scene = load_scene(args.scene)
    _apply_params(scene, args)
    width, height = args.size
    _check_memory(args, pixels=width * height, rays=width * height,
                  trees=len(scene.surfaces), image_what=f"{width}x{height} rays")
    address = cluster_address(args)
    if address:
        from ..core.verify import primary, report
        from .cluster import SceneData

        with on_cluster(args, address) as cluster:   # before the client's own work
            prep = _prepare(args, scene, tree_opts, trace_opts)
            primary(prep, width, height)              # the camera's rays are finite
            data = SceneData.of(scene, camera=prep.camera)
            with _progress_bar(args, "verify", "tasks") as progress:
                fast, ref = cluster.rays(data, tree_opts, trace_opts, width, height,
                                         progress, tree_cache=args.tree_cache)
        result = report(prep, fast, ref, width, height)
    else:
        prep = _prepare(args, scene, tree_opts, trace_opts)
        result = verify(prep, width, height)
    _warn_framing(summary(prep)["framing"])
    result["options"] = {"tree": tree_opts.as_dict(), "trace": trace_opts.as_dict()}
    if args.json:
        print(json_text(result))
    else:
        print(f"{scene.name}: {result['rays']} rays at {width}x{height}, {result['hits']} "
              f"certified hits; missed {result['missed']}, false hits "
              f"{result['false_hits']}, wrong depth {result['wrong_depth']}, undecided "
              f"{result['undecided']}; depth error max {result['depth_error_max']:.3g} "
              f"({result['depth_error_max_relative']:.3g} of the scene), normal error max "
              f"{result['normal_error_deg_max']:.3g} deg; "
              f"{result.get('verdict', 'passed' if result['passed'] else 'failed').upper()}"
              + (f" (more than {result['undecided_share_max']:.0%} of the rays undecided)"
                 if result.get("verdict") == "inconclusive" else ""))
        for col, row, kind in result["pixels"]:
            print(f"  pixel ({col}, {row}): {kind}")
    return 0 if result["passed"] else 1


def _scale_top(values) -> float | None:
    """Top of a heatmap's colour scale: the 99.5th percentile, so that a few retried rays
    (shown saturated, with an arrow on the bar) do not flatten the rest."""
    if len(values) == 0:
        return None
    return max(1.0, float(np.percentile(values, 99.5)))


def _check_writable(path: str, option: str) -> None:
    """Fail early (exit 2) when an output file cannot be written."""
    folder = Path(path).resolve().parent
    if not folder.is_dir():
        raise UsageError(f"paratrace: {option} {path}: no such directory '{folder}'")
    if Path(path).is_dir():
        raise UsageError(f"paratrace: {option} {path}: is a directory")


def _inputs(scene) -> list[str]:
    """The files a command reads: the scene file and every surface file it places."""
    paths = [scene.source] + [p.surface.source for p in scene.surfaces]
    return list(dict.fromkeys(p for p in paths if p))


def _same_file(a: str, b: str) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _stage_outputs(outputs, command: str, named, inputs) -> None:
    """Check and reserve every output ``(option, path)`` before the work starts: an output
    that is one of the ``inputs``, or two outputs that are the same file, are refused (exit
    2); an output that cannot be created fails now, with nothing done or touched."""
    for option, path in named:
        if not path:
            continue
        _check_writable(path, option)
        for source in inputs:
            if _same_file(path, source):
                raise UsageError(f"paratrace {command}: {option} {path} is an input of this "
                                 f"command ('{source}'): choose another output name")
        try:
            outputs.reserve(path, option)
        except FileExistsError as err:
            raise UsageError(f"paratrace {command}: {err}") from None


class Interrupted(KeyboardInterrupt):
    """SIGINT (Ctrl-C) or SIGTERM arrived: stop, remove temporaries, exit 128 + signal."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: The signal that interrupted this run (0: none); a second one only waits for the cleanup.
_signalled = [0]


#: True when :class:`Interrupted` was raised where Python could only print and drop it
#: (inside a ctypes callback of numba's compiler): :func:`checkpoint` raises it again.
_swallowed = [False]


def _on_unraisable(previous):
    """A ``sys.unraisablehook`` that keeps quiet about a dropped :class:`Interrupted` and
    remembers it; anything else goes to ``previous``."""
    def hook(unraisable):
        if isinstance(unraisable.exc_value, Interrupted):
            _swallowed[0] = True
            return
        previous(unraisable)
    return hook


def checkpoint(*_args) -> None:
    """Raise the interrupt that was dropped (see :data:`_swallowed`); called by progress
    reports and before outputs are renamed, so a Ctrl-C during a compile stops at the next
    of them and writes nothing."""
    if _swallowed[0]:
        _swallowed[0] = False
        raise Interrupted(_signalled[0] or signal.SIGINT)


def _on_signal(signum, frame):
    if _signalled[0]:
        return
    _signalled[0] = signum
    if files.committing[0]:            # the outputs are being renamed: all of them, then stop
        return
    raise Interrupted(signum)


def _install_signal_handlers() -> dict:
    """Turn SIGINT and SIGTERM into :class:`Interrupted` (a SIGINT that the caller ignores,
    as ``nohup`` does, stays ignored); returns the handlers to restore."""
    previous = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            old = signal.getsignal(sig)
            if sig == signal.SIGINT and old == signal.SIG_IGN:
                continue
            previous[sig] = signal.signal(sig, _on_signal)
    except ValueError:                 # not the main thread: leave signals alone
        pass
    _signalled[0] = 0
    _swallowed[0] = False
    return previous


def _interrupt_of(err: BaseException) -> int:
    """The signal number if ``err`` is (or was caused by) an interrupt, else 0: numba turns
    a KeyboardInterrupt raised in a callback into ``SystemError: CPUDispatcher(...)``."""
    seen = set()
    while err is not None and id(err) not in seen:
        seen.add(id(err))
        if isinstance(err, KeyboardInterrupt):
            return getattr(err, "signum", signal.SIGINT)
        err = err.__cause__ or err.__context__
    return _signalled[0]


def _interrupted(signum: int, installed_before: int = 0) -> int:
    remove_temporaries()
    name = signal.Signals(signum).name
    written = files.installed[installed_before:]
    what = f"after writing {', '.join(map(str, written))}" if written else \
        "output files left as they were"
    if sys.stderr.isatty():
        print("\r\033[K", end="", file=sys.stderr)   # over a progress bar's line
    print(printable(f"paratrace: interrupted by {name}: stopped; {what}"), file=sys.stderr)
    return 128 + signum


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    previous = _install_signal_handlers()
    before = len(files.installed)
    unraisable = sys.unraisablehook
    sys.unraisablehook = _on_unraisable(unraisable)
    files.before_commit.append(checkpoint)
    try:
        rc = _main(argv, before)
        if _signalled[0] and rc < 128:     # a signal deferred while outputs were renamed
            return _interrupted(_signalled[0], before)
        return rc
    except BaseException as err:       # an interrupt that came during the error handling
        signum = _interrupt_of(err)
        if not signum:
            raise
        return _interrupted(signum, before)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        sys.unraisablehook = unraisable
        files.before_commit.remove(checkpoint)


def _main(argv: list[str], before: int) -> int:
    try:
        args = build_parser().parse_args(_join_pairs(argv))
        return args.run(args)
    except KeyboardInterrupt as err:
        return _interrupted(_interrupt_of(err), before)
    except UsageError as err:
        print(printable(str(err)), file=sys.stderr)
    except (FormulaError, SceneError) as err:
        print(f"paratrace: {err}", file=sys.stderr)
    except BrokenPipeError:            # `paratrace ... | head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as err:             # an output file that cannot be written
        if _interrupt_of(err):
            return _interrupted(_interrupt_of(err), before)
        print(printable(f"paratrace: {err}"), file=sys.stderr)
    except Exception as err:
        signum = _interrupt_of(err)
        if not signum:
            raise
        return _interrupted(signum, before)
    return 2


if __name__ == "__main__":
    sys.exit(main())
