"""Bad input, fuzzed: malformed and hostile formulas, surface files and scene files.

Every generated input that is invalid must give, through the command line (DESIGN.md,
"Command line"), exactly one printable line on stderr that starts with ``paratrace: ``, says
where (the field, the column, the file) and what, exit status 2, nothing on stdout, no
traceback, no warning, and it must run nothing (no ``eval``/``exec``, no marker file
created by a hostile formula) and write no output file (nor leave a temporary beside one).

The generators (all derandomized, so CI sees the same inputs every run; the counts are printed
by :func:`test_fuzz_ran_at_least_1000_inputs`):

1. mutations of the sample surfaces' formulas (characters and tokens deleted, inserted,
   replaced, swapped; parentheses unbalanced; names misspelled, which must be answered with
   "did you mean" at the right column; bad characters inserted, answered at their column);
2. grammar-built hostile Python (imports, attribute access, lambdas, comprehensions,
   f-strings, walrus, starred and keyword arguments, subscripts, calls of other names,
   statements, huge exponents and numbers, deep nesting, very long formulas), nested in
   ordinary formula context, given as the formula, as a ``--u``/``--v`` bound or a
   ``--param`` value;
3. surface and scene files built from the samples with one thing broken (a key dropped, a
   wrong type, a wrong list length, a bad size, fov 0/180, nan/inf, a typo in a key, a
   colour out of [0, 1], mirror > 1, samples 0, a ``[[surface]]`` file pointing nowhere,
   an empty domain, a parameter outside [min, max], a def using itself or a later one, an
   undefined name), plus files whose validity is predicted by a simple rule (accepted ones
   must render), plus TOML text mutations and binary junk judged by the loader itself.

A generated input that happens to be valid is recognised (by the formula parser or the scene
loader, which compile nothing) and counted, never failed; valid formulas are not run through
``enclose`` because each would compile kernels.

The bugs this fuzzing found are pinned, with their smallest reproductions, by the tests at
the end of this file; long chains of defs are pinned there rather than generated (valid ones
would compile for minutes).
"""

from __future__ import annotations

import builtins
import collections
import contextlib
import copy
import datetime
import importlib
import json
import keyword
import math
import os
import re
import subprocess
import sys
import tempfile
import tomllib
import warnings
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from paratrace.app.cli import main
from paratrace.core.expr import CONSTANTS, FUNCTIONS, FormulaError, Graph
from paratrace.core.scene import SAMPLE_DIR, SceneError, load_scene

#: Multiplies every generator's number of examples (``PARATRACE_FUZZ_SCALE=10`` for a long run).
SCALE = float(os.environ.get("PARATRACE_FUZZ_SCALE", "1"))

_CHECKS = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
           HealthCheck.filter_too_much, HealthCheck.data_too_large]


def fuzz(examples: int, seconds: float = 1.0) -> settings:
    """Derandomized settings; ``seconds`` is the deadline of one input (no hang)."""
    return settings(max_examples=max(1, int(examples * SCALE)), derandomize=True,
                    database=None, deadline=timedelta(seconds=seconds), print_blob=True,
                    suppress_health_check=_CHECKS)


#: Inputs run per generator: ``INPUTS[generator, "invalid" | "valid"]``.
INPUTS: collections.Counter = collections.Counter()
GENERATORS = ("formula mutations", "misspelled names", "bad characters", "hostile formulas",
              "broken surface files", "broken scene files", "predicted files",
              "TOML text mutations", "binary junk")

# -- running the command line ---------------------------------------------------------------

_WARM_FORMULAS = [*(f"{f}(0.5)" for f, n in FUNCTIONS.items() if n == 1), "pow(2, 0.5)",
                  "atan2(1, 2)", "min(1, 2)", "max(1, 2)", "2^3", "2**-1", "-1/3", "9**9**9",
                  "10**400", "pow(10, 400)", "exp(exp(7))", "cosh(1000)", "2**1100",
                  "2**3000000000", "(-8)**(1/3)", "0**-1", "1/0", "1e999"]


@pytest.fixture(scope="module", autouse=True)
def _warm():
    """Load now what the first input would load inside its deadline (and inside the guard
    against code being run): the render, tree and verify modules, the interval functions
    that fold constants."""
    for module in ("paratrace.app.images", "paratrace.core.render", "paratrace.core.tree",
                   "paratrace.core.verify"):
        importlib.import_module(module)
    for text in _WARM_FORMULAS:
        with contextlib.suppress(FormulaError):
            Graph().parse(text)


@contextlib.contextmanager
def nothing_runs():
    """Record every ``eval``/``exec``, every ``compile`` beyond an AST and every shell-out
    while the block runs (they are passed through: a marker file is the second witness)."""
    calls = []
    real = {"eval": builtins.eval, "exec": builtins.exec, "compile": builtins.compile}
    real_system, real_popen = os.system, subprocess.Popen.__init__

    def spy(name):
        def call(*args, **kwargs):
            calls.append((name, repr(args)[:200]))
            return real[name](*args, **kwargs)
        return call

    def compile_(source, filename, mode, flags=0, *args, **kwargs):
        if not flags & 0x400:  # ast.PyCF_ONLY_AST: parsing is fine, code objects are not
            calls.append(("compile", repr(source)[:200]))
        return real["compile"](source, filename, mode, flags, *args, **kwargs)

    def system(cmd):
        calls.append(("os.system", cmd))
        return real_system(cmd)

    def popen(self, *args, **kwargs):
        calls.append(("subprocess.Popen", repr(args)[:200]))
        return real_popen(self, *args, **kwargs)

    builtins.eval, builtins.exec, builtins.compile = spy("eval"), spy("exec"), compile_
    os.system, subprocess.Popen.__init__ = system, popen
    try:
        yield calls
    finally:
        builtins.eval, builtins.exec, builtins.compile = (real["eval"], real["exec"],
                                                          real["compile"])
        os.system, subprocess.Popen.__init__ = real_system, real_popen


