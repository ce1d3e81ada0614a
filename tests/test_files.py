"""Atomic output files keep sensible permissions (``mkstemp`` alone would give 0600)."""

import os
import stat

import pytest
from paratrace.app.files import atomic_output, atomic_path


def test_new_file_gets_the_umask_mode(tmp_path):
    old = os.umask(0o022)
    try:
        with atomic_output(tmp_path / "a.txt", "w") as f:
            f.write("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644


def test_replaced_file_keeps_its_mode(tmp_path):
    target = tmp_path / "b.png"
    target.write_bytes(b"old")
    target.chmod(0o640)
    with atomic_path(target) as tmp:
        tmp.write_bytes(b"new")
    assert target.read_bytes() == b"new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_a_failed_write_leaves_nothing(tmp_path):
    target = tmp_path / "c.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_output(target, "w") as f:
        f.write("half")
        raise RuntimeError("crash")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["c.txt"]


def test_a_short_write_is_detected_and_the_old_file_kept(tmp_path, monkeypatch):
    """A writer whose bytes did not all reach the disk (size on disk below what was written)
    fails, and the previous file stays."""
    import paratrace.app.files as files

    target = tmp_path / "d.json"
    target.write_text("old")
    real_fstat = files.os.fstat

    def short(fd):
        st = real_fstat(fd)
        return os.stat_result((*st[:6], st.st_size // 2, *st[7:]))

    monkeypatch.setattr(files.os, "fstat", short)
    with pytest.raises(OSError, match=r"cannot write '.*d.json': only \d+ of 1000 bytes"), \
            atomic_output(target) as f:
        f.write(b"x" * 1000)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["d.json"]


def test_a_symbolic_link_is_followed_not_replaced(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    with atomic_output(link, "w") as f:
        f.write("new")
    assert link.is_symlink() and real.read_text() == "new"


def test_temporaries_are_known_and_removed_on_request(tmp_path):
    """What a signal handler calls: every temporary of an unfinished write goes."""
    from paratrace.app.files import remove_temporaries, together

    with together() as outputs:
        outputs.reserve(tmp_path / "e.png", "-o")
        assert len(list(tmp_path.iterdir())) == 1          # the temporary, reserved
        removed = remove_temporaries()
        assert len(removed) == 1 and not list(tmp_path.iterdir())
    assert not list(tmp_path.iterdir())                    # nothing written, nothing renamed
