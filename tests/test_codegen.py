"""Generated kernels: values, derivatives, parameters, the domain flag, the disk cache."""

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import mpmath
import numpy as np
import pytest
from paratrace.core.codegen import compile_kernels, generate_source, surface_outputs
from paratrace.core.expr import Graph
from paratrace.core.scene import Surface

from tests import naive

ROOT = Path(__file__).resolve().parents[1]


def _surface(x, y="0", z="0", **kw):
    return Surface.from_formulas(x, y, z, **kw)


def test_point_kernel_matches_mpmath_values_and_derivatives():
    s = _surface("u*exp(v) + sin(u*v)", "atan2(v, u) - sqrt(u^2 + v^2)",
                 "pow(u, 2.5) * log(v) / cosh(u - v)")
    rng = np.random.default_rng(1)
    u, v = rng.uniform(0.2, 2.0, 50), rng.uniform(0.2, 2.0, 50)
    pts, su, sv = s.evaluate(u, v)
    xyz = [s.outputs[0], s.outputs[3], s.outputs[6]]
    for k in range(len(u)):
        for c, node in enumerate(xyz):
            f, fu, fv = naive.derivatives(s.graph, node, u[k], v[k])
            for got, want in ((pts[k, c], f), (su[k, c], fu), (sv[k, c], fv)):
                assert abs(got - float(want)) <= 1e-12 * max(1.0, abs(float(want)))


def test_interval_kernel_encloses_sampled_values_and_derivatives():
    s = _surface("u*exp(v) + sin(u*v)", "atan2(v, u) - sqrt(u^2 + v^2)",
                 "pow(u, 2.5) * log(v) / cosh(u - v)")
    rng = np.random.default_rng(2)
    for _ in range(20):
        u0, v0 = rng.uniform(0.2, 2.0, 2)
        box_u, box_v = (u0, u0 + rng.uniform(0, 0.5)), (v0, v0 + rng.uniform(0, 0.5))
        value, du, dv, flag = s.enclose(box_u, box_v)
        assert not flag
        for _ in range(10):
            u, v = rng.uniform(*box_u), rng.uniform(*box_v)
            for c, node in enumerate((s.outputs[0], s.outputs[3], s.outputs[6])):
                f, fu, fv = naive.derivatives(s.graph, node, u, v)
                for enc, want in ((value[c], f), (du[c], fu), (dv[c], fv)):
                    assert mpmath.mpf(enc[0]) <= want <= mpmath.mpf(enc[1])


def test_structural_zero_derivatives_are_exact_zeros():
    s = _surface("u + cos(u)", "v + cos(v)", "-0.5*(1 - sin(u))*(1 - sin(v))")
    _, su, sv = s.evaluate([0.3], [0.4])
    assert su[0, 1] == 0.0 and sv[0, 0] == 0.0
    value, du, dv, _ = s.enclose((0.0, 1.0), (0.0, 1.0))
    assert du[1].tolist() == [0.0, 0.0] and dv[0].tolist() == [0.0, 0.0]


def test_parameters_are_arguments_not_recompiles():
    s = Surface.from_formulas("(R + r*cos(v))*cos(u)", "(R + r*cos(v))*sin(u)", "r*sin(v)",
                              params={"R": 2.0, "r": 0.5})
    k = s.kernels()
    a = s.evaluate([0.0], [0.0])[0][0, 0]
    b = s.evaluate([0.0], [0.0], params={"R": 3.0})[0][0, 0]
    assert (a, b) == (2.5, 3.5)
    assert s.kernels() is k
    assert len(k.point.signatures) == 1 and len(k.interval.signatures) == 1


def test_same_formulas_share_one_kernel():
    a = _surface("u*v", "sin(u)", "v").kernels()
    b = _surface("v*u", "sin(u)", "v").kernels()
    assert a is b


@pytest.mark.parametrize(("formula", "box", "flag"), [
    ("sqrt(u)", (0.5, 1.0), False),
    ("sqrt(u - 0.5)", (0.0, 1.0), True),
    ("1/u", (-1.0, 1.0), True),
    ("1/u", (0.5, 1.0), False),
    ("log(u)", (0.0, 1.0), True),
    ("asin(2*u)", (0.0, 1.0), True),
    ("u^-2", (-1.0, 1.0), True),
    ("u^2", (-1.0, 1.0), False),
    ("tan(3*u)", (0.0, 1.0), True),
    ("atan2(u - 0.5, -1)", (0.0, 1.0), True),
    ("atan2(u - 0.5, 1)", (0.0, 1.0), False),
])
def test_domain_flag(formula, box, flag):
    assert _surface(formula).enclose(box, (0.0, 1.0))[3] is flag


def test_division_by_zero_is_visible_as_unbounded():
    value, du, _, flag = _surface("1/u").enclose((-1.0, 1.0), (0.0, 1.0))
    assert flag
    assert math.isinf(value[0][0]) or math.isinf(value[0][1])
    assert value[0][0] == -math.inf and value[0][1] == math.inf


def test_sqrt_at_domain_edge_gives_unbounded_derivative():
    value, du, _, _ = _surface("sqrt(u)").enclose((0.0, 1.0), (0.0, 1.0))
    assert value[0].tolist() == [0.0, 1.0]
    assert du[0][1] == math.inf


def test_generated_source_is_deterministic_and_plain():
    def build():
        g = Graph(["a"])
        xyz = [g.parse(t) for t in ("a*cos(u)", "sin(v)^2", "u*v")]
        return generate_source(g, surface_outputs(g, xyz))
    src = build()
    assert src == build()
    assert "eval" not in src and "exec" not in src
    compile(src, "<generated>", "exec")  # a syntax check only: the text is never run here


def test_kernels_compile_directly_from_a_graph():
    g = Graph()
    xyz = [g.parse(f) for f in ("u", "v", "u*v")]
    k = compile_kernels(g, surface_outputs(g, xyz))
    assert k.point(2.0, 3.0, np.zeros(1)) == (2.0, 1.0, 0.0, 3.0, 0.0, 1.0, 6.0, 3.0, 2.0)


_CHILD = textwrap.dedent("""
    import json, sys, time
    t0 = time.perf_counter()
    from paratrace.core.scene import load_surface
    s = load_surface("cycloid")
    k = s.kernels()
    print(json.dumps({"cached": k.cached, "seconds": k.seconds, "key": k.key,
                      "value": s.evaluate([1.0], [2.0])[0].tolist()}))
""")


def test_second_process_loads_kernels_from_disk_cache(tmp_path):
    env = dict(os.environ, PARATRACE_CACHE_DIR=str(tmp_path))
    runs = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", _CHILD], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    first, second = runs
    assert not first["cached"] and second["cached"]
    assert first["key"] == second["key"] and first["value"] == second["value"]
    assert list(tmp_path.glob("kernels/k_*.py"))