def run(capsys, argv: list[str], *, guard: bool = True):
    """``main(argv)`` in-process: status, stdout, stderr, warnings raised, code run."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with nothing_runs() if guard else contextlib.nullcontext([]) as calls:
            rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err, [str(w.message) for w in caught], list(calls)


def assert_one_line_error(result, where: str, what: str | None = None) -> str:
    """Status 2, one printable line on stderr starting ``paratrace: `` + ``where``, nothing
    else; ``what`` (a regex) must occur in the line. Returns the line."""
    rc, out, err, caught, calls = result
    assert rc == 2, (rc, out, err)
    assert out == "", out
    assert "Traceback" not in err, err
    assert err.endswith("\n") and err.count("\n") == 1, f"not one line: {err!r}"
    line = err[:-1]
    assert all(ch.isprintable() or ch == "\t" for ch in line), f"control characters: {err!r}"
    assert line.startswith("paratrace: " + where), (where, err)
    assert len(line) > len("paratrace: " + where) + 2, f"says where but not what: {err!r}"
    if what is not None:
        assert re.search(what, line), (what, err)
    assert not caught, f"warnings reach stderr: {caught}"
    assert not calls, f"code was run: {calls}"
    return line


def enclose_argv(formula: str, slot: str = "formula", params=()) -> list[str]:
    """``enclose`` with ``formula`` in one slot (the others stay valid); after ``--`` so that
    a formula starting with '-' is not taken for an option."""
    lo = {"--u LO": formula}.get(slot, "0")
    hi = {"--v HI": formula}.get(slot, "1")
    args = ["enclose", "--u", lo, "1", "--v", "0", hi]
    for name, value in params:
        args += ["--param", f"{name}={formula if slot == '--param ' + name else value}"]
    return [*args, "--", formula if slot == "formula" else "u"]


# -- the samples ----------------------------------------------------------------------------

SAMPLE_PATHS = sorted(SAMPLE_DIR.glob("*.toml"))
SAMPLES = {p.stem: tomllib.loads(p.read_text()) for p in SAMPLE_PATHS}
#: Surfaces that build and trace in a fraction of a second (for inputs that may be valid).
CHEAP = ("torus", "sphere", "whitney", "mobius")

_WORD = re.compile(r"[A-Za-z_]\w*")


def _expand_defs(text: str, defs: dict[str, str]) -> str:
    """The formula with every helper definition written out (``enclose`` has no defs)."""
    for _ in range(len(defs) + 1):
        text = _WORD.sub(lambda m: f"({defs[m[0]]})" if m[0] in defs else m[0], text)
    return text


def _sample_formulas() -> list[tuple[str, tuple[tuple[str, str], ...]]]:
    out = []
    for data in SAMPLES.values():
        params = tuple((k, str(p["value"] if isinstance(p, dict) else p))
                       for k, p in data.get("params", {}).items())
        for key in "xyz":
            out.append((_expand_defs(str(data[key]), data.get("defs", {})), params))
    return out


FORMULAS = _sample_formulas()
SAFE = ["u", "v", "1", "2.5", "pi", "e", "sin(u)", "u*v", "(u + v)", "atan2(u, v)",
        "max(u, v, 1)", "-u^2", "sqrt(abs(v))", "u/(1 + v^2)"]

#: Python's number syntax (underscores, hex, octal and binary included: harmless).
_NUM = r"0[xXoObB][0-9a-fA-F_]+|(?:\d[\d_]*\.?[\d_]*|\.\d[\d_]*)(?:[eE][+-]?\d[\d_]*)?"
_TOKEN = re.compile(rf"{_NUM}|[A-Za-z_]\w*|\*\*|\s+|.")
_NUMBER = re.compile(_NUM)


def only_whitelisted(text: str, params) -> bool:
    """Independent check of an accepted formula: nothing but the tokens of DESIGN.md."""
    names = {"u", "v", *CONSTANTS, *FUNCTIONS, *params}
    for tok in _TOKEN.findall(text.replace("**", "^")):
        if tok.isspace() or tok in "+-*/^(),":
            continue
        if _NUMBER.fullmatch(tok) or tok in names:
            continue
        return False
    return True


# -- 1. mutations of valid formulas -------------------------------------------------------------

#: Characters inserted by mutations: those of the formulas and a few more.
_ALPHABET = sorted(set("".join(f for f, _ in FORMULAS)) |
                   set("()+-*/^,.0123456789 uvxe_\t\n\r"))
_EXTRA_TOKENS = ["(", ")", "**", "^", ",", "*", "/", "+", "-", "sin", "pi", "e", "u", "v", "0",
                 "1.5", "1e5", "..", "()", "sqrt", "atan2"]


@st.composite
def mutated_formulas(draw):
    """(formula, params, guaranteed invalid): one random edit of a sample's formula."""
    text, params = draw(st.sampled_from(FORMULAS))
    toks = _TOKEN.findall(text)
    kind = draw(st.sampled_from(["delete char", "insert char", "replace char", "delete token",
                                 "duplicate token", "swap tokens", "insert token",
                                 "unbalance"]))
    n = len(text)
    if kind == "delete char":
        i = draw(st.integers(0, n - 1))
        text = text[:i] + text[i + 1:]
    elif kind == "insert char":
        i = draw(st.integers(0, n))
        text = text[:i] + draw(st.sampled_from(_ALPHABET)) + text[i:]
    elif kind == "replace char":
        i = draw(st.integers(0, n - 1))
        text = text[:i] + draw(st.sampled_from(_ALPHABET)) + text[i + 1:]
    elif kind == "unbalance":  # always invalid: the parentheses no longer pair up
        parens = [k for k, ch in enumerate(text) if ch in "()"]
        if parens and draw(st.booleans()):
            i = draw(st.sampled_from(parens))
            text = text[:i] + text[i + 1:]
        else:
            i = draw(st.integers(0, n))
            text = text[:i] + draw(st.sampled_from("()")) + text[i:]
        return text, params, True
    else:
        i = draw(st.integers(0, len(toks) - 1))
        if kind == "delete token":
            del toks[i]
        elif kind == "duplicate token":
            toks.insert(i, toks[i])
        elif kind == "swap tokens" and i + 1 < len(toks):
            toks[i], toks[i + 1] = toks[i + 1], toks[i]
        else:
            toks.insert(i, draw(st.sampled_from(toks + _EXTRA_TOKENS)))
        text = "".join(toks)
    return text, params, False


def _oracle(text: str, params) -> FormulaError | None:
    """The parser's verdict (it compiles nothing): None when the formula is accepted."""
    try:
        Graph([k for k, _ in params]).parse(text, field="formula")
    except FormulaError as err:
        return err
    return None


@fuzz(300)
@given(case=mutated_formulas())
def test_mutated_formula_is_rejected_in_one_line_or_recognised_valid(capsys, tmp_path,
                                                                     monkeypatch, case):
    monkeypatch.chdir(tmp_path)
    text, params, invalid = case
    verdict = _oracle(text, params)
    if verdict is None:
        assert not invalid, f"an invalid formula was accepted: {text!r}"
        assert only_whitelisted(text, [k for k, _ in params]), f"accepted: {text!r}"
        INPUTS["formula mutations", "valid"] += 1  # valid: not compiled, not run
        return
    result = run(capsys, enclose_argv(text, params=params))
    line = assert_one_line_error(result, "field 'formula'")
    assert line == f"paratrace: {verdict}", (line, str(verdict))
    INPUTS["formula mutations", "invalid"] += 1


@st.composite
def misspelled_names(draw):
    """(formula, params, misspelt name, its column, whether a suggestion must follow)."""
    text, params = draw(st.sampled_from(FORMULAS))
    names = {"u", "v", *CONSTANTS, *FUNCTIONS, *(k for k, _ in params)}
    spots = [m for m in _WORD.finditer(text) if m[0] in names and len(m[0]) >= 3]
    if not spots:
        text = draw(st.sampled_from(["sin(u) + cos(v)", "sqrt(u^2 + exp(v))", "atan2(v, u)"]))
        spots = [m for m in _WORD.finditer(text) if len(m[0]) >= 3]
    m = draw(st.sampled_from(spots))
    word, k = m[0], draw(st.integers(0, len(m[0]) - 1))
    letter = draw(st.sampled_from("abcdefghijklmnopqrstuvwxyz"))
    bad = draw(st.sampled_from([
        word[:k] + word[k + 1:], word[:k] + letter + word[k:], word[:k] + letter + word[k + 1:],
        word + letter, word.capitalize(), word.upper()]))
    text = text[:m.start()] + bad + text[m.end():]
    suggest = bad != word and bad not in names and not keyword.iskeyword(bad) and \
        bad not in (k for k, _ in params)
    return text, params, bad, m.start() + 1, suggest


@fuzz(120)
@given(case=misspelled_names())
def test_misspelled_name_gets_did_you_mean_at_its_column(capsys, tmp_path, monkeypatch, case):
    monkeypatch.chdir(tmp_path)
    text, params, bad, column, suggest = case
    if _oracle(text, params) is None:  # e.g. cosh -> cos: another valid formula
        INPUTS["misspelled names", "valid"] += 1
        return
    result = run(capsys, enclose_argv(text, params=params))
    if suggest:
        assert_one_line_error(result, f"field 'formula', column {column}: ",
                              rf"unknown (function|name) '{re.escape(bad)}' "
                              r"\(did you mean '\w+'\?\)")
    else:
        assert_one_line_error(result, "field 'formula'")
    INPUTS["misspelled names", "invalid"] += 1


_CONTROL = [chr(c) for c in (*range(0, 9), 11, 12, *range(14, 32), 127)]
_BAD_CHARS = st.one_of(st.sampled_from(_CONTROL + list("#\\$?!`") + ["\x00", "\udcff", "\u03c0",
                                                                     "\u00a0", "\u200b"]),
                       st.characters(min_codepoint=0x80))


@fuzz(120)
@given(base=st.sampled_from(SAFE + [f for f, _ in FORMULAS[:12]]), data=st.data())
def test_bad_character_is_named_at_its_column(capsys, tmp_path, monkeypatch, base, data):
    """Non-ASCII, control characters, NUL and the few ASCII ones outside the syntax."""
    monkeypatch.chdir(tmp_path)
    chars = data.draw(st.lists(_BAD_CHARS, min_size=1, max_size=3))
    text = base
    for ch in chars:
        i = data.draw(st.integers(0, len(text)))
        text = text[:i] + ch + text[i:]
    first = next(k for k, ch in enumerate(text) if ch not in "\t\n\r" and (
        not ch.isascii() or not ch.isprintable() or ch in "#\\$?!`"))
    params = [("R", "1"), ("r", "0.4"), ("a", "1"), ("b", "0.2"), ("w", "0.4"),
              ("alpha", "1")]
    result = run(capsys, enclose_argv(text, params=params))
    assert_one_line_error(result, f"field 'formula', column {first + 1}: ",
                          r"unexpected character")
    INPUTS["bad characters", "invalid"] += 1


