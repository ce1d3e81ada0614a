"""The formula language: parsing, sharing, folding, literals, errors (core/expr.py)."""

from fractions import Fraction

import mpmath
import pytest
from paratrace.core.expr import CONSTANTS, FormulaError, Graph


def test_constants_pi_and_e_are_enclosed_not_rounded():
    mpmath.mp.prec = 200
    for name, exact in (("pi", mpmath.pi), ("e", mpmath.e)):
        value, lo, hi = CONSTANTS[name]
        assert mpmath.mpf(lo) < exact < mpmath.mpf(hi), name
        assert value in (lo, hi)


@pytest.mark.parametrize("text", ["0.1", "13.1", "1e-300", "2.5e7", "0.3333333333333333"])
def test_decimal_literal_is_enclosed(text):
    g = Graph()
    n = g.nodes[g.parse(text)]
    q = Fraction(text)
    assert Fraction(n.lo) <= q <= Fraction(n.hi)
    assert n.value == float(text)
    if Fraction(float(text)) != q:
        assert n.lo < n.hi  # not a single double


@pytest.mark.parametrize("text", ["2", "0.5", "-0.25", "1e3", "0x10"])
def test_exact_literal_is_a_point(text):
    g = Graph()
    n = g.nodes[g.parse(text)]
    assert n.lo == n.hi == n.value


def test_common_subexpressions_are_shared_across_formulas():
    g = Graph()
    x = g.parse("cos(u)*sin(v)*(1-cos(v))/2")
    y = g.parse("sin(u)*sin(v)*(1-cos(v))/2")
    shared = g.parse("sin(v)*(1-cos(v))/2")
    assert shared in g.nodes[x].args and shared in g.nodes[y].args


def test_commutative_operations_are_one_node():
    g = Graph()
    assert g.parse("u*v + sin(u)") == g.parse("sin(u) + v*u")


def test_constant_folding():
    g = Graph()
    i = g.parse("2*pi + 1")
    n = g.nodes[i]
    assert n.op == "const"
    mpmath.mp.prec = 100
    assert mpmath.mpf(n.lo) <= 2 * mpmath.pi + 1 <= mpmath.mpf(n.hi)
    assert len(g.nodes) < 10


def test_caret_is_power_with_power_precedence():
    g = Graph()
    assert g.parse("u*v^2") == g.parse("u*v**2") == g.parse("u*pow(v, 2)")
    n = g.nodes[g.parse("v^2")]
    assert n.op == "pown" and n.attr == 2


def test_integer_exponents_are_pown_real_exponents_pow():
    g = Graph()
    assert g.nodes[g.parse("u**-3")].op == "pown"
    assert g.nodes[g.parse("u**0.5")].op == "pow"
    assert g.nodes[g.parse("u**(4/2)")].op == "pown"


def test_parameters_and_defs():
    g = Graph(params=["a", "R"])
    g.define("r", "R + a*cos(v)")
    x = g.parse("r*cos(u)")
    assert "r" in g.defs
    assert g.nodes[g.defs["r"]].op == "add"
    assert x != g.defs["r"]


def test_def_cannot_shadow_reserved_names():
    g = Graph(params=["a"])
    for name in ("u", "sin", "pi", "a"):
        with pytest.raises(FormulaError):
            g.define(name, "1")


def test_error_is_one_line_with_field_and_column():
    with pytest.raises(FormulaError) as err:
        Graph().parse("u + sn(v)", field="y")
    text = str(err.value)
    assert "\n" not in text
    assert text == "field 'y', column 5: unknown function 'sn' (did you mean 'sin'?)"
    assert err.value.column == 5


def test_column_counts_the_users_text_with_caret():
    with pytest.raises(FormulaError) as err:
        Graph().parse("u^2 + w")
    assert err.value.column == 7


def test_numbers_from_toml_are_accepted():
    g = Graph()
    assert g.nodes[g.parse(3)].value == 3.0
    assert g.nodes[g.parse(0.1)].value == 0.1
    with pytest.raises(FormulaError):
        g.parse(True)
    with pytest.raises(FormulaError):
        g.parse(float("inf"))


def test_to_text_round_trip():
    g = Graph(params=["a"])
    i = g.parse("a*sin(u) + v^3")
    j = g.parse(g.to_text(i))
    assert i == j
