"""``paratrace inspect``: the tree as DESIGN.md's contract fixes it (JSON keys, export arrays)."""

import json
import math

import numpy as np
import pytest
from paratrace.app.cli import main


def run_json(capsys, *argv):
    assert main(["inspect", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_has_the_contract_keys(capsys):
    out = run_json(capsys, "raindrop")
    for key in ("parts", "leaves", "depth", "build_seconds", "levels"):
        assert key in out
    assert out["parts"] == sum(lv["nodes"] for lv in out["levels"])
    assert out["leaves"] == out["parts"] // 2 + 1
    assert [lv["level"] for lv in out["levels"]] == list(range(out["depth"] + 1))
    for lv in out["levels"]:
        assert {"level", "nodes", "volume_parallelepiped", "volume_box"} <= set(lv)


def test_parallelepipeds_are_far_tighter_than_boxes_on_small_parts(capsys):
    # the paper's claim (Sect. 2), as a number per level
    out = run_json(capsys, "cycloid")
    deep = out["levels"][-4:]
    for lv in deep:
        assert lv["volume_box"] > 100 * lv["volume_parallelepiped"], lv


def test_reduction_never_widens_a_level(capsys):
    out = run_json(capsys, "goblet")
    for lv in out["levels"]:
        assert lv["volume_parallelepiped"] <= lv["volume_parallelepiped_unreduced"] * (1 + 1e-12)
        assert lv["volume_box_reduced"] <= lv["volume_box"] * (1 + 1e-12)
    off = run_json(capsys, "goblet", "--no-reduce")
    for lv in off["levels"]:
        assert lv["volume_parallelepiped"] == lv["volume_parallelepiped_unreduced"]


def test_tree_options_reach_the_tree(capsys):
    coarse = run_json(capsys, "torus", "--tolerance", "0.5")
    fine = run_json(capsys, "torus", "--tolerance", "0.1")
    assert coarse["leaves"] < fine["leaves"]
    assert fine["options"]["tolerance"] == 0.1
    assert run_json(capsys, "torus", "--max-depth", "2")["depth"] == 2


def test_parameters_change_the_surface(capsys):
    thin = run_json(capsys, "torus", "--param", "r=0.1")
    fat = run_json(capsys, "torus", "--param", "r=0.9")
    assert thin["params"]["r"] == 0.1
    assert fat["levels"][0]["volume_box"] > thin["levels"][0]["volume_box"]


def test_a_limit_warns_on_stderr(capsys):
    assert main(["inspect", "cycloid", "--max-parts", "21"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "warning" in err[0] and "max_parts = 21" in err[0]


def test_export_holds_the_design_arrays(tmp_path, capsys):
    path = tmp_path / "tree.npz"
    out = run_json(capsys, "sphere", "--export", str(path))
    d = np.load(path)
    n = out["parts"]
    shapes = {"level": (n,), "parent": (n,), "children": (n, 2), "domain": (n, 4),
              "origin": (n, 3), "edges": (n, 3, 3)}
    for key, shape in shapes.items():
        assert d[key].shape == shape, key
    assert d["parent"][0] == -1 and np.all(d["children"][d["children"][:, 0] < 0] == -1)
    # a vertex origin + e1 + e2 + e3 lies on the far side of all three slabs
    far = d["origin"] + d["edges"].sum(axis=1)
    proj = np.einsum("nkj,nj->nk", d["directions"], far)
    np.testing.assert_allclose(proj, d["slabs"][:, :, 1], rtol=1e-9, atol=1e-9)
    assert not [p.name for p in tmp_path.iterdir() if p.name != "tree.npz"]  # no temporaries


def test_export_replaces_an_existing_file_whole(tmp_path, capsys):
    path = tmp_path / "tree.npz"
    path.write_bytes(b"old")
    run_json(capsys, "raindrop", "--export", str(path))
    assert np.load(path)["level"].shape[0] > 1


@pytest.mark.parametrize(("argv", "message"), [
    (["--tolerance", "0"], "must be > 0"),
    (["--tolerance", "abc"], "not a number: 'abc'"),
    (["--tolerance", "nan"], "not a finite number"),
    (["--max-depth", "-1"], "must be >= 0"),
    (["--max-depth", "99"], "max_depth must be in 0..60"),
    (["--min-width", "1"], "min_width must be in [0, 1)"),
    (["--enclosure", "sphere"], "invalid choice: 'sphere'"),
    (["--param", "q=1"], "unknown parameter 'q'"),
    (["--param", "r"], "--param needs NAME=VALUE"),
    (["--param", "r=u"], "must be a constant"),
    (["--param", "r=100"], "--param r = 100 is outside [0.05, 1.5]"),
    (["--export", "/nonexistent/dir/t.npz"], "no such directory"),
])
def test_bad_inspect_option_gives_one_line_and_status_2(capsys, argv, message):
    assert main(["inspect", "torus", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines


def test_unknown_surface_suggests_a_sample(capsys):
    assert main(["inspect", "toruss"]) == 2
    err = capsys.readouterr().err
    assert "torus" in err and len(err.strip().splitlines()) == 1


def test_text_output_has_a_row_per_level(capsys):
    assert main(["inspect", "raindrop"]) == 0
    out = capsys.readouterr().out.splitlines()
    depth = int(out[0].split("depth ")[1].split(",")[0])
    rows = [line for line in out if line.strip() and line.split()[0].isdigit()]
    assert len(rows) == depth + 1
    assert all(math.isfinite(float(r.split()[2])) for r in rows)