# -- 2. hostile Python ----------------------------------------------------------------------

_ATTRS = ["real", "__class__", "__dict__", "system", "__globals__", "__builtins__", "mro",
          "__subclasses__", "conjugate", "__import__"]


def hostile_atoms(marker: str):
    """Fragments that are invalid in any formula context."""
    m = marker
    safe = st.sampled_from(SAFE)
    ident = st.from_regex(r"[a-z_][a-z0-9_]{0,7}", fullmatch=True).filter(
        lambda s: s not in FUNCTIONS)
    fixed = [
        f"__import__('os').system('touch {m}')", f"open('{m}', 'w').write('x')",
        f"__import__('pathlib').Path('{m}').touch()", f"exec(\"open('{m}', 'w')\")",
        f"eval(\"__import__('os').system('touch {m}')\")", f"compile('1', '{m}', 'eval')",
        "().__class__.__bases__[0].__subclasses__()", "globals()", "locals()", "vars()",
        "breakpoint()", "input()", "print(u)", "getattr(u, 'real')", "type(u)", "help()",
        f"[__import__('os').system('touch {m}') for _ in (1,)]",
        f"f'{{__import__(\"os\").system(\"touch {m}\")}}'", "'abc'", "b'x'", "r'u'", "u'u'",
        "1j", "3 + 4j", "True", "False", "None", "...", "u if v else 1", "u < v", "u == v",
        "u and v", "not u", "~u", "u or v", "u // v", "u % 2", "u & v", "u | v", "u << 2",
        "u >> 2", "u @ v", "{u: v}", "{u}", "(u, v)", "[u]", "()", "[]", "{}",
        "import os", "u; import os", "del u", "global u", "u = 1", "u += 1", "assert u",
        "raise", "pass", "return u", "class A: pass", "def f(): pass", "await u", "yield u",
        "async def f(): pass", "u\\", "# comment", "$u", "u?", "u!", "`u`", "u..v",
        "sqrt(-1)", "log(0)", "1/0", "0**-1", "(-8)**(1/3)", "asin(2)", "atan2(0, 0)",
        "10**400", "2**2**2**2**2", "9**9**9", "exp(exp(7))", "pow(10, 400)", "cosh(1000)",
        "tan(pi/2)", "1e308*10", "1e999", "0x1p5", "1__0", "07", "1e", ".e1", "u**", "**u",
        "sin()", "atan2(u)", "pow(u)", "min(u)", "sin(u, v)", "u(2)", "pi(1)", "e(u)",
        "sin", "sin(u)(v)", "(u)(v)", "sin(*[u])", "max(*[u, v])", "min(**{})",
        "sin(x=u)", "max(u, v, key=abs)", "pow(u, 2, mod=3)", "1or u", "0in(u)",
        "2if u else v", "1and v", "1is u",
    ]
    return st.one_of(
        st.sampled_from(fixed),
        st.builds(lambda s, a: f"({s}).{a}", safe, st.sampled_from(_ATTRS)),
        st.builds(lambda s: f"(lambda: {s})()", safe),
        st.builds(lambda s: f"(lambda x, *y, **z: x)({s})", safe),
        st.builds(lambda s: f"sum({s} for _ in range(9))", safe),
        st.builds(lambda s: f"{{{s} for u in (1, 2)}}", safe),
        st.builds(lambda s: f"f'{{{s}}}'", safe),
        st.builds(lambda s: f"(w := {s})", safe),
        st.builds(lambda s: f"sin(*{s})", safe),
        st.builds(lambda s, k: f"({s})[{k}]", safe, st.sampled_from(["0", "1:2", "::-1", "u"])),
        st.builds(lambda f, s: f"{f}(x={s})", st.sampled_from(sorted(FUNCTIONS)), safe),
        st.builds(lambda n, s: f"{n}({s})", ident, safe),
        st.builds(lambda k, s: f"{s}*1e{k}", st.integers(309, 10**9), safe),
        st.builds(lambda b, k: f"{b}**{k}", st.integers(2, 99), st.integers(1100, 10**12)),
        st.builds(lambda n: "(" * n + "u" + ")" * n, st.integers(210, 400)),
        st.builds(lambda n: "sin(" * n + "u" + ")" * n, st.integers(210, 300)),
        st.builds(lambda n: "-" * n + "u", st.integers(210, 3000)),
        st.builds(lambda n: "+".join(["u"] * n), st.integers(250, 600)),
        st.builds(lambda n: "u" + "**u" * n, st.integers(250, 600)),
        st.builds(lambda n, s: (s + "+") * n, st.integers(10_001, 12_000), safe),
    )


def hostile_formulas(marker: str):
    """A hostile fragment in up to three levels of ordinary formula context."""
    safe = st.sampled_from(SAFE)
    return st.recursive(hostile_atoms(marker), lambda inner: st.one_of(
        st.builds(lambda h: f"sin({h})", inner),
        st.builds(lambda s, h: f"{s} * ({h})", safe, inner),
        st.builds(lambda s, h: f"{s} + {h}", safe, inner),
        st.builds(lambda h, s: f"max({h}, {s})", inner, safe),
        st.builds(lambda h, s: f"{h} - {s}", inner, safe),
        st.builds(lambda h: f"  {h}  ", inner),
        st.builds(lambda h: f"(\n{h}\r\n)", inner)), max_leaves=3)


@fuzz(300)
@given(data=st.data(), slot=st.sampled_from(["formula"] * 5 + ["--u LO", "--v HI", "--param a"]))
def test_hostile_formula_runs_nothing_and_is_rejected(capsys, tmp_path, monkeypatch, data, slot):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "MARKER"
    text = data.draw(hostile_formulas(str(marker)))
    params = [("a", "1")] if slot == "--param a" else []
    argv = enclose_argv(text, slot, params)
    if slot == "--param a":
        argv[-1] = "a*u"
    result = run(capsys, argv)
    assert_one_line_error(result, f"field '{slot}'")
    assert not marker.exists()
    assert list(tmp_path.iterdir()) == []
    INPUTS["hostile formulas", "invalid"] += 1


# -- 3. surface and scene files ---------------------------------------------------------------


def toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key, ensure_ascii=False)


