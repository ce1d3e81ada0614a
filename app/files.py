"""Output files, written atomically: to a temporary name beside the target, checked complete,
then renamed.

A crash, a full disk, an interrupt or an error while writing never leaves half a file, and an
existing file is replaced only by a complete new one (docs/formats.rst, "Image files"):

- every writer's temporary is flushed, ``fsync``-ed and its size checked against what was
  written before the rename (:func:`atomic_output`; :func:`atomic_path` leaves the content
  check to the writer, as :mod:`app.images` reads its pictures back);
- the outputs of one command are written :func:`together`: each to its temporary, and only
  when every one of them was written and checked are they renamed, one after the other; a
  failure before that leaves every target as it was;
- a target that exists and is not a regular file (``/dev/null``, a named pipe) is written
  *through* (its content copied into it at the end), never renamed over;
- a symbolic link is followed: the file it points to is replaced, the link stays;
- the temporaries that exist at any moment are known (:func:`remove_temporaries`), so that a
  signal handler can remove them (``app.cli`` does on SIGINT and SIGTERM).
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import math
import os
import shutil
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

#: The temporaries that exist now (removed on any failure, and by :func:`remove_temporaries`).
_LIVE: set[Path] = set()
#: The :class:`Outputs` of the innermost :func:`together` block, if any.
_CURRENT: contextvars.ContextVar[Outputs | None] = contextvars.ContextVar("outputs",
                                                                          default=None)
#: Every target this process has replaced or written through, in order.
installed: list[Path] = []
#: True while :meth:`Outputs.commit` renames: a signal handler should wait for the end
#: (``app.cli`` does), so that the outputs are all renamed or none.
committing = [False]
#: Called with no arguments just before outputs are renamed; one may raise to cancel them
#: all (``app.cli`` raises there a signal that arrived where Python could not raise it).
before_commit: list = []


def remove_temporaries() -> list[Path]:
    """Remove every temporary that still exists (after a signal); returns those removed."""
    removed = []
    for tmp in list(_LIVE):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
            removed.append(tmp)
        _LIVE.discard(tmp)
    return removed


def _mode_for(path: Path) -> int:
    """The permissions the new file gets: the replaced file's, else 0666 less the umask
    (``mkstemp`` would leave 0600)."""
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def _reason(err: OSError) -> str:
    """An OSError's reason without ``[Errno N]`` and the file name."""
    return err.strerror or str(err)


def _cannot(target, err: OSError, option: str | None = None) -> OSError:
    """A one-line OSError of the same kind naming the target (and the option)."""
    shown = f"{option} {target}" if option else f"'{target}'"
    return type(err)(f"cannot write {shown}: {_reason(err)}")


def _is_special(path: Path) -> bool:
    """Whether ``path`` exists and is not a regular file (a device, a pipe, a socket)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (where the file system allows it)."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@dataclass
class _Entry:
    """One output: the target as given, the file really written, its temporary."""

    target: Path
    real: Path
    tmp: Path
    special: bool
    option: str | None = None
    written: bool = False

    @classmethod
    def create(cls, target, option: str | None = None) -> _Entry:
        """Create the temporary now: beside the target (the file a link points to), or in
        the system's temporary folder for a target that is not a regular file."""
        target = Path(target)
        special = _is_special(target)
        real = Path(os.path.realpath(target))
        folder = Path(tempfile.gettempdir()) if special else real.parent
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{real.name}.", suffix=f".tmp{real.suffix}",
                                       dir=folder)
        except OSError as err:
            raise _cannot(target, err, option) from None
        os.close(fd)
        tmp = Path(tmp)
        _LIVE.add(tmp)
        try:
            os.chmod(tmp, _mode_for(real))
        except OSError:
            pass
        return cls(target, real, tmp, special, option)

    def discard(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.tmp)
        _LIVE.discard(self.tmp)

    def install(self) -> None:
        """Rename the temporary to the target (or copy it into a non-regular target)."""
        if self.special:
            with open(self.tmp, "rb") as src, open(self.target, "wb") as dst:
                shutil.copyfileobj(src, dst)
            self.discard()
        else:
            os.replace(self.tmp, self.real)
            _LIVE.discard(self.tmp)
            _fsync_folder(self.real.parent)
        installed.append(self.target)


def _check_complete(f, entry: _Entry) -> None:
    """Flush and fsync ``f``; raise unless the file on disk holds every byte written."""
    f.flush()
    os.fsync(f.fileno())
    written = (f.buffer if hasattr(f, "buffer") else f).tell()
    size = os.fstat(f.fileno()).st_size
    if size != written:
        raise OSError(errno.EIO, f"cannot write '{entry.target}': only {size} of {written} "
                      "bytes reached the disk")


