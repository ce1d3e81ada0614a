"""Bad input gets one clear line on stderr and exit status 2, and nothing is executed."""

import subprocess
import sys
from pathlib import Path

import pytest
from paratrace.app.cli import main

#: (formula, column or None, what the message must say)
BAD_FORMULAS = [
    ("", None, "empty formula"),
    ("   ", None, "empty formula"),
    ("sn(u)", 1, "unknown function 'sn' (did you mean 'sin'?)"),
    ("cso(v)", 1, "unknown function 'cso' (did you mean 'cos'?)"),
    ("squrt(u)", 1, "unknown function 'squrt' (did you mean 'sqrt'?)"),
    ("u + sinh(v) + tanhh(u)", 15, "did you mean 'tanh'?"),
    ("u +", 1, "invalid syntax"),
    ("* u", 1, "invalid syntax"),
    ("(u + v", 1, "unbalanced parentheses"),
    ("u + v)", 6, "unbalanced parentheses"),
    ("exp(u", 4, "unbalanced parentheses"),
    ("u v", 3, "invalid syntax"),
    ("sin u", 5, "invalid syntax"),
    ("2u", 1, "a number directly followed by a name (write 2*u, not 2u)"),
    ("u; v", 2, "invalid syntax"),
    ("u = 3", 3, "invalid syntax"),
    ("u := 3", 3, "invalid syntax"),
    ("__import__('os').system('touch /tmp/paratrace-pwned')", 1, "attribute access"),
    ("os.system('x')", 1, "attribute access not allowed: 'os.system'"),
    ("u.real", 1, "attribute access not allowed"),
    ("lambda: 1", 1, "lambdas not allowed"),
    ("[u for u in range(3)]", 1, "comprehensions not allowed"),
    ("(u for u in (1,))", 1, "comprehensions not allowed"),
    ("'abc'", 1, "strings not allowed"),
    ("b'x'", 1, "strings not allowed"),
    ("f'{u}'", 1, "strings not allowed"),
    ("u if v else 1", 1, "conditional expressions not allowed"),
    ("u < v", 1, "comparisons not allowed"),
    ("u and v", 1, "'and'/'or' not allowed"),
    ("u[0]", 1, "subscripts not allowed"),
    ("{u: v}", 1, "dictionaries not allowed"),
    ("{u}", 1, "sets not allowed"),
    ("(u, v)", 1, "tuples not allowed"),
    ("[u]", 1, "lists not allowed"),
    ("x", 1, "unknown name 'x'"),
    ("sinus(u)", 1, "unknown function 'sinus'"),
    ("U + v", 1, "unknown name 'U' (did you mean 'u'?)"),
    ("sin", 1, "'sin' is a function: call it as sin(...)"),
    ("u(2)", 1, "'u' is not a function"),
    ("pi(1)", 1, "'pi' is not a function"),
    ("sin(u, v)", 1, "sin() takes 1 argument, got 2"),
    ("atan2(u)", 1, "atan2() takes 2 arguments, got 1"),
    ("pow(u)", 1, "pow() takes 2 arguments, got 1"),
    ("min(u)", 1, "min() takes two or more arguments, got 1"),
    ("sqrt()", 1, "sqrt() takes 1 argument, got 0"),
    ("sin(x=u)", 1, "takes no keyword arguments"),
    ("sin(*u)", 1, "starred arguments not allowed"),
    ("u // v", 3, "operator '//' is not allowed"),
    ("u % 2", 3, "operator '%' is not allowed"),
    ("u & v", 3, "operator '&' is not allowed"),
    ("u << 2", 3, "operator '<<' is not allowed"),
    ("u @ v", 3, "operator '@' is not allowed"),
    ("~u", 1, "operator not allowed"),
    ("not u", 1, "operator not allowed"),
    ("1j", 1, "complex numbers not allowed"),
    ("3 + 4j", 5, "complex numbers not allowed: '4j'"),
    ("True", 1, "'True' not allowed"),
    ("None", 1, "'None' not allowed"),
    ("...", 1, "not allowed"),
    ("yield u", 1, "invalid syntax"),
    ("sqrt(-1)", 1, "'sqrt(-1)' is undefined (outside the domain of sqrt)"),
    ("u + asin(2)", 5, "'asin(2)' is undefined"),
    ("log(0)", 1, "'log(0)' is undefined (outside the domain of log)"),
    ("1/0", 1, "'1/0' is undefined (outside the domain of div)"),
    ("exp(1000)", 1, "'exp(1000)' is not a finite number"),
    ("1e999*u", 1, "number too large: '1e999'"),
    ("u\\\nv", 2, "unexpected character '\\\\'"),
    ("u #comment", 3, "unexpected character '#'"),
    ("u\x00", 2, "unexpected character '\\x00'"),
    ("\u03c0*u", 1, "unexpected character 'π' (write 'pi')"),
    ("exec('1')", 1, "unknown function 'exec'"),
    ("eval('u')", 1, "unknown function 'eval'"),
    ("globals()", 1, "unknown function 'globals'"),
    ("open('/etc/passwd').read()", 1, "attribute access not allowed"),
    ("getattr(u, 'x')", 1, "unknown function 'getattr'"),
    ("u ^^ 2", 4, "invalid syntax near '^ 2'"),
    ("u..v", 3, "invalid syntax"),
    ("(" * 300 + "u" + ")" * 300, 201, "too many nested parentheses"),
    ("u" + "+u" * 12000, None, "formula longer than 20000 characters"),
]