def toml_value(x) -> str:
    """A TOML value (tables inline): enough for the files these tests write."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf") if math.isinf(x) \
            else repr(x)
    if isinstance(x, str):
        return json.dumps(x, ensure_ascii=False)
    if isinstance(x, datetime.date):
        return x.isoformat()
    if isinstance(x, list):
        return "[" + ", ".join(toml_value(v) for v in x) + "]"
    if isinstance(x, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in x.items()) + "}"
    raise TypeError(type(x))


def toml_dumps(data: dict) -> str:
    text = "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in data.items())
    assert "nan" in text or tomllib.loads(text) == data  # the writer itself is right
    return text


def typo(draw, word: str, taken=()) -> str:
    """A one-letter slip of ``word`` (letters only: a usable bare TOML key)."""
    letter = draw(st.sampled_from("abcdefghijklmnopqrstuvwxyz"))
    k = draw(st.integers(0, len(word)))
    out = draw(st.sampled_from([word[:k] + letter + word[k:], word[:k] + word[k + 1:],
                                word[:k] + letter + word[k + 1:], word + "s",
                                word.capitalize() + "_"]))
    return out if out and out != word and out not in taken else word + "_x"


def unknown_key(word: str, hinted: bool = True) -> str:
    """Regex of the message for a slip of ``word``: with "did you mean" where ``word`` is a
    key of the same table long enough for a one-letter slip to stay close to it."""
    return r"unknown key \(did you mean '\w+'\?\)" if hinted and len(word) >= 4 \
        else "unknown key"


def field(name: str, prefix: str = "") -> str:
    """Regex of the error's "where" for field ``name`` or one of its parts (``u[1]``,
    ``camera.up``); the prefix of a placed surface may be missing where the message comes
    from the surface itself."""
    opt = f"(?:{re.escape(prefix)})?" if prefix else ""
    return rf"field '{opt}{re.escape(name)}(?:[.\[][^']*)?'"


BAD_NUMBERS = [math.nan, math.inf, -math.inf, True, "u", "w", "", "sn(1)", "1e999", [1], {},
               datetime.date(1994, 7, 1), "__import__('os')", "sqrt(-1)", "v*0"]
BAD_TYPES = [True, [1, 2], {"a": 1}, datetime.date(1994, 7, 1), []]
FRESH = st.from_regex(r"q[a-z]{0,4}", fullmatch=True)
_SURFACE_KEYS = ("name", "description", "x", "y", "z", "u", "v", "params", "defs", "camera")
_SCENE_KEYS = ("camera", "render", "surface", "light")


def break_camera(draw, cam: dict, prefix: str = "camera"):
    """One change that makes a [camera] table invalid: (table, regex of the field, regex of
    the message or None)."""
    cam = copy.deepcopy(cam)
    kind = draw(st.sampled_from(["fov", "coincide", "parallel up", "missing", "length",
                                 "component", "typo", "not a table", "huge"]))
    if kind == "fov":
        cam["fov"] = draw(st.sampled_from([0, 0.0, 180, 180.0, -1, 181, 1e6, -1e-9,
                                           *BAD_NUMBERS]))
        return cam, field(f"{prefix}.fov"), None
    if kind == "coincide":
        cam["look_at"] = list(cam["position"])
        return cam, field(prefix), "coincide"
    if kind == "huge":  # overflows in the camera's arithmetic, not in the file
        how = draw(st.sampled_from(["opposite", "far", "up"]))
        if how == "opposite":
            cam["position"], cam["look_at"] = [1e308, 0, 0], [-1e308, 0, 0]
        elif how == "far":
            cam["position"], cam["look_at"] = [1e308, 1e308, 1e308], [0, 0, 0]
        else:
            cam["up"] = [1e308, -1e308, 1e308]
        return cam, field(prefix), None
    if kind == "parallel up":
        f = [float(a) - float(p) for a, p in zip(cam["look_at"], cam["position"], strict=True)]
        cam["up"] = draw(st.sampled_from([f, [-x for x in f], [2 * x for x in f], [0, 0, 0]]))
        return cam, field(f"{prefix}.up"), "parallel"
    key = draw(st.sampled_from(["position", "look_at", "up"]))
    if kind == "missing":
        key = draw(st.sampled_from(["position", "look_at"]))
        del cam[key]
    elif kind == "length":
        cam[key] = draw(st.sampled_from([[], [0], [0, 1], [0, 1, 2, 3], 5, "0, 0, 1"]))
    elif kind == "component":
        vec = list(cam.get(key, [0, 0, 1]))
        vec[draw(st.integers(0, 2))] = draw(st.sampled_from(BAD_NUMBERS))
        cam[key] = vec
    elif kind == "typo":
        word = draw(st.sampled_from(["position", "look_at", "up", "fov"]))
        bad = typo(draw, word, ("position", "look_at", "up", "fov"))
        cam[bad] = 1
        return cam, field(f"{prefix}.{bad}"), unknown_key(word)
    else:
        return draw(st.sampled_from([5, "front", [1, 2, 3]])), field(prefix), "must be a table"
    return cam, field(f"{prefix}.{key}"), None


def break_surface(draw, d: dict, hostile, *, inline: bool = False, prefix: str = ""):
    """One change that makes the surface table ``d`` invalid: (table, regex of the field,
    regex of the message or None).

    ``inline``: a surface given inline in a scene, where ``params`` are a placed surface's
    overrides, so only its formulas, domain, name and keys are broken.
    """
    d = copy.deepcopy(d)
    kinds = ["drop", "formula type", "formula hostile", "undefined name", "domain",
             "name type", "typo key"]
    if not inline:
        kinds += ["params", "defs", "camera"]
    kind = draw(st.sampled_from(kinds))
    if kind == "drop":
        key = draw(st.sampled_from("xyzuv"))
        del d[key]
        return d, field(key, prefix), "missing"
    if kind == "formula type":
        key = draw(st.sampled_from("xyz"))
        d[key] = draw(st.sampled_from(BAD_TYPES))
        return d, field(key, prefix), None
    if kind == "formula hostile":
        key = draw(st.sampled_from("xyz"))
        d[key] = draw(hostile)
        return d, field(key, prefix), None
    if kind == "undefined name":
        key = draw(st.sampled_from("xyz"))
        name = draw(FRESH)
        d[key] = draw(st.sampled_from([f"({d[key]}) + {name}*0", f"{name}", f"sin({name})"]))
        if "params" in d and not inline and draw(st.booleans()) and d["params"]:
            del d["params"]  # the formulas' own parameters become undefined
            return d, "field '", "unknown name"
        return d, field(key, prefix), f"unknown name '{name}'"
    if kind == "domain":
        key = draw(st.sampled_from("uv"))
        lo, hi = d[key]
        how = draw(st.sampled_from(["not a list", "length", "empty", "bound"]))
        if how == "not a list":
            d[key] = draw(st.sampled_from([1, "0, 1", {"lo": 0, "hi": 1}, True]))
        elif how == "length":
            d[key] = draw(st.sampled_from([[], [lo], [lo, hi, hi], [lo, lo, hi, hi]]))
        elif how == "empty":
            d[key] = draw(st.sampled_from([[hi, lo], [lo, lo], [hi, hi]]))
            return d, field(key, prefix), "empty interval"
        else:
            j = draw(st.integers(0, 1))
            d[key][j] = draw(st.sampled_from(BAD_NUMBERS))
            return d, field(f"{key}[{j}]", prefix), None
        return d, field(key, prefix), None
    if kind == "name type":
        key = draw(st.sampled_from(["name", "description"]))
        d[key] = draw(st.sampled_from([1, 2.5, [1], True, {"a": "b"}]))
        return d, field(key, prefix), "must be a string"
    if kind == "typo key":
        taken = (*_SURFACE_KEYS, "file", "color", "back_color", "mirror", "translate",
                 "params", "surface", "light", "render")
        word = draw(st.sampled_from(_SURFACE_KEYS + ("color", "mirror")))
        bad = typo(draw, word, taken)
        d[bad] = 1
        return d, field(bad, prefix), unknown_key(word, word in _SURFACE_KEYS)
    if kind == "params":
        return _break_params(draw, d)
    if kind == "defs":
        return _break_defs(draw, d, hostile)
    d["camera"], where, what = break_camera(draw, d.get("camera", {"position": [0, -5, 2],
                                                                 "look_at": [0, 0, 0]}))
    return d, where, what


def _break_params(draw, d: dict):
    params = d.get("params", {})
    how = draw(st.sampled_from(["outside", "value", "missing", "typo", "spec type", "name",
                                "not a table"] if params else ["name", "not a table"]))
    if how == "name":
        name = draw(st.sampled_from(["u", "v", "pi", "e", "1a", "a-b", "a b", "", "a.b", "-"]))
        d.setdefault("params", {})[name] = 1.0
        return d, field(f"params.{name}"), "not a usable parameter name"
    if how == "not a table":
        d["params"] = draw(st.sampled_from([[1], 3, "a = 1", True]))
        return d, field("params"), "must be a table"
    name = draw(st.sampled_from(sorted(params)))
    spec = params[name] if isinstance(params[name], dict) else {"value": params[name]}
    params[name] = spec
    if how == "outside":
        if "max" in spec and draw(st.booleans()):
            spec["value"] = spec["max"] + draw(st.sampled_from([1, 0.5, 1e6])) + abs(spec["max"])
        elif "min" in spec:
            spec["value"] = spec["min"] - draw(st.sampled_from([1, 0.5, 1e6])) - abs(spec["min"])
        else:
            spec["min"], spec["max"] = spec["value"] + 1, spec["value"] + 2
        return d, field(f"params.{name}"), r"outside \[min, max\]"
    if how == "value":
        spec["value"] = draw(st.sampled_from(BAD_NUMBERS))
        return d, field(f"params.{name}.value"), None
    if how == "missing":
        spec.pop("value")
        return d, field(f"params.{name}"), "missing 'value'"
    if how == "typo":
        word = draw(st.sampled_from(["value", "min", "max"]))
        bad = typo(draw, word, ("value", "min", "max"))
        spec[bad] = 1
        return d, field(f"params.{name}.{bad}"), unknown_key(word)
    params[name] = draw(st.sampled_from([[1, 2], True, datetime.date(1994, 7, 1)]))
    return d, field(f"params.{name}"), None


def _break_defs(draw, d: dict, hostile):
    defs = d.setdefault("defs", {})
    taken = {*defs, *d.get("params", {}), *FUNCTIONS, *CONSTANTS, "u", "v"}
    a, b = draw(FRESH.filter(lambda s: s not in taken)), draw(FRESH.filter(
        lambda s: s not in taken))
    how = draw(st.sampled_from(["itself", "cycle", "reserved", "hostile", "type",
                                "not a table"]))
    if how == "itself":
        defs[a] = draw(st.sampled_from([f"{a} + 1", f"sin({a})", a]))
        return d, field(f"defs.{a}"), f"unknown name '{a}'"
    if how == "cycle" and a != b:
        defs[a], defs[b] = f"2*{b}", f"{a} + 1"
        return d, field(f"defs.{a}"), f"unknown name '{b}'"
    if how == "reserved":
        name = draw(st.sampled_from(["sin", "pi", "u", "e", "max", "1x", "a b", "",
                                     *d.get("params", {})]))
        defs[name] = "1"
        return d, field(f"defs.{name}"), "cannot be defined"
    if how == "hostile":
        defs[a] = draw(hostile)
        return d, field(f"defs.{a}"), None
    if how == "type":
        defs[a] = draw(st.sampled_from([[1, 2], True, {"b": 1}]))
        return d, field(f"defs.{a}"), "not allowed"
    d["defs"] = draw(st.sampled_from([[1], 3, "r = 1"]))
    return d, field("defs"), "must be a table"


def out_argv(command: str, path: Path, out: Path, *, valid: bool = False) -> list[str]:
    """The command with every output it can write going to ``out``; for an input expected
    to be valid, a quick render (a shallow tree, no heatmap: matplotlib is slow)."""
    if command == "inspect":
        return ["inspect", str(path), "--json", "--export", str(out / "TREE.npz")]
    argv = ["render", str(path), "-o", str(out / "OUT.png"), "--stats", str(out / "S.json"),
            "--size", "8x6", "--quiet"]
    return [*argv, "--max-depth", "8"] if valid else [*argv, "--heatmap", str(out / "H.png")]


def example_dir(tmp_path: Path) -> tuple[Path, Path]:
    """A fresh folder for one input, and an empty output folder inside it."""
    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    out = folder / "out"
    out.mkdir()
    return folder, out


def assert_nothing_written(folder: Path, out: Path, inputs) -> None:
    assert list(out.iterdir()) == [], f"output written: {list(out.iterdir())}"
    left = sorted(p.name for p in folder.iterdir())
    assert left == sorted(["out", *inputs]), f"temporary files left: {left}"


#: The marker that hostile formulas inside files would create if they were ever run.
FILE_MARKER = Path(tempfile.gettempdir()) / f"paratrace-fuzz-{os.getpid()}-MARKER"
SAFE_HOSTILE = hostile_formulas(str(FILE_MARKER))


@fuzz(250, seconds=2)
@given(data=st.data(), name=st.sampled_from(sorted(SAMPLES)),
       command=st.sampled_from(["inspect", "render"]))
def test_broken_surface_file_is_rejected_and_nothing_written(capsys, tmp_path, data, name,
                                                             command):
    d, where, what = break_surface(data.draw, SAMPLES[name], SAFE_HOSTILE)
    folder, out = example_dir(tmp_path)
    path = folder / f"{name}.toml"
    path.write_text(toml_dumps(d), encoding="utf-8")
    result = run(capsys, out_argv(command, path, out))
    line = assert_one_line_error(result, f"{path}: ")
    assert re.search(where, line), (where, line)
    if what:
        assert re.search(what, line), (what, line)
    assert_nothing_written(folder, out, [path.name])
    assert not FILE_MARKER.exists()
    INPUTS["broken surface files", "invalid"] += 1


TORI = tomllib.loads((SAMPLE_DIR / "scenes" / "tori.toml").read_text())
TORI["surface"][0]["file"] = "torus.toml"
TORUS_TEXT = (SAMPLE_DIR / "torus.toml").read_text()


def break_scene(draw, scene: dict):
    """One change that makes a scene invalid: (scene, text of its torus.toml, the file the
    error must name, regex of the field, regex of the message)."""
    s = copy.deepcopy(scene)
    torus, source = TORUS_TEXT, "scene.toml"
    kind = draw(st.sampled_from(["file", "surface file", "surfaces", "placed", "inline",
                                 "render", "light", "camera", "typo"]))
    where, what = None, None
    k = draw(st.integers(0, len(s["surface"]) - 1))
    placed = f"surface[{k}]"
    if kind == "file":
        s["surface"][0]["file"] = draw(st.sampled_from(
            ["missing.toml", "nowhere/torus.toml", "", ".", "sub", "torus.tom", "Torus.toml",
             "../missing.toml", "/nonexistent/x.toml", "scene.toml", "junk.toml", 3,
             ["torus.toml"], {}, True]))
        if s["surface"][0]["file"] == "junk.toml":
            source, what = "junk.toml", "(?i)utf-8"
        elif s["surface"][0]["file"] == "scene.toml":  # a scene read as a surface
            what = "unknown key"
        else:
            where = field("surface[0].file")
    elif kind == "surface file":  # the referenced surface file itself is broken
        d, where, what = break_surface(draw, tomllib.loads(TORUS_TEXT), SAFE_HOSTILE)
        torus, source = toml_dumps(d), "torus.toml"
    elif kind == "surfaces":
        how = draw(st.sampled_from(["empty", "table", "number", "drop", "items"]))
        if how == "items":
            s["surface"] = draw(st.sampled_from([[1], ["torus.toml"], [[1, 2]]]))
            where = field("surface[0]")
        else:
            if how == "drop":
                del s["surface"]
            else:
                s["surface"] = {"empty": [], "table": {"file": "torus.toml"}, "number": 3}[how]
            where, what = field("surface"), "at least one"
    elif kind == "placed":
        t = s["surface"][k]
        key = draw(st.sampled_from(["color", "back_color", "mirror", "translate", "params",
                                    "typo", "drop file"]))
        if key in ("color", "back_color"):
            c = list(t.get(key, [0.5, 0.5, 0.5]))
            how = draw(st.sampled_from(["range", "length", "type"]))
            if how == "range":
                c[draw(st.integers(0, 2))] = draw(st.sampled_from(
                    [-0.5, -1e-9, 1.0000001, 2, 255, 1e6, "2", "-1", "1 + 1e-9", *BAD_NUMBERS]))
            t[key] = c if how == "range" else draw(st.sampled_from(
                [[0.5, 0.5], [0.1, 0.2, 0.3, 0.4], [], 0.5, "red", {"r": 1}]))
            where = field(f"{placed}.{key}")
        elif key == "mirror":
            t["mirror"] = draw(st.sampled_from([-0.1, 1.01, 1.0000001, 2, 100, "2", "1.5",
                                                *BAD_NUMBERS]))
            where = field(f"{placed}.mirror")
        elif key == "translate":
            t["translate"] = draw(st.sampled_from([[0, 0], [0, 0, 0, 0], 1, "0 0 0",
                                                   [0, 0, math.nan], [0, "u", 0], [True, 0, 0]]))
            where = field(f"{placed}.translate")
        elif key == "params":
            names = ["R", "r"] if k == 0 else []
            how = draw(st.sampled_from(["unknown", "value", "type"] if names else
                                       ["unknown", "type"]))
            if how == "unknown":
                bad = typo(draw, draw(st.sampled_from(["R", "r", "a", "alpha"])), names)
                t["params"] = {bad: 1.0}
                where, what = field(f"{placed}.params.{bad}"), "unknown parameter"
            elif how == "value":
                name = draw(st.sampled_from(names))
                t["params"] = {name: draw(st.sampled_from(BAD_NUMBERS))}
                where = field(f"{placed}.params.{name}")
            else:
                t["params"] = draw(st.sampled_from([[1], 3, "R = 1"]))
                where = field(f"{placed}.params")
        elif key == "typo":
            taken = ("file", "color", "back_color", "mirror", "translate", "params",
                     *_SURFACE_KEYS)
            word = draw(st.sampled_from(["color", "mirror", "translate", "file", "back_color"]))
            bad = typo(draw, word, taken)
            t[bad] = 1
            # an inline surface's keys are checked as a surface's: no hint toward 'color'
            where, what = field(f"{placed}.{bad}"), unknown_key(word, "file" in t)
        else:
            t.pop("file", None)
            for f in "xyzuv":
                t.pop(f, None)
            where, what = field(f"{placed}.x"), "missing"
    elif kind == "inline":
        k = draw(st.integers(1, len(s["surface"]) - 1))
        t = s["surface"][k]
        surface = {key: t[key] for key in t if key not in ("color", "mirror", "translate")}
        broken, where, what = break_surface(draw, surface, SAFE_HOSTILE, inline=True,
                                            prefix=f"surface[{k}].")
        s["surface"][k] = {**broken, **{key: t[key] for key in t if key in
                                        ("color", "mirror", "translate")}}
    elif kind == "render":
        r = s.setdefault("render", {})
        key = draw(st.sampled_from(["width", "height", "samples", "max_bounces", "background",
                                    "typo", "not a table"]))
        if key in ("width", "height"):
            r[key] = draw(st.sampled_from([0, -1, -640, 16385, 10**6, 1.5, 640.0, "640", True,
                                           [640], math.nan]))
        elif key == "samples":
            r[key] = draw(st.sampled_from([0, -1, 257, 1.0, "1", True, math.inf]))
        elif key == "max_bounces":
            r[key] = draw(st.sampled_from([-1, 17, 2.5, "2", False]))
        elif key == "background":
            r[key] = draw(st.sampled_from([[0.2, 0.3], [0.2, 0.3, 1.5], [-0.1, 0, 0],
                                           [0, 0, math.nan], "blue", 0.5]))
        elif key == "typo":
            word = draw(st.sampled_from(["width", "height", "samples", "max_bounces",
                                         "background"]))
            key = typo(draw, word, ("width", "height", "samples", "max_bounces", "background"))
            r[key] = 1
            what = unknown_key(word)
        else:
            s["render"] = draw(st.sampled_from([3, [1], "fast"]))
            key = None
        where = field("render" if key is None else f"render.{key}")
    elif kind == "light":
        lights = s["light"]
        j = draw(st.integers(0, len(lights) - 1))
        light = lights[j]
        key = draw(st.sampled_from(["position", "drop", "intensity", "shadows", "typo",
                                    "item", "not a list"]))
        where = field(f"light[{j}].{key}")
        if key == "position":
            light["position"] = draw(st.sampled_from([[0, 0], [0, 0, 0, 0], 1, [0, "u", 0],
                                                      [math.inf, 0, 0]]))
        elif key == "drop":
            del light["position"]
            where, what = field(f"light[{j}].position"), "missing"
        elif key == "intensity":
            light["intensity"] = draw(st.sampled_from([-1, -1e-9, "bright", *BAD_NUMBERS]))
        elif key == "shadows":
            light["shadows"] = draw(st.sampled_from(["yes", "true", 1, 0, [True], 1.0, {}]))
        elif key == "typo":
            word = draw(st.sampled_from(["position", "intensity", "shadows"]))
            bad = typo(draw, word, ("position", "intensity", "shadows"))
            light[bad] = 1
            where, what = field(f"light[{j}].{bad}"), unknown_key(word)
        elif key == "item":
            lights[j] = draw(st.sampled_from([1, "lamp", [1, 2, 3]]))
            where = field(f"light[{j}]")
        else:
            s["light"] = lights[0]
            where = field("light")
    elif kind == "camera":
        s["camera"], where, what = break_camera(draw, s["camera"])
    else:
        word = draw(st.sampled_from(_SCENE_KEYS))
        bad = typo(draw, word, _SCENE_KEYS)
        s[bad] = 1
        where, what = field(bad), unknown_key(word)
    return s, torus, source, where, what


@fuzz(200, seconds=2)
@given(data=st.data(), command=st.sampled_from(["render", "render", "verify"]))
def test_broken_scene_file_is_rejected_and_nothing_written(capsys, tmp_path, data, command):
    scene, torus, source, where, what = break_scene(data.draw, TORI)
    folder, out = example_dir(tmp_path)
    (folder / "torus.toml").write_text(torus, encoding="utf-8")
    (folder / "junk.toml").write_bytes(b"\xff\xfe\x00\x01junk")
    (folder / "sub").mkdir()
    path = folder / "scene.toml"
    path.write_text(toml_dumps(scene), encoding="utf-8")
    argv = out_argv("render", path, out) if command == "render" else \
        ["verify", str(path), "--size", "4x3", "--json"]
    line = assert_one_line_error(run(capsys, argv), f"{folder / source}: ")
    if where:
        assert re.search(where, line), (where, line)
    if what:
        assert re.search(what, line), (what, line)
    assert_nothing_written(folder, out, ["torus.toml", "junk.toml", "sub", "scene.toml"])
    assert not FILE_MARKER.exists()
    INPUTS["broken scene files", "invalid"] += 1


# -- files whose validity a simple rule predicts ---------------------------------------------

SMALL_SCENE = {
    "camera": {"position": [0, -5, 3], "look_at": [0, 0, 0], "up": [0, 0, 1], "fov": 40},
    "render": {"width": 16, "height": 12, "samples": 1, "max_bounces": 1,
               "background": [0.2, 0.3, 0.6]},
    "surface": [{"file": "torus.toml", "color": [0.9, 0.6, 0.3]},
                {"name": "Floor", "x": "u", "y": "v", "z": "-0.5", "u": [-3, 3], "v": [-3, 3],
                 "color": [0.8, 0.8, 0.8], "mirror": 0.3}],
    "light": [{"position": [4, -5, 8], "intensity": 0.9, "shadows": True}],
}


@st.composite
def predicted_files(draw):
    """(kind, table, valid?): one change whose validity follows from DESIGN.md's ranges."""
    steps = st.sampled_from([x / 4 for x in range(-3, 8)])
    if draw(st.booleans()):
        name = draw(st.sampled_from(CHEAP))
        d = copy.deepcopy(SAMPLES[name])
        how = draw(st.sampled_from(["fov", "domain", "number as text", "drop", "param"]))
        if how == "fov":
            d["camera"]["fov"] = draw(st.sampled_from([0, 180, 1e-3, 179.999, -10, 190, 35,
                                                       90.5]))
            return name, d, 0 < d["camera"]["fov"] < 180
        if how == "domain":
            key = draw(st.sampled_from("uv"))
            d[key] = [draw(st.integers(-3, 8)), draw(st.integers(-3, 8))]
            return name, d, d[key][0] < d[key][1]
        if how == "number as text":
            key = draw(st.sampled_from("uv"))
            d[key] = [str(b) for b in d[key]]
            return name, d, True
        if how == "drop":
            key = draw(st.sampled_from(["name", "description", "camera", "camera.up",
                                        "camera.fov"]))
            (d["camera"] if "." in key else d).pop(key.split(".")[-1])
            return name, d, True
        if "params" not in d:
            d["params"] = {"q": {"value": draw(steps), "min": 0.0, "max": 1.0}}
            return name, d, 0.0 <= d["params"]["q"]["value"] <= 1.0
        p = draw(st.sampled_from(sorted(d["params"])))
        spec = d["params"][p]
        lo, hi = spec["min"], spec["max"]
        spec["value"] = draw(st.sampled_from([lo, hi, lo - 0.25, hi + 0.25, lo / 2 + hi / 2]))
        return name, d, spec["min"] <= spec["value"] <= spec["max"]
    s = copy.deepcopy(SMALL_SCENE)
    how = draw(st.sampled_from(["color", "mirror", "samples", "width", "bounces", "intensity",
                                "shadows", "background"]))
    k = draw(st.integers(0, 1))
    if how == "color":
        c = s["surface"][k]["color"]
        c[draw(st.integers(0, 2))] = draw(steps)
        return "scene", s, all(0 <= x <= 1 for x in c)
    if how == "mirror":
        s["surface"][k]["mirror"] = draw(steps)
        return "scene", s, 0 <= s["surface"][k]["mirror"] <= 1
    if how == "background":
        s["render"]["background"][draw(st.integers(0, 2))] = draw(steps)
        return "scene", s, all(0 <= x <= 1 for x in s["render"]["background"])
    key, lo, values = {"samples": ("samples", 1, range(-1, 4)),
                       "width": ("width", 1, range(-2, 20)),
                       "bounces": ("max_bounces", 0, range(-2, 4))}.get(how, (None, 0, ()))
    if key:
        s["render"][key] = draw(st.sampled_from(list(values)))
        return "scene", s, s["render"][key] >= lo
    if how == "intensity":
        s["light"][0]["intensity"] = draw(steps)
        return "scene", s, s["light"][0]["intensity"] >= 0
    s["light"][0]["shadows"] = draw(st.booleans())
    return "scene", s, True


