"""`paratrace tradeoff`: settings are timed and judged, the Pareto front is right, files."""

import csv

from paratrace.app.cli import main
from paratrace.core.scene import load_scene
from paratrace.core.tradeoff import Row, pareto, run_sweep, settings


def _row(seconds, error):
    return Row("paratrace", "k", 0, 0.0, seconds, 0.0, 0, 0, 0, 1, 0.0, 0.0, 0.0, 1, error)


def test_pareto_front_keeps_only_undominated_settings():
    rows = [_row(1.0, 0.1), _row(2.0, 0.01), _row(3.0, 0.1), _row(0.5, 0.5), _row(2.0, 0.02)]
    assert pareto(rows) == [True, True, False, True, False]


def test_settings_vary_one_knob_at_a_time():
    got = list(settings({"tolerance": [0.2], "max_iterations": [2]}))
    assert [(k, v) for k, v, _, _ in got] == [("default", ""), ("tolerance", 0.2),
                                             ("max_iterations", 2)]
    assert got[1][2].tolerance == 0.2 and got[1][3].max_iterations == 10
    assert got[2][3].max_iterations == 2 and got[2][2].tolerance == 0.1


def test_a_loose_newton_tolerance_shows_as_error_and_the_defaults_as_exact():
    rows, ref = run_sweep(load_scene("torus"), 24, 18,
                          {"newton_tolerance": [1e-3], "tolerance": [0.3]},
                          time_size=(24, 18))
    by = {(r.knob, r.value): r for r in rows}
    assert by[("default", "")].error == 0.0
    assert by[("tolerance", 0.3)].error == 0.0
    loose = by[("newton_tolerance", 1e-3)]
    assert loose.error > 0 and loose.wrong_depth > 0
    assert all(r.build_seconds > 0 and r.trace_seconds > 0 for r in rows)
    assert by[("tolerance", 0.3)].leaves < by[("default", "")].leaves


def test_tradeoff_command_writes_table_csv_and_plot(tmp_path, capsys, monkeypatch):
    import paratrace.core.tradeoff as tradeoff
    monkeypatch.setattr(tradeoff, "SWEEP", {"max_iterations": [2]})
    plot, table = tmp_path / "t.png", tmp_path / "t.csv"
    assert main(["tradeoff", "raindrop", "--size", "20x15", "--time-size", "20x15",
                 "-o", str(plot), "--csv", str(table), "--meshes", "8"]) == 0
    out = capsys.readouterr().out
    assert "defaults" in out and "max_iterations=2" in out
    rows = list(csv.DictReader(table.open()))
    assert {r["knob"] for r in rows} >= {"default", "max_iterations"}
    assert plot.stat().st_size > 1000
