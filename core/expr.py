"""Formula text to expression graph: parsed with :mod:`ast`, never evaluated as Python.

The user provides only the formulas x(u,v), y(u,v), z(u,v) (Barth, Lieger and Schindler 1994,
Sect. 3.2: "the user only needs to provide the formula").  This module turns formula text into
a shared expression graph (a DAG):

* every node is hash-consed, so a common subexpression is one node even across x, y and z
  (the rain drop's ``sin(v)*(1-cos(v))/2`` is computed once);
* constant subexpressions are folded, each constant carrying its nearest double (for the point
  kernels) and an enclosing interval (for the interval kernels): a decimal literal such as
  ``0.1`` or the constant ``pi`` is not a double, and the interval kernels must not pretend
  it is;
* integer exponents become ``pown`` so that even powers stay non-negative in intervals.

Only a small whitelist of syntax is accepted (see :data:`FUNCTIONS` and docs/formats.rst); anything
else raises :class:`FormulaError` naming the field, the column and the offending text.

Examples
--------
>>> g = Graph()
>>> x = g.parse("u + cos(u)", field="x")
>>> g.nodes[x].op
'add'
"""

from __future__ import annotations

import ast
import difflib
import math
import os
import re
import warnings
from dataclasses import dataclass
from fractions import Fraction

#: Functions of the formula syntax and their arity (``None``: two or more arguments).
FUNCTIONS: dict[str, int | None] = {
    "sqrt": 1, "exp": 1, "log": 1, "sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1,
    "atan": 1, "sinh": 1, "cosh": 1, "tanh": 1, "abs": 1,
    "atan2": 2, "pow": 2, "min": None, "max": None,
}

#: Named constants: nearest double and an enclosing interval of the real number.
#: math.pi < pi < nextafter(math.pi, inf), math.e < e < nextafter(math.e, inf); checked
#: against mpmath in tests/test_expr.py.
CONSTANTS: dict[str, tuple[float, float, float]] = {
    "pi": (math.pi, math.pi, math.nextafter(math.pi, math.inf)),
    "e": (math.e, math.e, math.nextafter(math.e, math.inf)),
}

#: Longest formula accepted, in characters (a guard against pathological input).
MAX_FORMULA_LENGTH = 20_000
#: Deepest nesting accepted (the parser and the code generator recurse).
MAX_DEPTH = 200
#: Most nodes in one graph.
MAX_NODES = 50_000
#: Most operations one surface's kernels may hold (the formulas and their u- and
#: v-derivatives, after common subexpressions are merged). LLVM's compile time grows faster
#: than the size of a function: ``python benchmarks/compile.py`` (balanced sums of
#: ``sin(k*u+v)``, a fresh process and an empty kernel cache each, on a busy 2-core machine)
#: measured 4.7 s at 132 operations, 20 s at 537, 50 s at 1077, 56 s at 1194 (133 terms, the
#: most the limit accepts) and 195 s at 2157 (36-47 ms per operation up to the limit, 90
#: beyond it); 1000 terms (9000 operations) took more than nine minutes. The samples need
#: at most 165. ``$PARATRACE_MAX_OPERATIONS`` raises it.
MAX_COMPILE_OPERATIONS = 1200
COMPILE_LIMIT_ENV = "PARATRACE_MAX_OPERATIONS"

_COMMUTATIVE = frozenset({"add", "mul", "min", "max"})
_BINOPS = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div", ast.Pow: "pow"}

#: What a rejected piece of Python syntax is called in an error message.
_FORBIDDEN = {
    ast.Attribute: "attribute access", ast.Subscript: "subscripts", ast.Lambda: "lambdas",
    ast.ListComp: "comprehensions", ast.SetComp: "comprehensions",
    ast.DictComp: "comprehensions", ast.GeneratorExp: "comprehensions",
    ast.Compare: "comparisons", ast.BoolOp: "'and'/'or'", ast.IfExp: "conditional expressions",
    ast.List: "lists", ast.Tuple: "tuples", ast.Set: "sets", ast.Dict: "dictionaries",
    ast.JoinedStr: "strings", ast.NamedExpr: "assignments", ast.Starred: "starred arguments",
    ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield", ast.Slice: "slices",
}