def assert_rendered(result, out: Path) -> None:
    rc, _, err, _, _ = result
    assert rc == 0, err
    assert all(line.startswith("paratrace: warning: ") for line in err.splitlines()), err
    assert (out / "OUT.png").stat().st_size > 0
    stats = json.loads((out / "S.json").read_text())
    assert (stats["width"], stats["height"]) == (8, 6)
    assert sorted(p.name for p in out.iterdir()) == ["OUT.png", "S.json"]


@fuzz(60, seconds=10)
@given(case=predicted_files())
def test_file_of_predicted_validity_renders_or_is_rejected(capsys, tmp_path, case):
    name, data, valid = case
    folder, out = example_dir(tmp_path)
    (folder / "torus.toml").write_text(TORUS_TEXT, encoding="utf-8")
    path = folder / f"{name}.toml"
    path.write_text(toml_dumps(data), encoding="utf-8")
    result = run(capsys, out_argv("render", path, out, valid=valid), guard=not valid)
    if valid:
        assert_rendered(result, out)
    else:
        assert_one_line_error(result, f"{path}: ")
        assert_nothing_written(folder, out, {"torus.toml", path.name})
    INPUTS["predicted files", "valid" if valid else "invalid"] += 1


# -- TOML text mutations and binary junk, judged by the loader ------------------------------

