"""Where compiled code is kept, and how it is kept from going stale.

numba's on-disk cache (``cache=True``) checks only the source file of the function it
compiled, not the files of the functions that function calls: after an edit of
:mod:`core.rounding`, the cached tree builder would still run the old rounding. So the
machine code of all of ``core/`` lives in a folder named after a hash of every ``core/*.py``
file (:func:`numba_cache_dir`): any change in ``core/`` starts a fresh cache. The generated
surface kernels carry their own fingerprint (:mod:`core.codegen`).

paratrace never touches ``numba.config``: a user's own ``@njit(cache=True)`` functions cache
where numba puts them. Only functions defined in paratrace's own files (``core/`` and the
generated kernels under :func:`cache_dir`) are located here, by :class:`ParatraceLocator`,
which :func:`install_locator` puts first in numba's list of cache locators; it declines every
other file, so numba's own locators handle those exactly as before.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

from numba.core import caching


def cache_dir() -> Path:
    """Where generated kernels and numba's machine code are kept.

    ``$PARATRACE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/paratrace`` (``~/.cache``).
    Removing the folder is always safe: everything in it is rebuilt on demand.
    """
    env = os.environ.get("PARATRACE_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "paratrace"


def source_fingerprint() -> str:
    """Hash of every ``core/*.py`` file and of the Python version (16 hex digits)."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256(f"{sys.version_info[:2]}".encode())
    for path in sorted(here.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def numba_cache_dir() -> Path:
    """numba's cache folder for this version of ``core/``: ``$NUMBA_CACHE_DIR`` if the user
    set one, else ``cache_dir()/numba``, then the source fingerprint."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    root = Path(base) if base else cache_dir() / "numba"
    return root / source_fingerprint()


_CORE_DIR = Path(__file__).resolve().parent


class ParatraceLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba cache locator for paratrace's own functions only.

    Functions in ``core/*.py`` cache under :func:`numba_cache_dir`, in a sub-folder per
    installed copy of ``core/`` (numba's own naming: folder name + hash of its path, so two
    installs never overwrite each other's entries); generated surface kernels
    (``cache_dir()/kernels/*.py``) under ``cache_dir()/kernels/numba``. Any other file is
    declined (``from_function`` returns None) and goes to numba's usual locators.
    """

    def __init__(self, py_func, py_file: str, root: Path):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(root)

    def get_cache_path(self) -> str:
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file: str):
        path = Path(py_file).resolve()
        if path.parent == _CORE_DIR:
            root = numba_cache_dir() / cls.get_suitable_cache_subpath(py_file)
        elif path.parent == (cache_dir() / "kernels").resolve():
            root = path.parent / "numba"
        else:
            return None
        if not path.exists():
            return None
        self = cls(py_func, py_file, root)
        try:
            self.ensure_cache_path()
        except OSError:
            return None
        return self


def install_locator() -> None:
    """Put :class:`ParatraceLocator` first among numba's cache locators (once).

    The list is numba's, but the locator answers only for paratrace's files, so nothing that
    other code compiles is cached differently.
    """
    classes = caching.CacheImpl._locator_classes
    if ParatraceLocator not in classes:
        classes.insert(0, ParatraceLocator)
