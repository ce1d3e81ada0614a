"""Sphinx configuration of paratrace's documentation (``sphinx-build -W docs docs/_build``).

The gallery page is generated at build time (:func:`_gallery`): every sample surface is
ray-traced small by paratrace itself; the PNGs go to ``docs/_generated/`` (not committed).
"""

from __future__ import annotations

import os
from pathlib import Path

import paratrace

project = "paratrace"
author = "the paratrace authors"
copyright = "2026, the paratrace authors"  # noqa: A001
release = version = paratrace.__version__

extensions = ["sphinx.ext.autodoc", "sphinx.ext.mathjax", "numpydoc"]
autodoc_member_order = "bysource"
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path: list[str] = []
templates_path: list[str] = []

HERE = Path(__file__).resolve().parent
GENERATED = HERE / "_generated"
#: Size and tree tolerance of the gallery's pictures (small: the docs build stays quick).
GALLERY_SIZE = (200, 150)
GALLERY_TOLERANCE = 0.25


def _gallery(app) -> None:
    """Render every sample surface and write ``_generated/gallery.rst``."""
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    from paratrace.app.images import write_image
    from paratrace.core.scene import load_surface, sample_names

    GENERATED.mkdir(exist_ok=True)
    lines = ["Gallery", "=======", "",
             "The sample surfaces shipped with paratrace, usable by name wherever a surface "
             "or scene file is expected (``paratrace render klein``), each ray-traced by "
             f"paratrace at {GALLERY_SIZE[0]}×{GALLERY_SIZE[1]} while these pages were built "
             f"(``paratrace.render(name, size={GALLERY_SIZE}, "
             f"tolerance={GALLERY_TOLERANCE})``).", ""]
    for name in sample_names():
        png = GENERATED / f"{name}.png"
        surface = load_surface(name)
        if not png.exists():
            image = paratrace.render(name, size=GALLERY_SIZE, tolerance=GALLERY_TOLERANCE)
            write_image(png, image.rgb)
        title = f"{surface.name} (``{name}``)"
        lines += [title, "-" * len(title), "", f".. image:: {png.name}", f"   :alt: {name}",
                  "", surface.description or "", ""]
    text = "\n".join(lines)
    target = GENERATED / "gallery.rst"
    if not target.exists() or target.read_text() != text:
        target.write_text(text)


def setup(app):
    app.connect("builder-inited", _gallery)
