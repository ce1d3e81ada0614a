"""Where compiled code is kept, and how it is kept from going stale.

numba's on-disk cache (``cache=True``) checks only the source file of the function it
compiled, not the files of the functions that function calls: after an edit of
:mod:`core.rounding`, the cached tree builder would still run the old rounding. So the
machine code of all of ``core/`` lives in a folder named after a hash of every ``core/*.py``
file (:func:`numba_cache_dir`), set before any kernel is compiled (``core/__init__.py``): any
change in ``core/`` starts a fresh cache. The generated surface kernels carry their own
fingerprint (:mod:`core.codegen`).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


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