BASE_TEXTS = {name: re.sub(r"(?m)^description = .*\n", "", (SAMPLE_DIR / f"{name}.toml")
                           .read_text()) for name in CHEAP}
BASE_TEXTS["scene"] = toml_dumps(SMALL_SCENE)
#: Inserted into TOML text (a backslash can make an escape that puts a newline in a key).
_TOML_ALPHABET = list("[]{}=\"',#.:+-_ \t\n\\0123456789aeflnrstuvxyz") + ["\r", "\x00", "é"]


def _surfaces_of(scene) -> list:
    return [(p.surface.x, p.surface.y, p.surface.z, p.surface.u, p.surface.v,
             tuple(p.surface.defs.items()), tuple(p.surface.param_values.tolist()),
             tuple(sorted(p.params.items()))) for p in scene.surfaces]


_BASE_SURFACES: dict[str, list] = {}


def judge_and_run(capsys, tmp_path, name: str, content: bytes, generator: str) -> None:
    """Write ``content``; the loader (which compiles nothing) says whether it is valid.
    Invalid: the command line must say the loader's words in one line, status 2. Valid:
    it renders, when its surfaces are the base's (else it would compile: counted only)."""
    folder, out = example_dir(tmp_path)
    (folder / "torus.toml").write_text(TORUS_TEXT, encoding="utf-8")
    path = folder / f"{name}.toml"
    path.write_bytes(content)
    try:
        scene = load_scene(path)
    except (SceneError, FormulaError) as err:
        verdict = err
    else:
        verdict = None
    if verdict is not None:
        line = assert_one_line_error(run(capsys, out_argv("render", path, out)), f"{path}: ")
        assert line == f"paratrace: {verdict}", (line, str(verdict))
        assert_nothing_written(folder, out, {"torus.toml", path.name})
        INPUTS[generator, "invalid"] += 1
        return
    if name not in _BASE_SURFACES:
        base = folder / "base.toml"
        base.write_text(BASE_TEXTS[name], encoding="utf-8")
        _BASE_SURFACES[name] = _surfaces_of(load_scene(base))
        base.unlink()
    if _surfaces_of(scene) == _BASE_SURFACES[name]:
        assert_rendered(run(capsys, out_argv("render", path, out, valid=True), guard=False),
                        out)
    INPUTS[generator, "valid"] += 1


