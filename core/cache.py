"""Where compiled code is kept, and how it is kept from going stale, damaged or shared unsafely.

numba's on-disk cache (``cache=True``) checks only the source file of the function it
compiled, not the files of the functions that function calls: after an edit of
:mod:`core.rounding`, the cached tree builder would still run the old rounding. So the
machine code of all of ``core/`` lives in a folder named after a hash of every ``core/*.py``
file (:func:`numba_cache_dir`): any change in ``core/`` starts a fresh cache. The generated
surface kernels carry their own fingerprint (:mod:`core.codegen`).

paratrace never touches ``numba.config``: a user's own ``@njit(cache=True)`` functions cache
where numba puts them. Only functions defined in paratrace's own files (``core/`` and the
generated kernels under :func:`cache_root`) are located here, by :class:`ParatraceLocator`,
which :func:`install_locator` puts first in numba's list of cache locators; it declines every
other file, so numba's own locators handle those exactly as before.

Three things numba's cache does not do are done here, for paratrace's folders only:

- **A damaged entry is discarded** (:class:`GuardedCacheFile`): a truncated or junk index
  (``.nbi``) or data file (``.nbc``) is removed, the function recompiled, and one warning
  line says so — instead of an ``EOFError`` or ``UnpicklingError`` in every later run.
- **One writer at a time**: an entry's index and data are written under an exclusive
  ``fcntl.flock`` of the folder's lock file and read under a shared one, data first, each
  file atomically (temporary name, then ``os.replace``). Several processes compiling into
  one cold cache so never pair an index with another signature's machine code (which ended
  in ``LLVM ERROR: Symbol not found``).
- **An unusable cache folder** (read-only, a regular file, impossible to create) gives one
  warning naming ``PARATRACE_CACHE_DIR`` and a private temporary cache for this process
  (:func:`cache_root`); numba never falls back to writing into the installed package's
  ``core/__pycache__``.

Messages go to the ``paratrace`` logger (:data:`log`): without any logging configuration
Python prints them as one line on stderr; a program that configures logging gets them there.
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import hashlib
import itertools
import logging
import os
import shutil
import sys
import tempfile
from pathlib import Path

from numba.core import caching

#: paratrace's logger: the cache's warnings and the first-run notice.
log = logging.getLogger("paratrace")

#: Name of the lock file in each numba cache folder of paratrace's.
LOCK_NAME = "paratrace.lock"

_CORE_DIR = Path(__file__).resolve().parent
_roots: dict[str, Path] = {}           # configured root -> the root in use
_warned: set[str] = set()              # warnings given once per process


def _warn_once(topic: str, message: str) -> None:
    if topic not in _warned:
        _warned.add(topic)
        log.warning("paratrace: warning: %s", message)


def cache_dir() -> Path:
    """Where generated kernels and numba's machine code are to be kept (as configured).

    ``$PARATRACE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/paratrace`` (``~/.cache``).
    Removing the folder is always safe: everything in it is rebuilt on demand. The folder
    actually used is :func:`cache_root`.
    """
    env = os.environ.get("PARATRACE_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "paratrace"


def _usable(folder: Path) -> None:
    """Create ``folder`` and write a file in it, or raise OSError."""
    folder.mkdir(parents=True, exist_ok=True)
    tempfile.TemporaryFile(dir=folder).close()


def _private_root() -> Path:
    """A fresh private (mode 0700) temporary cache folder, removed when the process ends."""
    root = Path(tempfile.mkdtemp(prefix="paratrace-cache-"))
    atexit.register(shutil.rmtree, root, True)
    return root


def cache_root() -> Path:
    """The cache folder in use: :func:`cache_dir` if it can be created and written to, else a
    private temporary folder for this process (one warning naming ``PARATRACE_CACHE_DIR``).

    Examples
    --------
    >>> cache_root().is_dir()
    True
    """
    configured = cache_dir()
    key = str(configured)
    if key not in _roots:
        try:
            for folder in (configured, configured / "kernels", configured / "numba"):
                _usable(folder)
            _roots[key] = configured
        except OSError as err:
            _roots[key] = _private_root()
            reason = err.strerror or type(err).__name__
            _warn_once(f"root {key}", f"cache folder '{configured}' cannot be used ({reason}); "
                       f"this run uses a temporary cache, so every kernel is compiled again: "
                       f"set PARATRACE_CACHE_DIR to a writable folder")
    return _roots[key]


def source_fingerprint() -> str:
    """Hash of every ``core/*.py`` file and of the Python version (16 hex digits)."""
    h = hashlib.sha256(f"{sys.version_info[:2]}".encode())
    for path in sorted(_CORE_DIR.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def numba_cache_dir() -> Path:
    """numba's cache folder for this version of ``core/``: ``$NUMBA_CACHE_DIR`` if the user
    set one, else ``cache_root()/numba``, then the source fingerprint."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    root = Path(base) if base else cache_root() / "numba"
    return root / source_fingerprint()


_located: set[str] = set()             # numba cache folders of paratrace's (the locator's)


#: The folders that hold ``core/``'s own functions (the cold-compile notice is about them).
_core_folders: set[str] = set()


def _ours(path) -> bool:
    """Whether a numba cache folder is one of paratrace's (one :class:`ParatraceLocator`
    gave to numba)."""
    return str(path) in _located


#: Usual wall time of a cold compile of ``core/`` (the first run of a version), minutes:
#: 73 s of CPU, 2.5 minutes of wall time on a busy two-core machine.
COLD_COMPILE_MINUTES = (1, 3)


def _notice_cold(folder: Path) -> None:
    """Say once per process that ``core/``'s kernels are being compiled (a cold cache)."""
    if "cold" in _warned:
        return
    with contextlib.suppress(OSError):
        if any(folder.glob("*.nbi")):
            _warned.add("cold")
            return
    _warned.add("cold")
    lo, hi = COLD_COMPILE_MINUTES
    log.warning("paratrace: compiling the numba kernels of this version of paratrace, once "
                "(usually %d-%d minutes; later runs load them from %s)", lo, hi, folder.parent)


class ParatraceLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba cache locator for paratrace's own functions only.

    Functions in ``core/*.py`` cache under :func:`numba_cache_dir`, in a sub-folder per
    installed copy of ``core/`` (numba's own naming: folder name + hash of its path, so two
    installs never overwrite each other's entries); generated surface kernels
    (``cache_root()/kernels/*.py``) under ``cache_root()/kernels/numba``. Any other file is
    declined (``from_function`` returns None) and goes to numba's usual locators. A file of
    paratrace's is never declined: where its folder cannot be written, it caches in a private
    temporary folder (:func:`cache_root`), never in numba's fallback ``__pycache__``.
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
        core = path.parent == _CORE_DIR
        if core:
            root = numba_cache_dir() / cls.get_suitable_cache_subpath(py_file)
        elif path.parent == (cache_root() / "kernels").resolve():
            root = path.parent / "numba"
        else:
            return None
        if not path.exists():
            return None
        self = cls(py_func, py_file, root)
        try:
            self.ensure_cache_path()
        except OSError as err:
            # $NUMBA_CACHE_DIR, or a sub-folder, that cannot be written: a private one
            fallback = _roots.setdefault(f"numba {root.parent}", _private_root())
            self._cache_path = str(fallback / root.name)
            _warn_once(f"numba {root.parent}", f"numba cache folder '{root.parent}' cannot "
                       f"be used ({err.strerror or type(err).__name__}); this run uses a "
                       f"temporary cache: set PARATRACE_CACHE_DIR (and NUMBA_CACHE_DIR, if "
                       f"set) to a writable folder")
            self.ensure_cache_path()
        _located.add(self._cache_path)
        if core:
            _core_folders.add(self._cache_path)
        return self


@contextlib.contextmanager
def _flock(folder: str, mode: int):
    """Hold ``fcntl.flock(mode)`` on the folder's lock file (no lock if it cannot be made)."""
    try:
        fd = os.open(os.path.join(folder, LOCK_NAME), os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, mode)
        yield
    finally:
        os.close(fd)                  # releases the lock


class GuardedCacheFile(caching.IndexDataCacheFile):
    """numba's index and data files of one function, guarded in paratrace's folders.

    In a folder of paratrace's (or with ``guarded=True``): entries are read under a shared
    and written under an exclusive ``flock`` (data file first, then the index, each
    atomically), and an entry that cannot be read is discarded with one warning, so that
    numba recompiles it. Anywhere else it is numba's own class, unchanged.
    """

    def __init__(self, cache_path, filename_base, source_stamp, guarded: bool | None = None):
        super().__init__(cache_path, filename_base, source_stamp)
        self._guarded = _ours(cache_path) if guarded is None else guarded

    def load(self, key):
        if not self._guarded:
            return super().load(key)
        with _flock(self._cache_path, fcntl.LOCK_SH):
            try:
                found = super().load(key)
                if found is None and self._cache_path in _core_folders:
                    _notice_cold(Path(self._cache_path))     # about to compile core/
                return found
            except Exception:        # noqa: BLE001 - any unreadable entry is damaged
                pass
        with _flock(self._cache_path, fcntl.LOCK_EX):
            try:                      # another process may have rewritten it meanwhile
                return super().load(key)
            except Exception as err:  # noqa: BLE001
                self._discard(err)
        return None

    def save(self, key, data):
        if not self._guarded:
            return super().save(key, data)
        with _flock(self._cache_path, fcntl.LOCK_EX):
            try:
                overloads = self._load_index()
            except Exception as err:  # noqa: BLE001
                self._discard(err)
                overloads = {}
            data_name = overloads.get(key)
            if data_name is None:
                existing = set(overloads.values())
                data_name = next(name for name in map(self._data_name, itertools.count(1))
                                 if name not in existing)
                overloads[key] = data_name
            # the data first: an index never names a data file that is not complete
            self._save_data(data_name, data)
            self._save_index(overloads)
        return None

    def _discard(self, err: Exception) -> None:
        """Remove this function's index and data files (the caller holds LOCK_EX)."""
        base = self._index_name[:-len(".nbi")]
        for path in [self._index_path, *Path(self._cache_path).glob(f"{base}.*.nbc")]:
            with contextlib.suppress(OSError):
                os.unlink(path)
        _warn_once("damaged", f"discarded a damaged numba cache entry "
                   f"'{self._index_path}' ({type(err).__name__}); it is compiled again")


def install_locator() -> None:
    """Put :class:`ParatraceLocator` first among numba's cache locators, and
    :class:`GuardedCacheFile` in place of numba's ``IndexDataCacheFile`` (once).

    The list and the class are numba's, but both act only for paratrace's own files and
    folders, so nothing that other code compiles is cached differently.
    """
    classes = caching.CacheImpl._locator_classes
    if ParatraceLocator not in classes:
        classes.insert(0, ParatraceLocator)
    caching.IndexDataCacheFile = GuardedCacheFile
