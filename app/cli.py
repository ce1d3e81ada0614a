"""The ``paratrace`` command line (DESIGN.md, "Command line").

Exit status: 0 done, 1 a check failed, 2 bad input — then one line on stderr says what and
where, and no traceback is shown.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import sys
from pathlib import Path

from core.expr import FormulaError, Graph
from core.scene import SceneError, Surface, load_surface, resolve, sample_names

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
    return p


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


def _json_bound(x: float):
    return "inf" if x == math.inf else "-inf" if x == -math.inf else x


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


def cmd_enclose(args) -> int:
    params = {}
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            raise UsageError(f"paratrace enclose: --param needs NAME=VALUE, got '{item}'")
        params[name.strip()] = value.strip()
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
    values = surface.param_values.copy()
    names = list(surface.params)
    for name, text in params.items():
        if name not in names:
            raise UsageError(f"paratrace enclose: unknown parameter '{name}'")
        g = Graph()
        node = g.nodes[g.parse(text, field=f"--param {name}")]
        if node.op != "const":
            raise UsageError(f"paratrace enclose: --param {name} must be a constant")
        values[names.index(name)] = node.value
    value, du, dv, flag = surface.enclose(u, v, values)
    results = {f: {"value": value[k].tolist(), "du": du[k].tolist(), "dv": dv[k].tolist()}
               for k, f in enumerate(fields)}
    if args.json:
        def conv(r):
            return {k: [_json_bound(b) for b in r[k]] for k in ("value", "du", "dv")}
        out = {"u": list(u), "v": list(v), "defined_everywhere": not flag}
        if fields == ["formula"]:
            out.update(conv(results["formula"]))
        else:
            out.update({f: conv(results[f]) for f in fields})
        print(json.dumps(out))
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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(_join_pairs(argv))
        return args.run(args)
    except UsageError as err:
        print(str(err), file=sys.stderr)
    except (FormulaError, SceneError) as err:
        print(f"paratrace: {err}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