def _run(capsys, argv):
    rc = main(argv)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.mark.parametrize(("formula", "column", "message"), BAD_FORMULAS)
def test_bad_formula_gives_one_line_and_status_2(capsys, formula, column, message):
    rc, out, err = _run(capsys, ["enclose", formula, "--u", "0", "1", "--v", "0", "1"])
    assert rc == 2
    assert out == ""
    assert err.count("\n") == 1, err
    where = "field 'formula'" + (f", column {column}" if column else "")
    assert err.startswith(f"paratrace: {where}: "), err
    assert message in err, err


def test_the_table_is_large():
    assert len(BAD_FORMULAS) >= 50


def test_hostile_formula_runs_nothing(capsys, tmp_path):
    marker = tmp_path / "pwned"
    hostile = [f"__import__('os').system('touch {marker}')",
               f"open('{marker}', 'w')",
               f"[__import__('pathlib').Path('{marker}').touch() for _ in (1,)]",
               "().__class__.__bases__[0].__subclasses__()"]
    for formula in hostile:
        rc, _, err = _run(capsys, ["enclose", formula, "--u", "0", "1", "--v", "0", "1"])
        assert rc == 2 and err.count("\n") == 1
    assert not marker.exists()


BAD_OPTIONS = [
    (["enclose", "u", "--u", "0"], "--u needs two values"),
    (["enclose", "u", "--u", "1", "0", "--v", "0", "1"], "needs finite LO <= HI"),
    (["enclose", "u", "--u", "0", "u", "--v", "0", "1"], "bounds must be constants"),
    (["enclose", "u", "--u", "0", "1e999", "--v", "0", "1"], "number too large"),
    (["enclose", "u", "--u", "0", "sn(1)", "--v", "0", "1"], "did you mean 'sin'?"),
    (["enclose", "u", "--bogus"], "unrecognized arguments: --bogus"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    ([], "the following arguments are required: command"),
    (["enclose", "cyclod"], "not a sample surface (did you mean 'cycloid'?)"),
    (["enclose", "a*u", "--param", "a"], "--param needs NAME=VALUE"),
    (["enclose", "cycloid", "--param", "b=2"], "unknown parameter 'b'"),
    (["enclose", "missing.toml"], "no such file: missing.toml"),
]


@pytest.mark.parametrize(("argv", "message"), BAD_OPTIONS)
def test_bad_option_gives_one_line_and_status_2(capsys, argv, message):
    rc, out, err = _run(capsys, argv)
    assert rc == 2, (out, err)
    assert out == ""
    assert err.count("\n") == 1, err
    assert message in err, err


BAD_SURFACES = [
    ('x = "u"\ny = "v"\nz = "0"\nu = [0, 1]\n', "field 'v': missing"),
    ('x = "u"\ny = "v"\nz = "0"\nu = [0, 1]\nv = [1, 0]\n', "field 'v': empty interval"),
    ('x = "u"\ny = "v"\nz = "0"\nu = [0, "u"]\nv = [0, 1]\n', "field 'u[1]': must be a const"),
    ('x = "u"\ny = "v"\nz = "sn(u)"\nu = [0, 1]\nv = [0, 1]\n',
     "field 'z', column 1: unknown function 'sn'"),
    ('x = "u"\ny = "v"\nz = "0"\nu = [0, 1]\nv = [0, 1]\ncolour = 1\n', "unknown key"),
    ('x = "u"\ny = "v"\nz = "0"\nu = [0, 1]\nv = [0, 1]\n[camera]\nposition = [0, 0, 1]\n'
     'look_at = [0, 0, 1]\n', "position and look_at coincide"),
    ('x = "u"\ny = "v"\nz = "0"\nu = [0, 1]\nv = [0, 1]\n[params]\na = { value = 3, max = 2 }\n',
     "outside [min, max]"),
    ('x = "u"\ny = "v"\nz = "r"\nu = [0, 1]\nv = [0, 1]\n[defs]\nr = "q + 1"\n',
     "field 'defs.r', column 1: unknown name 'q'"),
    ('x = "u\ny = 2\n', "TOML syntax error"),
    ('x = "u"\ny = "v"\nz = true\nu = [0, 1]\nv = [0, 1]\n', "field 'z': must be a formula"),
]


@pytest.mark.parametrize(("text", "message"), BAD_SURFACES)
def test_bad_surface_file_gives_one_line_and_status_2(capsys, tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    rc, out, err = _run(capsys, ["enclose", str(path)])
    assert rc == 2
    assert out == ""
    assert err.count("\n") == 1, err
    assert err.startswith(f"paratrace: {path}: "), err
    assert message in err, err


def test_console_script_exit_status_and_single_line():
    """The real command line, in a subprocess: status 2 and one line, no traceback."""
    exe = Path(sys.executable).with_name("paratrace")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "paratrace"]
    r = subprocess.run(cmd + ["enclose", "sin(u) + cos(w)", "--u", "0", "1", "--v", "0", "1"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert r.stdout == ""
    assert r.stderr == "paratrace: field 'formula', column 14: unknown name 'w'\n"