_EXPONENT = re.compile(r"[eE]([+-]?[0-9]+)$")


def printable(text: str) -> str:
    """``text`` with control characters shown as escapes (``\\n``), so that an error that
    quotes user input stays one line and sends no terminal escape sequence."""
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii")
                   for ch in str(text))


class FormulaError(ValueError):
    """A formula that cannot be accepted.

    ``str(err)`` is one line: ``[source: ]field 'x', column 5: unknown name 'sn' (did you
    mean 'sin'?)``.  ``column`` is 1-based in the text the user typed.
    """

    def __init__(self, message: str, *, field: str = "formula", column: int | None = None,
                 text: str | None = None, source: str | None = None):
        self.message, self.field, self.column, self.text = message, field, column, text
        self.source = source
        super().__init__(str(self))

    def with_source(self, source: str) -> FormulaError:
        """The same error, prefixed with where the formula came from (a file name)."""
        return FormulaError(self.message, field=self.field, column=self.column,
                            text=self.text, source=source)

    def __str__(self) -> str:
        where = f"field '{self.field}'"
        if self.column is not None:
            where += f", column {self.column}"
        prefix = f"{self.source}: " if self.source else ""
        return printable(f"{prefix}{where}: {self.message}")


class FoldError(ArithmeticError):
    """A constant subexpression without a finite real value (``sqrt(-1)``, ``log(0)``)."""


@dataclass(frozen=True, slots=True)
class Node:
    """One node of the expression graph.

    ``op`` is one of ``const u v param`` (leaves), ``neg add sub mul div pown pow`` (the
    arithmetic of Eq. (3.3)), a function name of :data:`FUNCTIONS`, or one of the helper ops
    that automatic differentiation introduces (``sign``, ``min_d``, ``max_d``).  ``args`` are
    node ids; ``attr`` holds the parameter index of ``param`` and the exponent of ``pown``.
    A ``const`` holds its nearest double ``value`` and the enclosure ``[lo, hi]`` of the real
    number it stands for.
    """

    op: str
    args: tuple[int, ...] = ()
    attr: int = 0
    value: float = 0.0
    lo: float = 0.0
    hi: float = 0.0


def _enclose_fraction(q: Fraction) -> tuple[float, float, float]:
    """Nearest double of an exact rational and the tightest enclosing pair of doubles."""
    try:
        x = float(q)
    except OverflowError:
        x = math.inf if q > 0 else -math.inf
    if math.isinf(x):
        return x, (math.nextafter(x, 0.0) if x > 0 else -math.inf), \
            (math.inf if x > 0 else math.nextafter(x, 0.0))
    exact = Fraction(x)
    if exact == q:
        return x, x, x
    if exact < q:
        return x, x, math.nextafter(x, math.inf)
    return x, math.nextafter(x, -math.inf), x


