"""paratrace: exact ray tracing of general parametric surfaces with interval arithmetic.

After Barth, Lieger and Schindler, "Ray tracing general parametric surfaces using interval
arithmetic", The Visual Computer 10(7), 1994. The package has three parts, kept in the
repository as the top-level folders of the same names:

- :mod:`paratrace.core` -- pure computation (formulas, interval arithmetic, automatic
  differentiation, kernels, the enclosure tree, the tracer, the certified reference);
- :mod:`paratrace.app` -- the command line, the pyvista application, image files and plots;
- :mod:`paratrace.sample_surfaces` -- the sample surface and scene files.

Importing paratrace changes no global setting of numba, VTK, matplotlib or logging.

>>> import paratrace
>>> paratrace.__version__ == paratrace.version()
True
"""

from importlib import metadata as _metadata

__all__ = ["__version__", "version"]


def version() -> str:
    """The installed distribution's version (``pyproject.toml``'s ``version``)."""
    try:
        return _metadata.version("paratrace")
    except _metadata.PackageNotFoundError:   # a source tree on sys.path, not installed
        return "0+unknown"


__version__: str = version()
