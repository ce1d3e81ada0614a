"""The fast tracer judged by the certified reference: whole images, grazing rays, coarse
settings that must fail, and the paper's iteration counts as numbers."""

import json

import numpy as np
import pytest
from paratrace.app.cli import main
from paratrace.core.camera import primary_rays
from paratrace.core.config import TraceOptions, TreeOptions
from paratrace.core.intersect import ITERATIONS, trace
from paratrace.core.reference import HIT, MISS, reference_trace
from paratrace.core.render import prepare, render
from paratrace.core.scene import load_scene, load_surface
from paratrace.core.tree import build_tree
from paratrace.core.verify import verify

SIZE = (64, 48)


@pytest.mark.parametrize("name", ["torus", "cycloid", "raindrop", "mobius", "whitney",
                                  "sphere", "goblet", "tori"])
def test_every_primary_ray_agrees_with_the_reference(name):
    r = verify(prepare(load_scene(name)), *SIZE)
    assert r["hits"] > 0
    assert (r["missed"], r["false_hits"], r["wrong_depth"]) == (0, 0, 0), r["pixels"]
    assert r["depth_error_max_relative"] <= 1e-9
    assert r["normal_error_deg_max"] < 1e-3


def test_coarse_settings_fail_and_verify_finds_it():
    # Figs. 10-11 of the paper: too coarse a subdivision and too few iterations, no retries
    coarse = prepare(load_scene("cycloid"), TreeOptions(tolerance=2.0, max_corner=10.0),
                     TraceOptions(max_iterations=2, retry_depth=0))
    r = verify(coarse, *SIZE)
    assert r["missed"] + r["wrong_depth"] > 0
    assert not r["passed"]


def test_verify_command_exits_1_on_failure_and_0_on_success(capsys):
    assert main(["verify", "torus", "--size", "40x30", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("missed", "false_hits", "depth_error_max", "normal_error_deg_max"):
        assert key in out
    code = main(["verify", "cycloid", "--size", "40x30", "--tolerance", "2",
                 "--max-corner", "10", "--max-iterations", "1", "--retry-depth", "0"])
    assert code == 1
    assert "FAILED" in capsys.readouterr().out


def _compare(surface, o, d):
    """Fast and certified results for rays (o, d): fast t, reference status and t range."""
    tree = build_tree(surface)
    k = surface.kernels()
    hits, _ = trace(tree, k, o, d)
    domain = (surface.u[0], surface.u[1], surface.v[0], surface.v[1])
    ref = reference_trace(k, tree.params, domain, o, d)
    return hits[:, 0], ref


def _assert_agree(fast_t, ref, size):
    for i in range(len(fast_t)):
        if ref.status[i] == HIT:
            assert np.isfinite(fast_t[i]), f"ray {i}: missed a certified hit at {ref.t[i]}"
            assert ref.t_lo[i] - 1e-9 * size <= fast_t[i] <= ref.t_hi[i] + 1e-9 * size, \
                f"ray {i}: t = {fast_t[i]!r}, certified [{ref.t_lo[i]!r}, {ref.t_hi[i]!r}]"
        elif ref.status[i] == MISS:
            assert not np.isfinite(fast_t[i]), f"ray {i}: false hit at {fast_t[i]}"


def test_rays_grazing_the_torus_agree_with_the_reference():
    # the torus (R = 1, r = 0.4) seen from the side: rays in the plane z = h at distance
    # close to R + r and R - r from the axis graze the tube's outer and inner silhouettes
    s = load_surface("torus")
    offsets = np.concatenate([1.4 + np.geomspace(1e-3, 1e-10, 8) * np.array([[-1], [1]]),
                              0.6 + np.geomspace(1e-3, 1e-10, 8) * np.array([[-1], [1]])],
                             axis=None)
    heights = [0.0, 0.05, 0.2]
    o = np.array([[x, -3.0, z] for x in offsets for z in heights])
    d = np.tile([0.0, 1.0, 0.0], (len(o), 1))
    # and rays tangent to the tube's top, z = 0.4
    o = np.vstack([o, [[x, -3.0, 0.4 - e] for x in (0.8, 1.0, 1.2) for e in (1e-6, 1e-9, 0)]])
    d = np.vstack([d, np.tile([0.0, 1.0, 0.0], (9, 1))])
    fast, ref = _compare(s, o, d)
    assert (ref.status == HIT).sum() > 10
    _assert_agree(fast, ref, 2.8)


def test_rays_along_the_cycloid_folds_agree_with_the_reference():
    # folds where sin u = 1: at u = pi/2 + 2 pi k the surface turns back; aim rays nearly
    # tangent to it from the camera's side and along the fold line
    s = load_surface("cycloid")
    rng = np.random.default_rng(11)
    u = np.pi / 2 + 2 * np.pi * rng.integers(0, 3, 40) + rng.normal(0, 1e-3, 40)
    v = rng.uniform(0.5, 15.0, 40)
    p, su, sv = s.evaluate(u, v)
    n = np.cross(su, sv)
    t_dir = su + 1e-3 * rng.normal(size=(40, 3)) + 0.2 * n / np.linalg.norm(n, axis=1)[:, None]
    t_dir /= np.linalg.norm(t_dir, axis=1)[:, None]
    o = p - 3.0 * t_dir
    fast, ref = _compare(s, o, t_dir)
    assert (ref.status == HIT).sum() >= 30
    _assert_agree(fast, ref, 20.0)


def test_a_ray_through_the_whitney_pinch_point_is_stable():
    s = load_surface("whitney")
    o = np.array([[1e-3, -2.0, 0.0], [0.0, -2.0, 1e-8], [0.3, -2.0, 0.0]])
    d = np.tile([0.0, 1.0, 0.0], (3, 1))
    fast, ref = _compare(s, o, d)
    assert not np.any(np.isnan(fast))
    _assert_agree(fast, ref, 2.0)


@pytest.mark.parametrize("name", ["raindrop", "cycloid", "goblet"])
def test_newton_iterations_per_hit_as_in_the_paper(name):
    # Sect. 5 reports 2.36 (rain drop, cycloid) and 2.7 (goblet) iterations per ray, to an
    # unstated accuracy. Ours converge to a relative 1e-12: at the default tolerance about
    # 3.2 steps per hit ray, and with leaves twice as flat (tolerance 0.05) within 2.8
    # (benchmarks/trace.py reports both).
    img = render(prepare(load_scene(name)), 200, 150)
    per_hit = img.stats["newton_iterations_per_hit"]
    assert 1.0 < per_hit < 4.5, per_hit
    fine = prepare(load_scene(name), TreeOptions(tolerance=0.05))
    o, d = primary_rays(fine.camera, 200, 150)
    hits, counts = trace(fine.trees[0], fine.kernels[0], o[None], d.reshape(-1, 3),
                         options=TraceOptions(retry_depth=0))
    hit = np.isfinite(hits[:, 0])
    assert counts[hit, ITERATIONS].mean() <= 2.8
