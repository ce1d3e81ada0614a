"""Forward-mode automatic differentiation with two tangents, as a graph transformation.

Sect. 3.2 of Barth, Lieger and Schindler 1994 evaluates tuples ``(f, f')`` with the rules of
Eqs. (3.7)–(3.8).  Here each node ``f`` of the expression graph gets two tangent nodes
``(f_u, f_v)`` built by the same rules in the same hash-consed graph, so that

* a tangent that is structurally zero (``f`` does not depend on ``u``) is ``None`` and costs
  nothing;
* tangent subexpressions are shared with the values (``d sqrt(f) = f' / (2 sqrt(f))`` reuses
  the node ``sqrt(f)``);
* evaluating the extended graph in real arithmetic gives ``(f, f_u, f_v)`` at a point, and in
  interval arithmetic gives ``(F, F_u, F_v)`` over a box — Sect. 3.3: "take intervals in
  Sect. 3.2 instead of reals and use interval arithmetic".

Functions that are not differentiable everywhere (``abs``, ``min``, ``max``) get the
generalised derivative (``sign``, a selection between the operands' derivatives): its
interval enclosure contains every one-sided derivative, which is what the mean value
inclusion of Eq. (2.7) needs for Lipschitz functions.

Examples
--------
>>> from paratrace.core.expr import Graph
>>> g = Graph()
>>> f = g.parse("u*v + sin(u)")
>>> (du, dv), = tangents(g, [f])
>>> g.to_text(dv)
'u'

Second order (for the curvatures of the shading, not for the enclosures) is the same
transformation applied to the tangents: :func:`second_tangents` gives ``(f_uu, f_uv, f_vv)``.

>>> (uu, uv, vv), = second_tangents(g, [f])
>>> g.to_text(uu), g.to_text(uv), vv is None
('(-sin(u))', '1.0', True)
"""

from __future__ import annotations

from .expr import FoldError, Graph, Node


def tangents(g: Graph, outputs: list[int]) -> list[tuple[int | None, int | None]]:
    """The tangent nodes ``(d/du, d/dv)`` of each output, added to ``g``.

    Parameters
    ----------
    g : Graph
        The expression graph; tangent nodes are appended to it.
    outputs : list of int
        Node ids to differentiate.

    Returns
    -------
    list of (int or None, int or None)
        For each output, its u- and v-tangent node ids; ``None`` is a structural zero.
    """
    order = g.reachable(outputs)
    du: dict[int, int | None] = {}
    dv: dict[int, int | None] = {}
    for i in order:
        du[i] = _tangent(g, i, du, "u")
        dv[i] = _tangent(g, i, dv, "v")
    return [(du[o], dv[o]) for o in outputs]


def second_tangents(g: Graph, outputs: list[int]) -> list[tuple[int | None, ...]]:
    """The second derivative nodes ``(d²/du², d²/du dv, d²/dv²)`` of each output, added to
    ``g``: :func:`tangents` of the tangents (Eqs. 3.7–3.8 applied twice). ``f_uv`` is taken as
    the v-tangent of ``f_u`` (equal to the u-tangent of ``f_v`` wherever f is C²).

    Returns
    -------
    list of (int or None, int or None, int or None)
        ``None`` is a structural zero.
    """
    first = tangents(g, outputs)
    todo = [t for pair in first for t in pair if t is not None]
    second = dict(zip(todo, tangents(g, todo), strict=True))
    out = []
    for fu, fv in first:
        uu, uv = second.get(fu, (None, None)) if fu is not None else (None, None)
        vv = second[fv][1] if fv is not None else None
        out.append((uu, uv, vv))
    return out


def _log(g: Graph, f: int) -> int:
    """``log(f)``, left unfolded when ``f`` is a constant without a finite logarithm.

    ``pow(0, u)`` is a valid formula (0 for u > 0), but folding ``log(0)`` would raise; the
    node is evaluated set-based instead (empty, and the kernel's domain flag is set).
    """
    try:
        return g.op("log", f)
    except FoldError:
        return g.add(Node("log", (f,)))


