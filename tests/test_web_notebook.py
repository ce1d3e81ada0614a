"""The example notebook examples/web_in_jupyter.ipynb runs headless (nbclient, a fresh
ipykernel) and produces its output cells: the application's <iframe>, the page served from
the kernel, and the model driven from the notebook."""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parent.parent / "examples" / "web_in_jupyter.ipynb"


def _text(cell) -> str:
    return "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream")


def test_example_notebook_shows_the_application(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    code = [c for c in nb.cells if c.cell_type == "code"]
    shown = [o for o in code[0].outputs if o.output_type == "execute_result"]
    assert shown and '<iframe src="http://127.0.0.1:' in shown[0]["data"]["text/html"]
    assert _text(code[1]).split() == ["200", "True"]
    lines = _text(code[2]).splitlines()
    assert re.search(r"\d+ (parallelepipeds|enclosures \(\d+ boxes\)), level 6",
                     lines[0]), lines[0]
    assert lines[1].startswith("preview 40x30")           # progressive: the low pass first
    assert lines[2].startswith("ray traced 120x90") and lines[2].endswith("| no error")