class Graph:
    """A hash-consed expression graph shared by all formulas of one surface.

    Parameters
    ----------
    params : sequence of str
        Names of the surface's parameters; ``param`` nodes index into this list, and the
        kernels take the parameter values as an array in this order.
    """

    def __init__(self, params=()):
        self.params: tuple[str, ...] = tuple(params)
        self.nodes: list[Node] = []
        self._index: dict[Node, int] = {}
        self.defs: dict[str, int] = {}
        self.u = self.add(Node("u"))
        self.v = self.add(Node("v"))
        self._param_ids = [self.add(Node("param", attr=i)) for i in range(len(self.params))]

    # -- building -------------------------------------------------------------------------
    def add(self, node: Node) -> int:
        """Insert ``node`` (or find the equal one already there) and return its id."""
        found = self._index.get(node)
        if found is not None:
            return found
        if len(self.nodes) >= MAX_NODES:
            raise FormulaError(f"formula too large (more than {MAX_NODES} operations)")
        self.nodes.append(node)
        self._index[node] = len(self.nodes) - 1
        return len(self.nodes) - 1

    def const(self, value: float, lo: float | None = None, hi: float | None = None) -> int:
        """A constant node; without ``lo``/``hi`` the double ``value`` is exact."""
        lo = value if lo is None else lo
        hi = value if hi is None else hi
        # -0.0 and 0.0 are one constant (Node equality would keep them apart otherwise).
        value, lo, hi = value + 0.0, lo + 0.0, hi + 0.0
        return self.add(Node("const", value=value, lo=lo, hi=hi))

    def literal(self, q: Fraction) -> int:
        """The constant of an exact rational (a decimal literal), enclosed outward."""
        return self.const(*_enclose_fraction(q))

    def is_const(self, i: int, value: float | None = None) -> bool:
        """Whether node ``i`` is an exact constant (equal to ``value`` when given)."""
        n = self.nodes[i]
        if n.op != "const" or n.lo != n.hi:
            return False
        return value is None or n.value == value

    def op(self, name: str, *args: int, attr: int = 0) -> int:
        """Node ``name(*args)`` after constant folding and the obvious identities."""
        if name in _COMMUTATIVE:
            args = tuple(sorted(args))
        # Identities that are exact in real and interval arithmetic.
        nodes = self.nodes
        if name == "add":
            a, b = args
            if self.is_const(a, 0.0):
                return b
            if self.is_const(b, 0.0):
                return a
            if nodes[b].op == "neg":  # a + (-b) = a - b
                return self.op("sub", a, nodes[b].args[0])
            if nodes[a].op == "neg":
                return self.op("sub", b, nodes[a].args[0])
        elif name == "sub":
            a, b = args
            if self.is_const(b, 0.0):
                return a
            if self.is_const(a, 0.0):
                return self.op("neg", b)
            if nodes[b].op == "neg":  # a - (-b) = a + b
                return self.op("add", a, nodes[b].args[0])
        elif name == "mul":
            a, b = args
            if self.is_const(b):
                a, b = b, a
            if self.is_const(a, 1.0):
                return b
            if self.is_const(a, -1.0):
                return self.op("neg", b)
            if self.is_const(a) and nodes[b].op == "neg":  # c * (-x) = (-c) * x
                return self.op("mul", self.const(-nodes[a].value), nodes[b].args[0])
        elif name == "div" and self.is_const(args[1], 1.0):
            return args[0]
        elif name == "neg" and self.nodes[args[0]].op == "neg":
            return self.nodes[args[0]].args[0]
        elif name == "pown" and attr == 1:
            return args[0]
        if args and all(self.nodes[a].op == "const" for a in args):
            return self._fold(name, args, attr)
        return self.add(Node(name, args, attr))

    def _fold(self, name: str, args: tuple[int, ...], attr: int) -> int:
        """Fold an operation on constants: nearest double and interval enclosure."""
        from . import ops  # the one implementation of each operation

        consts = [self.nodes[a] for a in args]
        value = ops.point_value(name, [c.value for c in consts], attr)
        lo, hi = ops.interval_value(name, [(c.lo, c.hi) for c in consts], attr)
        if math.isnan(lo):  # empty: outside the domain, e.g. sqrt(-1)
            raise FoldError(f"is undefined (outside the domain of {name})")
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise FoldError("is not a finite number")
        if not (lo <= value <= hi) or math.isnan(value):
            value = min(max(value, lo), hi) if not math.isnan(value) else 0.5 * (lo + hi)
        return self.const(value, lo, hi)

    # -- parsing --------------------------------------------------------------------------
    def define(self, name: str, text: str, *, field: str | None = None) -> int:
        """Parse a helper definition (docs/formats.rst ``[defs]``) usable in later formulas."""
        field = field or f"defs.{name}"
        if not name.isidentifier() or name in FUNCTIONS or name in CONSTANTS \
                or name in ("u", "v") or name in self.params:
            raise FormulaError(f"'{name}' cannot be defined (reserved or not a name)",
                               field=field)
        self.defs[name] = self.parse(text, field=field)
        return self.defs[name]

    def parse(self, text, *, field: str = "formula") -> int:
        """Parse one formula and return its node id.

        Parameters
        ----------
        text : str or int or float
            The formula (a bare number is accepted, as TOML gives it).
        field : str
            Where the formula came from, for error messages (``"x"``, ``"u[1]"``).
        """
        return _Parser(self, field).parse(text)

    # -- inspection -----------------------------------------------------------------------
    def reachable(self, outputs) -> list[int]:
        """Ids of the nodes ``outputs`` depend on, in topological (id) order."""
        seen: set[int] = set()
        stack = [o for o in outputs if o is not None]
        while stack:
            i = stack.pop()
            if i in seen:
                continue
            seen.add(i)
            stack.extend(self.nodes[i].args)
        return sorted(seen)

    def depends_on(self, i: int) -> frozenset[str]:
        """Which of ``u``, ``v`` node ``i`` depends on (cached; iterative, since operands
        always come before the node, so a long chain of ``[defs]`` cannot recurse)."""
        deps = self.__dict__.setdefault("_deps", [])
        for k in range(len(deps), i + 1):
            n = self.nodes[k]
            deps.append(frozenset({n.op}) if n.op in ("u", "v")
                        else frozenset().union(*(deps[a] for a in n.args)))
        return deps[i]

    def to_text(self, i: int, depth: int = 0) -> str:
        """Formula text of node ``i`` (for messages and the code generator's comments);
        beyond 50 levels the rest is ``…``."""
        n = self.nodes[i]
        if depth > 50:
            return "…"
        a = [self.to_text(j, depth + 1) for j in n.args]
        if n.op == "const":
            return repr(n.value) if n.lo == n.hi else f"[{n.lo!r}, {n.hi!r}]"
        if n.op in ("u", "v"):
            return n.op
        if n.op == "param":
            return self.params[n.attr]
        infix = {"add": "+", "sub": "-", "mul": "*", "div": "/", "pow": "**"}
        if n.op in infix:
            return f"({a[0]} {infix[n.op]} {a[1]})"
        if n.op == "neg":
            return f"(-{a[0]})"
        if n.op == "pown":
            return f"({a[0]} ** {n.attr})"
        return f"{n.op}({', '.join(a)})"