def _tangent(g: Graph, i: int, d: dict[int, int | None], var: str) -> int | None:
    """Tangent of node ``i`` along ``var`` from its operands' tangents ``d`` (Eq. 3.7–3.8)."""
    n = g.nodes[i]
    if n.op in ("u", "v"):
        return g.const(1.0) if n.op == var else None
    if n.op in ("const", "param") or var not in g.depends_on(i):
        return None
    a = n.args
    da = [d[j] for j in a]
    op = g.op

    def mul(x, y):  # a product with a structural zero is a structural zero
        return None if x is None or y is None else op("mul", x, y)

    def add(x, y):
        return y if x is None else x if y is None else op("add", x, y)

    def neg(x):
        return None if x is None else op("neg", x)

    def sub(x, y):
        return neg(y) if x is None else x if y is None else op("sub", x, y)

    def div(x, y):
        return None if x is None else op("div", x, y)

    def const(c):
        return g.const(c)

    name = n.op
    if name == "neg":
        return neg(da[0])
    if name == "add":
        return add(da[0], da[1])
    if name == "sub":
        return sub(da[0], da[1])
    if name == "mul":  # (f g)' = f g' + f' g
        return add(mul(a[0], da[1]), mul(da[0], a[1]))
    if name == "div":  # (f / g)' = (f' - (f/g) g') / g
        return div(sub(da[0], mul(i, da[1])), a[1])
    if name == "pown":  # (f^n)' = n f^(n-1) f'
        k = n.attr
        if k == 0:  # f^0 = 1; the rule would divide by f (empty at f = 0)
            return None
        return mul(op("mul", const(float(k)), op("pown", a[0], attr=k - 1)), da[0])
    if name == "pow":  # (f^g)' = g f^(g-1) f' + f^g log(f) g'
        minus_one = op("sub", a[1], const(1.0))
        return add(mul(op("mul", a[1], op("pow", a[0], minus_one)), da[0]),
                   mul(op("mul", i, _log(g, a[0])), da[1]))
    if name == "sqrt":  # Eq. (3.8): (sqrt f)' = f' / (2 sqrt f)
        return div(da[0], op("mul", const(2.0), i))
    if name == "exp":
        return mul(i, da[0])
    if name == "log":
        return div(da[0], a[0])
    if name == "sin":  # Eq. (3.8): (sin f)' = cos(f) f'
        return mul(op("cos", a[0]), da[0])
    if name == "cos":
        return neg(mul(op("sin", a[0]), da[0]))
    if name == "tan":
        return mul(op("add", const(1.0), op("pown", i, attr=2)), da[0])
    if name in ("asin", "acos"):
        root = op("sqrt", op("sub", const(1.0), op("pown", a[0], attr=2)))
        t = div(da[0], root)
        return t if name == "asin" else neg(t)
    if name == "atan":
        return div(da[0], op("add", const(1.0), op("pown", a[0], attr=2)))
    if name == "sinh":
        return mul(op("cosh", a[0]), da[0])
    if name == "cosh":
        return mul(op("sinh", a[0]), da[0])
    if name == "tanh":
        return mul(op("sub", const(1.0), op("pown", i, attr=2)), da[0])
    if name == "abs":
        return mul(op("sign", a[0]), da[0])
    if name == "atan2":  # atan2(y, x)' = (x y' - y x') / (x^2 + y^2)
        y, x = a
        r2 = op("add", op("pown", x, attr=2), op("pown", y, attr=2))
        return div(sub(mul(x, da[0]), mul(y, da[1])), r2)
    if name in ("min", "max"):
        zero = const(0.0)
        sel = "min_d" if name == "min" else "max_d"
        return op(sel, a[0], a[1], da[0] if da[0] is not None else zero,
                  da[1] if da[1] is not None else zero)
    if name in ("min_d", "max_d"):  # a selection: select the operands' derivatives
        if da[2] is None and da[3] is None:
            return None
        zero = const(0.0)
        return op(name, a[0], a[1], da[2] if da[2] is not None else zero,
                  da[3] if da[3] is not None else zero)
    if name == "sign":
        return None  # piecewise constant
    raise ValueError(f"no derivative rule for {name!r}")