@st.composite
def mutated_toml(draw):
    name = draw(st.sampled_from(sorted(BASE_TEXTS)))
    text = BASE_TEXTS[name]
    for _ in range(draw(st.integers(1, 2))):
        n = len(text)
        kind = draw(st.sampled_from(["delete", "insert", "replace", "truncate", "duplicate line",
                                     "swap lines", "join lines", "bom", "crlf", "deep",
                                     "huge integer"]))
        i = draw(st.integers(0, max(0, n - 1)))
        ch = draw(st.sampled_from(_TOML_ALPHABET))
        if kind == "delete":
            text = text[:i] + text[i + 1:]
        elif kind == "insert":
            text = text[:i] + ch + text[i:]
        elif kind == "replace":
            text = text[:i] + ch + text[i + 1:]
        elif kind == "truncate":
            text = text[:i]
        elif kind in ("duplicate line", "swap lines", "join lines"):
            lines = text.splitlines(keepends=True) or [""]
            j = draw(st.integers(0, len(lines) - 1))
            if kind == "duplicate line":
                lines.insert(j, lines[j])
            elif kind == "swap lines" and j + 1 < len(lines):
                lines[j], lines[j + 1] = lines[j + 1], lines[j]
            else:
                lines[j] = lines[j].rstrip("\n") + " "
            text = "".join(lines)
        elif kind == "bom":
            text = "\ufeff" + text
        elif kind == "deep":  # tomllib recurses
            n = draw(st.integers(500, 3000))
            value = draw(st.sampled_from(["[" * n + "]" * n, "{a=" * n + "1" + "}" * n]))
            text = f"q = {value}\n" + text
        elif kind == "huge integer":  # beyond Python's 4300-digit int conversion limit
            text = f"q = {'9' * draw(st.integers(4301, 6000))}\n" + text
        else:
            text = text.replace("\n", "\r\n")
    return name, text.encode("utf-8")


@fuzz(120, seconds=10)
@given(case=mutated_toml())
def test_mutated_toml_text_is_rejected_in_one_line_or_renders(capsys, tmp_path, case):
    name, content = case
    judge_and_run(capsys, tmp_path, name, content, "TOML text mutations")


@fuzz(60, seconds=2)
@given(name=st.sampled_from(sorted(BASE_TEXTS)), data=st.data())
def test_binary_junk_is_rejected_in_one_line(capsys, tmp_path, name, data):
    junk = data.draw(st.binary(max_size=256))
    how = data.draw(st.sampled_from(["junk", "prefix", "suffix", "inside"]))
    text = BASE_TEXTS[name].encode()
    i = data.draw(st.integers(0, len(text)))
    content = {"junk": junk, "prefix": junk + text, "suffix": text + junk,
               "inside": text[:i] + junk + text[i:]}[how]
    judge_and_run(capsys, tmp_path, name, content, "binary junk")


# -- the real command line --------------------------------------------------------------------