def check_file(path, target, minimum: int = 1) -> None:
    """Fsync a file written by name and check it holds at least ``minimum`` bytes (writers
    that take a file name check the content themselves: see :mod:`app.images`)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
        size = os.fstat(fd).st_size
    finally:
        os.close(fd)
    if size < minimum:
        raise OSError(errno.EIO, f"cannot write '{target}': the file is empty (disk full?)")


class Outputs:
    """The output files of one command, renamed together once all are written and checked.

    Use :func:`together`; :meth:`reserve` the targets before the work starts, so that an
    unwritable folder, or two options naming the same file, fail before anything is done.
    """

    def __init__(self):
        self._entries: list[_Entry] = []

    def reserve(self, path, option: str | None = None) -> _Entry:
        """Create the temporary of ``path`` now (one-line :class:`OSError` if impossible);
        a second output that is the same regular file is refused (:class:`FileExistsError`;
        ``/dev/null`` twice is fine)."""
        special = _is_special(Path(path))
        key = os.path.realpath(path)
        for other in self._entries:
            if special:
                break
            same = other.real == Path(key)
            if not same:
                with contextlib.suppress(OSError):
                    same = os.path.samefile(other.target, path)
            if same:
                a = f"{other.option} {other.target}" if other.option else str(other.target)
                b = f"{option} {path}" if option else str(path)
                raise FileExistsError(f"{b} is the same file as {a}: give each output its "
                                      "own name")
        entry = _Entry.create(path, option)
        self._entries.append(entry)
        return entry

    def entry(self, path) -> _Entry:
        """The entry of ``path`` not yet written, reserved now if there is none."""
        key = Path(os.path.realpath(path))
        for e in self._entries:
            if e.real == key and not e.written:
                return e
        return self.reserve(path)

    def commit(self) -> None:
        """Rename every written temporary to its target; say plainly which were written if
        one fails."""
        done: list[_Entry] = []
        entries = list(self._entries)
        committing[0] = True
        try:
            for e in entries:
                if e.written:
                    e.install()
                    done.append(e)
                else:
                    e.discard()
        except OSError as err:
            self.discard()
            rest = [str(e.target) for e in entries if e.written and e not in done]
            wrote = ", ".join(str(e.target) for e in done) or "none"
            raise type(err)(f"cannot write '{rest[0]}': {_reason(err)} (written: {wrote}; "
                            f"not written: {', '.join(rest)})") from None
        finally:
            committing[0] = False

    def discard(self) -> None:
        """Remove every temporary; no target is touched."""
        for e in self._entries:
            e.discard()


@contextlib.contextmanager
def together():
    """Write several outputs all or none: inside the block, :func:`atomic_output` and
    :func:`atomic_path` write to temporaries; when the block ends without an exception
    they are renamed, otherwise removed.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with together() as outputs:
    ...     _ = outputs.reserve(folder / "a.txt")
    ...     with atomic_output(folder / "a.txt", "w") as f:
    ...         _ = f.write("a")
    ...     (folder / "a.txt").exists()
    False
    >>> (folder / "a.txt").read_text()
    'a'
    """
    outputs = Outputs()
    token = _CURRENT.set(outputs)
    try:
        yield outputs
        for check in before_commit:
            check()
    except BaseException:
        outputs.discard()
        raise
    else:
        outputs.commit()
    finally:
        _CURRENT.reset(token)


@contextlib.contextmanager
def _entry_for(path):
    """The entry to write ``path`` to; alone (outside :func:`together`) it is installed at
    the end of the block. An :class:`OSError` that does not name the target gets its name."""
    outputs = _CURRENT.get()
    entry = outputs.entry(path) if outputs is not None else _Entry.create(path)
    try:
        try:
            yield entry
            if outputs is None:
                for check in before_commit:
                    check()
                entry.install()
        except OSError as err:
            if str(entry.target) in str(err) or "cannot write" in str(err):
                raise
            raise _cannot(entry.target, err) from None
    except BaseException:
        entry.written = False
        if outputs is None:
            entry.discard()
        raise
    entry.written = True


@contextlib.contextmanager
def atomic_output(path, mode: str = "wb"):
    """Open a temporary file for ``path``; on success (flushed, fsync-ed, every byte on disk)
    rename it to ``path`` (at the end of the :func:`together` block, if in one).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
    >>> with atomic_output(target, "w") as f:
    ...     _ = f.write("done")
    >>> target.read_text()
    'done'
    """
    with _entry_for(path) as entry, open(entry.tmp, mode) as f:
        yield f
        _check_complete(f, entry)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path for ``path`` (for writers that want a file name, such as
    OpenImageIO); on success (fsync-ed, not empty) rename it to ``path``. The temporary keeps
    the suffix, so that writers choose the format by it."""
    with _entry_for(path) as entry:
        yield entry.tmp
        check_file(entry.tmp, entry.target)


# JSON: one convention for every file and every --json (docs/formats.rst, "Command line")

def json_ready(obj):
    """``obj`` with JSON's gaps filled by the convention: +-infinity as the strings ``"inf"``
    and ``"-inf"``, an undefined value (NaN) as ``null``; numpy scalars and arrays as numbers
    and lists, paths as strings, other dict keys as ``str(key)``.

    Examples
    --------
    >>> json_ready({"hi": float("inf"), "depth": float("nan"), 1: (2.5,)})
    {'hi': 'inf', 'depth': None, '1': [2.5]}
    """
    import numpy as np

    if isinstance(obj, dict):
        return {(k if isinstance(k, str) else str(k)): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if math.isnan(x):
            return None
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str):
        return obj
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


def json_text(obj, indent: int | None = None) -> str:
    """Strict JSON text of ``obj`` by :func:`json_ready` (``allow_nan=False``: a NaN or an
    infinity that slipped through is an error, never invalid JSON)."""
    import json

    return json.dumps(json_ready(obj), indent=indent, allow_nan=False, ensure_ascii=False)
