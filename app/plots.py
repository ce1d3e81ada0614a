"""The trade-off plot: error against time, one point per setting, the Pareto front marked."""

from __future__ import annotations

import math

from .files import atomic_path


def write_tradeoff_plot(path, rows, front, title: str) -> None:
    """A PNG of ``rows`` (core.tradeoff.Row) with ``front`` (bools) marked, written
    atomically. Errors of 0 are drawn on the bottom line, labelled exact."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 5.2), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    errors = [r.error for r in rows if r.error > 0]
    floor = min(errors) / 10 if errors else 1e-16
    floor = min(floor, 1e-13)
    styles = {"paratrace": ("o", "tab:blue", "paratrace (exact method)"),
              "embree": ("s", "tab:red", "Embree on an N×N tessellation"),
              "povray": ("^", "tab:green", "POV-Ray parametric (accuracy, 1 thread)")}
    for method, (marker, colour, label) in styles.items():
        sel = [r for r in rows if r.method == method]
        if not sel:
            continue
        xs = [max(r.seconds, 1e-4) for r in sel]
        ys = [max(r.error, floor) for r in sel]
        ax.scatter(xs, ys, marker=marker, color=colour, label=label, zorder=3)
        on_front = [f for r, f in zip(rows, front, strict=True) if r.method == method]
        for r, x, y, f in zip(sel, xs, ys, on_front, strict=True):
            if y == floor and not (f or r.knob == "default"):
                continue                 # the exact settings crowd the floor: see the table
            text = "defaults" if r.knob == "default" else f"{r.knob}={r.value}"
            ax.annotate(text, (x, y), textcoords="offset points", xytext=(4, 3), fontsize=7,
                        color="0.25", rotation=0 if y > floor else 30)
    pts = sorted((max(r.seconds, 1e-4), max(r.error, floor)) for r, f in
                 zip(rows, front, strict=True) if f)
    if pts:
        ax.plot([p[0] for p in pts], [p[1] for p in pts], color="0.3", lw=1.2, ls="--",
                label="Pareto front", zorder=2)
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=120, facecolors="none",
                   edgecolors="0.2", zorder=4)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.axhline(floor, color="0.8", lw=0.8)
    ax.text(ax.get_xlim()[0], floor, " exact (0 wrong rays, depth error below this line)",
            fontsize=7, va="bottom", color="0.4")
    ax.set_xlabel("seconds to a picture once compiled (tree build + trace)")
    ax.set_ylabel("mean depth error / scene size (a wrong hit or miss = 1)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="major", color="0.92")
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")


def table(rows, front) -> str:
    """The rows as an aligned text table."""
    head = (f"{'method':9s} {'setting':24s} {'leaves':>7s} {'build s':>8s} {'trace s':>8s} "
            f"{'missed':>6s} {'false':>5s} {'wrong':>5s} {'depth err':>9s} {'normal °':>8s} "
            f"{'it/hit':>6s} {'error':>9s} pareto")
    lines = [head]
    for r, f in zip(rows, front, strict=True):
        setting = "defaults" if r.knob == "default" else f"{r.knob}={r.value}"
        lines.append(
            f"{r.method:9s} {setting:24s} {r.leaves:7d} {r.build_seconds:8.3f} "
            f"{r.trace_seconds:8.3f} {r.missed:6d} {r.false_hits:5d} {r.wrong_depth:5d} "
            f"{r.depth_error_max:9.2g} {_deg(r.normal_error_deg_max):>8s} "
            f"{r.newton_iterations_per_hit:6.2f} {r.error:9.2g} {'*' if f else ''}")
    return "\n".join(lines)


def _deg(x: float) -> str:
    return f"{x:.2g}" if math.isfinite(x) else "-"