def test_no_traceback_reaches_a_user_of_the_console_script(tmp_path):
    """A handful of the same inputs through ``paratrace`` in subprocesses."""
    exe = Path(sys.executable).with_name("paratrace")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "paratrace"]
    marker = tmp_path / "MARKER"
    out = tmp_path / "out"
    out.mkdir()
    bad_scene = copy.deepcopy(SMALL_SCENE)
    bad_scene["surface"][1]["mirror"] = 2
    (tmp_path / "torus.toml").write_text(TORUS_TEXT)
    (tmp_path / "scene.toml").write_text(toml_dumps(bad_scene))
    bad_surface = copy.deepcopy(SAMPLES["torus"])
    bad_surface["camera"]["fov"] = 180
    (tmp_path / "fov.toml").write_text(toml_dumps(bad_surface))
    (tmp_path / "junk.toml").write_bytes(bytes(range(256)))
    formulas = [f"__import__('os').system('touch {marker}')", "sn(u) + cos(v)", "\u03c0*u"]
    runs = [enclose_argv(f) for f in formulas] + [
        out_argv("render", tmp_path / "scene.toml", out),
        out_argv("render", tmp_path / "fov.toml", out),
        out_argv("inspect", tmp_path / "junk.toml", out)]
    procs = [subprocess.Popen(cmd + argv, cwd=tmp_path, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for argv in runs]
    errors = []
    for argv, proc in zip(runs, procs, strict=True):
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 2, (argv, stderr)
        assert stdout == ""
        assert "Traceback" not in stderr
        assert stderr.startswith("paratrace: ") and stderr.count("\n") == 1, (argv, stderr)
        errors.append(stderr)
    assert "(did you mean 'sin'?)" in errors[1]
    assert "unexpected character '\u03c0' (write 'pi')" in errors[2]
    assert not marker.exists()
    assert list(out.iterdir()) == []
    INPUTS["console script", "invalid"] += len(runs)


def test_fuzz_ran_at_least_1000_inputs(capsys):
    """Runs last: the number of generated inputs, per generator (see the module doc)."""
    ran = {g for g, _ in INPUTS}
    if not set(GENERATORS) <= ran:
        pytest.skip("run the whole file to count its inputs")
    total = sum(INPUTS.values())
    invalid = sum(n for (_, kind), n in INPUTS.items() if kind == "invalid")
    parts = ", ".join(f"{g} {INPUTS[g, 'invalid']}+{INPUTS[g, 'valid']}" for g in GENERATORS)
    with capsys.disabled():
        print(f"\nfuzz: {total} inputs, {invalid} invalid (invalid+valid per generator: "
              f"{parts}, console script {INPUTS['console script', 'invalid']})")
    if SCALE >= 1:
        assert invalid >= 1000


# -- bugs this fuzzing found, pinned with their smallest reproductions ------------------------
# At 239a1ed every test of this section but the one on domains failed (58d472f and 7944e61
# fix them); the one on domains caught a regression of 58d472f's outward domain bounds while
# that change was in progress.

BASE_SURFACE = 'x = "u"\ny = "v"\nz = "0"\nu = [0, 1]\nv = [0, 1]\n'


@pytest.mark.parametrize("formula", ["u.\nreal", "'a\nb'", "u +\n+\n+ *\nv", "lambda\n: 1",
                                     "u[\n0]", "(u\n:= 3)", "u.\rreal"])
def test_newline_in_formula_gives_one_line(capsys, formula):
    """The error quotes formula text: its newline must not start a second line."""
    assert_one_line_error(run(capsys, enclose_argv(formula)), "field 'formula'")


@pytest.mark.parametrize("extra", ['"a\\nb" = 1\n', '[params]\n"a\\nb" = 1\n',
                                   '[defs]\n"a\\nb" = "1"\n', '"\\u001b[31mred" = 1\n'])
def test_control_characters_in_keys_give_one_printable_line(capsys, tmp_path, extra):
    """Keys, parameter and def names are quoted: no newline, no terminal escape sequence."""
    path = tmp_path / "bad.toml"
    path.write_text(BASE_SURFACE + extra)
    assert_one_line_error(run(capsys, ["inspect", str(path)]), f"{path}: ")


def test_newline_in_surface_file_name_gives_one_line(capsys, tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text('[[surface]]\nfile = "no\\nwhere.toml"\n')
    out = tmp_path / "out"
    out.mkdir()
    assert_one_line_error(run(capsys, out_argv("render", path, out)), f"{path}: ")


@pytest.mark.parametrize("name", ["no\nwhere.toml", "no\nwhere"])
def test_newline_in_scene_argument_gives_one_line(capsys, name):
    assert_one_line_error(run(capsys, ["inspect", name]), "")


@pytest.mark.parametrize("value", ["[" * 3000 + "]" * 3000, "{a=" * 3000 + "1" + "}" * 3000])
def test_deeply_nested_toml_gives_one_line(capsys, tmp_path, value):
    """tomllib recurses: its RecursionError was a traceback with exit status 1."""
    path = tmp_path / "deep.toml"
    path.write_text(BASE_SURFACE + f"q = {value}\n")
    assert_one_line_error(run(capsys, ["inspect", str(path)]), f"{path}: ")


def test_huge_toml_integer_gives_one_line(capsys, tmp_path):
    """tomllib's ValueError beyond 4300 digits was a traceback with exit status 1."""
    path = tmp_path / "big.toml"
    path.write_text(BASE_SURFACE.replace("u = [0, 1]", "u = [0, " + "9" * 5000 + "]"))
    assert_one_line_error(run(capsys, ["inspect", str(path)]), f"{path}: ")


def test_huge_camera_coordinates_give_one_line(capsys, tmp_path):
    """numpy's overflow warnings in the camera check reached stderr before the error."""
    path = tmp_path / "cam.toml"
    path.write_text(BASE_SURFACE + "[camera]\nposition = [1e308, 0, 0]\n"
                    "look_at = [-1e308, 0, 0]\n")
    assert_one_line_error(run(capsys, ["inspect", str(path)]), f"{path}: ")


def test_huge_decimal_exponent_does_not_hang():
    """The parser built the exact Fraction of a literal: 1e99999999 took minutes."""
    exe = Path(sys.executable).with_name("paratrace")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "paratrace"]
    try:
        r = subprocess.run(cmd + enclose_argv("1e99999999"), capture_output=True, text=True,
                           timeout=20)
    except subprocess.TimeoutExpired:
        r = None
    assert r is not None, "hangs"
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr


@pytest.mark.parametrize("bounds", [[1, 1], [0.5, 0.5], ["1/3", "1/3"], ["pi", "pi"],
                                    ["2*pi", "2*pi"], ["pi", math.pi], [2, 1], ["pi", 3]])
def test_domain_with_lo_not_below_hi_is_rejected(capsys, tmp_path, bounds):
    """Equal bounds are an empty domain even where their enclosures, widened outward,
    overlap (the fuzzing draws such domains only now and then)."""
    d = copy.deepcopy(SAMPLES["torus"])
    d["u"] = bounds
    path = tmp_path / "torus.toml"
    path.write_text(toml_dumps(d))
    assert_one_line_error(run(capsys, ["inspect", str(path)]), f"{path}: field 'u': ",
                          "empty interval")


def test_long_chain_of_defs_gives_one_line_or_works(capsys, tmp_path):
    """Nesting through [defs] escaped the parser's depth limit: Graph.depends_on recursed
    (RecursionError, a traceback, status 1)."""
    defs = "".join(f'd{i} = "sin(d{i - 1})"\n' for i in range(1, 500))
    path = tmp_path / "chain.toml"
    path.write_text(BASE_SURFACE.replace('z = "0"', 'z = "u*d499"') + f'[defs]\nd0 = "u"\n{defs}')
    result = run(capsys, ["inspect", str(path), "--max-depth", "2"], guard=False)
    if result[0] != 0:  # a limit on the depth through defs is as good as working
        assert_one_line_error(result, f"{path}: ")


@pytest.mark.parametrize("formula", ["1or u", "0in(u)", "1if u else 2", "u*2and v"])
def test_number_before_a_keyword_gives_one_line(capsys, formula):
    assert_one_line_error(run(capsys, enclose_argv(formula)), "field 'formula', column 1: ")


@pytest.mark.parametrize("argv", [["enclose", "u", "--param", "a\nb"],
                                  ["enclose", "u", "--u", "0", "u\n+v", "--v", "0", "1"],
                                  ["enclose", "u", "--bogus\nx"],
                                  ["inspect", "torus", "--export", "/nonexistent\n/x.npz"]])
def test_newline_in_an_option_gives_one_line(capsys, argv):
    rc, out, err, _, _ = run(capsys, argv)
    assert rc == 2 and out == ""
    assert err.startswith("paratrace") and err.count("\n") == 1, err
