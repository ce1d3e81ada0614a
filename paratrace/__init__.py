"""paratrace: exact ray tracing of general parametric surfaces with interval arithmetic.

After Barth, Lieger and Schindler, "Ray tracing general parametric surfaces using interval
arithmetic", The Visual Computer 10(7), 1994. The package has three parts, kept in the
repository as the top-level folders of the same names:

- :mod:`paratrace.core` -- pure computation (formulas, interval arithmetic, automatic
  differentiation, kernels, the enclosure tree, the tracer, the certified reference);
- :mod:`paratrace.app` -- the command line, the pyvista application, image files and plots;
- :mod:`paratrace.sample_surfaces` -- the sample surface and scene files.

The Python API (:mod:`paratrace.app.api`) is re-exported here and imported on first use:
``import paratrace`` loads neither numba, VTK nor pyvista, and changes no global setting of
numba, VTK, matplotlib or logging.

>>> import paratrace
>>> paratrace.__version__ == paratrace.version()
True
>>> "render" in dir(paratrace) and callable(paratrace.render)
True
"""

from __future__ import annotations

from importlib import import_module as _import_module
from importlib import metadata as _metadata
from typing import TYPE_CHECKING

#: The public API: name -> the module that defines it (imported on first use).
_API = {name: "paratrace.app.api" for name in (
    "Image", "ReferenceOptions", "Scene", "Surface", "TraceOptions", "Tree", "TreeOptions",
    "build_tree", "enclose", "enclosures", "load_scene", "load_surface", "mesh",
    "parallelograms", "preview", "render", "surface", "tree_blocks", "verify")}

__all__ = ["__version__", "version", *sorted(_API)]

if TYPE_CHECKING:
    from .app.api import (  # noqa: F401
        Image,
        ReferenceOptions,
        Scene,
        Surface,
        TraceOptions,
        Tree,
        TreeOptions,
        build_tree,
        enclose,
        enclosures,
        load_scene,
        load_surface,
        mesh,
        parallelograms,
        preview,
        render,
        surface,
        tree_blocks,
        verify,
    )


def version() -> str:
    """The installed distribution's version (``pyproject.toml``'s ``version``)."""
    try:
        return _metadata.version("paratrace")
    except _metadata.PackageNotFoundError:   # a source tree on sys.path, not installed
        return "0+unknown"


__version__: str = version()


def __getattr__(name: str):
    """The API's names, imported on first use (PEP 562)."""
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'paratrace' has no attribute {name!r}")
    value = getattr(_import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