def compile_limit() -> int:
    """:data:`MAX_COMPILE_OPERATIONS`, or ``$PARATRACE_MAX_OPERATIONS`` if set (an integer)."""
    text = os.environ.get(COMPILE_LIMIT_ENV, "").strip()
    if text:
        try:
            return int(text)
        except ValueError:
            raise FormulaError(f"{COMPILE_LIMIT_ENV}={text!r} is not an integer",
                               field=COMPILE_LIMIT_ENV) from None
    return MAX_COMPILE_OPERATIONS


def check_compile_size(g: Graph, outputs, name: str = "surface") -> int:
    """Refuse a graph too large to compile in seconds; returns its number of operations.

    The count is of the nodes the ``outputs`` reach (after hash-consing, i.e. common
    subexpressions merged), parameters and constants included.

    Raises
    ------
    FormulaError
        One line naming the surface, its size, the limit and how to raise it.
    """
    size = len(g.reachable(outputs))
    limit = compile_limit()
    if size > limit:
        raise FormulaError(
            f"surface '{name}' is too large to compile: {size} operations with its "
            f"derivatives, after common subexpressions (limit {limit}; set "
            f"{COMPILE_LIMIT_ENV}={size} to try, compiling may take many minutes)",
            field="x, y, z")
    return size


class _Parser:
    """Walks a whitelisted Python AST and builds graph nodes."""

    def __init__(self, graph: Graph, field: str):
        self.g, self.field = graph, field
        self.text = ""
        self.offsets: list[int] = []  # column in parsed text -> column in the user's text

    def error(self, message: str, node: ast.AST | None = None, col: int | None = None):
        if node is not None and hasattr(node, "col_offset"):
            col = node.col_offset
        column = None
        if col is not None:
            column = self.offsets[min(col, len(self.offsets) - 1)] + 1 if self.offsets else 1
        return FormulaError(message, field=self.field, column=column, text=self.text)

    def segment(self, node: ast.AST) -> str:
        """The user's text of an AST node (with ``^`` as typed)."""
        if not hasattr(node, "col_offset") or not self.offsets:
            return ""
        start = self.offsets[min(node.col_offset, len(self.offsets) - 1)]
        end_col = getattr(node, "end_col_offset", None)
        end = self.offsets[end_col] if end_col is not None and end_col < len(self.offsets) \
            else len(self.text)
        return self.text[start:end]

    def parse(self, text) -> int:
        if isinstance(text, bool) or not isinstance(text, (str, int, float)):
            raise FormulaError(f"expected a formula string or a number, got "
                               f"{type(text).__name__}", field=self.field)
        if not isinstance(text, str):
            if isinstance(text, float) and not math.isfinite(text):
                raise FormulaError(f"the number {text} is not finite", field=self.field)
            return self.g.literal(Fraction(text))
        self.text = text
        if len(text) > MAX_FORMULA_LENGTH:
            raise FormulaError(f"formula longer than {MAX_FORMULA_LENGTH} characters",
                               field=self.field)
        for k, ch in enumerate(text):
            if ch in "\n\r\t":
                continue
            if not ch.isascii() or not ch.isprintable() or ch in "#\\$?!`":
                hint = " (write 'pi')" if ch == "\u03c0" else ""
                raise FormulaError(f"unexpected character {ch!r}{hint}", field=self.field,
                                   column=k + 1, text=text)
        if not text.strip():
            raise FormulaError("empty formula", field=self.field, text=text)
        # '^' means power here (as in the paper); Python would read it as xor with the
        # wrong precedence, so it becomes '**' before parsing, with a map back to columns.
        parsed, self.offsets = [], []
        for k, ch in enumerate(text):
            if ch == "^":
                parsed.append("**")
                self.offsets += [k, k]
            elif ch in "\n\r":
                parsed.append(" ")  # one logical line: no statements can follow
                self.offsets.append(k)
            else:
                parsed.append(ch)
                self.offsets.append(k)
        self.offsets.append(len(text))
        source = "".join(parsed)
        try:
            with warnings.catch_warnings():      # "invalid decimal literal" for 1or u
                warnings.simplefilter("ignore", SyntaxWarning)
                tree = ast.parse(source.strip(), mode="eval")
        except SyntaxError as err:
            raise self._syntax_error(source, err) from None
        except (RecursionError, MemoryError, ValueError):
            raise FormulaError("formula nested too deeply or malformed", field=self.field,
                               text=text) from None
        # The stripped text was parsed: shift columns back to the user's text.
        shift = len(source) - len(source.lstrip())
        for node in ast.walk(tree):
            if hasattr(node, "col_offset"):
                node.col_offset = max(0, node.col_offset + shift)
                if getattr(node, "end_col_offset", None) is not None:
                    node.end_col_offset = max(0, node.end_col_offset + shift)
        return self.visit(tree.body, 0)

    def _syntax_error(self, source: str, err: SyntaxError) -> FormulaError:
        shift = len(source) - len(source.lstrip())
        col = None
        if err.offset is not None and (err.lineno or 1) == 1:
            col = max(0, err.offset - 1 + shift)
        msg = (err.msg or "invalid syntax").split(" (")[0]
        if msg.startswith("'(' was never closed") or msg.startswith("unexpected EOF"):
            msg = "unbalanced parentheses"
        elif msg.startswith("unmatched ')'") or msg.startswith("closing parenthesis"):
            msg = "unbalanced parentheses"
        elif msg == "invalid syntax. Perhaps you forgot a comma?":
            msg = "invalid syntax (missing operator?)"
        elif "decimal literal" in msg:
            msg = "a number directly followed by a name (write 2*u, not 2u)"
        if col is not None and col < len(source):
            start = self.offsets[col]
            near = self.text[start:start + 12].strip()
            if near:
                msg += f" near '{near}'"
        return self.error(msg, col=col)

    def visit(self, node: ast.AST, depth: int) -> int:
        try:
            return self._visit(node, depth)
        except FoldError as err:  # a constant subexpression without a real value
            raise self.error(f"'{self.segment(node)}' {err}", node) from None

    def _visit(self, node: ast.AST, depth: int) -> int:
        if depth > MAX_DEPTH:
            raise self.error(f"formula nested deeper than {MAX_DEPTH} levels", node)
        g = self.g
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                kind = "strings" if isinstance(node.value, (str, bytes)) else \
                    "complex numbers" if isinstance(node.value, complex) else \
                    f"'{node.value}'"
                raise self.error(f"{kind} not allowed: '{self.segment(node)}'", node)
            i = g.literal(self._exact(node))
            if not math.isfinite(g.nodes[i].value):
                raise self.error(f"number too large: '{self.segment(node)}'", node)
            return i
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return g.op("neg", self.visit(node.operand, depth + 1))
            if isinstance(node.op, ast.UAdd):
                return self.visit(node.operand, depth + 1)
            raise self.error(f"operator not allowed: '{self.segment(node)}'", node)
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                sym = {ast.FloorDiv: "//", ast.Mod: "%", ast.BitAnd: "&", ast.BitOr: "|",
                       ast.LShift: "<<", ast.RShift: ">>", ast.MatMult: "@",
                       ast.BitXor: "^"}.get(type(node.op), "?")
                col = node.left.end_col_offset or 0  # the operator follows the left side
                while col < len(self.offsets) - 1 and self.text[self.offsets[col]] in " \t":
                    col += 1
                raise self.error(f"operator '{sym}' is not allowed (use + - * / ** ^)",
                                 col=col)
            if op in ("mul", "div"):
                return self.product(node, depth)
            a = self.visit(node.left, depth + 1)
            b = self.visit(node.right, depth + 1)
            return self.power(a, b) if op == "pow" else g.op(op, a, b)
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        what = _FORBIDDEN.get(type(node), f"'{type(node).__name__}' syntax")
        raise self.error(f"{what} not allowed: '{self.segment(node)}'", node)

    def product(self, node: ast.BinOp, depth: int) -> int:
        """A chain of ``*`` and ``/``, reassociated so that common factors are shared.

        The factors are grouped by what they depend on — constants, parameters, v only,
        u only, both — and multiplied in that order, so that the rain drop's
        ``cos(u)*sin(v)*(1-cos(v))/2`` and ``sin(u)*sin(v)*(1-cos(v))/2`` share the node
        ``sin(v)*(1-cos(v))/2`` (with the constant folded in).
        """
        factors: list[tuple[ast.AST, bool]] = []

        def collect(n: ast.AST, inverted: bool, level: int):
            if level > MAX_DEPTH:
                raise self.error(f"formula nested deeper than {MAX_DEPTH} levels", n)
            if isinstance(n, ast.BinOp) and isinstance(n.op, (ast.Mult, ast.Div)):
                collect(n.left, inverted, level + 1)
                collect(n.right, inverted ^ isinstance(n.op, ast.Div), level + 1)
            else:
                factors.append((n, inverted))

        collect(node, False, depth)
        g = self.g
        groups: dict[int, list[tuple[int, bool]]] = {}
        for n, inverted in factors:
            i = self.visit(n, depth + 1)
            deps = g.depends_on(i)
            rank = 0 if g.nodes[i].op == "const" else \
                1 if not deps else 2 if deps == {"v"} else 3 if deps == {"u"} else 4
            groups.setdefault(rank, []).append((i, inverted))
        acc = None
        for rank in sorted(groups):
            # numerators before denominators within a group; stable order otherwise
            for i, inverted in sorted(groups[rank], key=lambda f: f[1]):
                if acc is None:
                    acc = g.op("div", g.const(1.0), i) if inverted else i
                else:
                    acc = g.op("div" if inverted else "mul", acc, i)
        return acc

    def _exact(self, node: ast.Constant) -> Fraction:
        """The exact rational a numeric literal stands for (from its text, not the double).

        A decimal exponent beyond ±400 is not expanded (``1e99999999`` would take minutes):
        such a literal overflows, or lies below the smallest double, where ``10**-400``
        encloses it as tightly."""
        text = self.segment(node).replace("_", "")
        exponent = _EXPONENT.search(text)
        if exponent and abs(int(exponent.group(1))) > 400:
            if int(exponent.group(1)) > 0 and float(node.value) != 0.0:
                raise self.error(f"number too large: '{text}'", node)
            return Fraction(0) if float(text.split("e")[0].split("E")[0] or 0) == 0 else \
                Fraction(1, 10**400)
        try:
            if text.lower().startswith(("0x", "0o", "0b")):
                return Fraction(int(text, 0))
            return Fraction(text)
        except (ValueError, ZeroDivisionError):
            return Fraction(node.value)

    def power(self, a: int, b: int) -> int:
        """``a ** b``: ``pown`` for an integer constant exponent, else the real ``pow``."""
        nb = self.g.nodes[b]
        if self.g.is_const(b) and float(nb.value).is_integer() and abs(nb.value) <= 2**31:
            return self.g.op("pown", a, attr=int(nb.value))
        return self.g.op("pow", a, b)

    def name(self, node: ast.Name) -> int:
        g, name = self.g, node.id
        if name == "u":
            return g.u
        if name == "v":
            return g.v
        if name in g.params:
            return g._param_ids[g.params.index(name)]
        if name in g.defs:
            return g.defs[name]
        if name in CONSTANTS:
            return g.const(*CONSTANTS[name])
        if name in FUNCTIONS:
            raise self.error(f"'{name}' is a function: call it as {name}(...)", node)
        known = ["u", "v", *g.params, *g.defs, *CONSTANTS, *FUNCTIONS]
        raise self.error(f"unknown name '{name}'{_suggest(name, known)}", node)

    def call(self, node: ast.Call, depth: int) -> int:
        g = self.g
        if not isinstance(node.func, ast.Name):
            what = "attribute access" if isinstance(node.func, ast.Attribute) else "this call"
            raise self.error(f"{what} not allowed: '{self.segment(node.func)}'", node)
        name = node.func.id
        if name not in FUNCTIONS:
            known = list(FUNCTIONS)
            if name in ("u", "v") or name in g.params or name in g.defs or name in CONSTANTS:
                raise self.error(f"'{name}' is not a function", node)
            raise self.error(f"unknown function '{name}'{_suggest(name, known)}", node)
        if node.keywords:
            raise self.error(f"{name}() takes no keyword arguments", node)
        if any(isinstance(a, ast.Starred) for a in node.args):
            raise self.error("starred arguments not allowed", node)
        arity, n = FUNCTIONS[name], len(node.args)
        if arity is None and n < 2:
            raise self.error(f"{name}() takes two or more arguments, got {n}", node)
        if arity is not None and n != arity:
            plural = "" if arity == 1 else "s"
            raise self.error(f"{name}() takes {arity} argument{plural}, got {n}", node)
        args = [self.visit(a, depth + 1) for a in node.args]
        if name == "pow":
            return self.power(*args)
        if name in ("min", "max"):
            out = args[0]
            for a in args[1:]:
                out = g.op(name, out, a)
            return out
        return g.op(name, *args)


def _suggest(name: str, known) -> str:
    known = list(known)
    lower = [k for k in known if k.lower() == name.lower()]  # Sin, U, PI
    close = lower or difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""
