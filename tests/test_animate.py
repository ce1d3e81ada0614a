"""``paratrace animate``: the expected frames, a playable video, one tree for an orbit."""

import numpy as np
import pytest
from paratrace.app import cli
from paratrace.app.animate import fractions, orbit
from paratrace.app.cli import main
from paratrace.core.scene import Camera

imageio = pytest.importorskip("imageio.v3")


def test_an_mp4_has_the_frames_asked_for_and_plays(tmp_path):
    out = tmp_path / "orbit.mp4"
    assert main(["animate", "sphere", "-o", str(out), "--orbit", "90", "--frames", "4",
                 "--size", "32x24", "--fps", "8", "--quiet"]) == 0
    frames = imageio.imread(out, plugin="pyav") if _has_pyav() else \
        np.stack(list(_ffmpeg_frames(out)))
    assert frames.shape == (4, 24, 32, 3)
    assert frames[0].std() > 0                    # a picture, not a blank
    assert [p.name for p in tmp_path.iterdir()] == ["orbit.mp4"]   # no temporary left


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _ffmpeg_frames(path):
    import imageio.v2 as iio

    with iio.get_reader(path, format="FFMPEG") as reader:
        yield from reader


def test_a_gif_and_a_folder_of_numbered_frames(tmp_path):
    gif = tmp_path / "morph.gif"
    folder = tmp_path / "frames"
    for out in (gif, folder):
        assert main(["animate", "torus", "-o", str(out), "--param", "r=0.2:0.5",
                     "--frames", "3", "--size", "24x18", "--quiet"]) == 0
    assert imageio.imread(gif, index=None).shape[:3] == (3, 18, 24)
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["frame_0000.png", "frame_0001.png", "frame_0002.png"]
    first, last = (imageio.imread(folder / n) for n in (names[0], names[-1]))
    assert not np.array_equal(first, last)        # the ring got fatter


def test_an_orbit_builds_the_tree_once_and_a_morph_once_per_frame(tmp_path, monkeypatch):
    calls = []
    original = cli._prepare
    monkeypatch.setattr(cli, "_prepare", lambda *a: calls.append(1) or original(*a))
    assert main(["animate", "sphere", "-o", str(tmp_path / "a"), "--orbit", "30",
                 "--frames", "3", "--size", "8x6", "--quiet"]) == 0
    assert len(calls) == 1
    calls.clear()
    assert main(["animate", "torus", "-o", str(tmp_path / "b"), "--param", "r=0.2:0.3",
                 "--frames", "3", "--size", "8x6", "--quiet"]) == 0
    assert len(calls) == 3


def test_a_whole_turn_loops_without_repeating_a_frame():
    assert fractions(4, whole_turns=True) == [0.0, 0.25, 0.5, 0.75]
    assert fractions(3, whole_turns=False) == [0.0, 0.5, 1.0]
    cam = Camera((0.0, -3.0, 1.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0))
    np.testing.assert_allclose(orbit(cam, 360.0).position, cam.position, atol=1e-12)
    np.testing.assert_allclose(orbit(cam, 90.0).position, (3.0, 0.0, 1.0), atol=1e-12)


@pytest.mark.parametrize("args, words", [
    (["-o", "x.mp4"], "nothing moves"),
    (["-o", "x.avi", "--orbit", "10"], "unsupported format"),
    (["-o", "x.mp4", "--orbit", "10", "--size", "33x24"], "even width"),
    (["-o", "x.gif", "--param", "R=1"], "NAME=FROM:TO"),
    (["-o", "x.gif", "--param", "q=1:2"], "unknown parameter"),
    (["-o", "x.gif", "--param", "r=0.1:99"], "outside"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, args, words):
    monkeypatch.chdir(tmp_path)
    assert main(["animate", "torus", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_failed_run_leaves_no_frame_folder(tmp_path, monkeypatch, capsys):
    """A frame folder that this run created is gone again when the run fails (here: every
    frame's picture cannot be written); a folder that was there stays, without frames."""
    from paratrace.app import images

    def broken(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(images, "write_image", broken)
    made, kept = tmp_path / "new", tmp_path / "old"
    kept.mkdir()
    for out in (made, kept):
        assert main(["animate", "sphere", "-o", str(out), "--orbit", "30", "--frames", "2",
                     "--size", "8x6", "--quiet"]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old"]
    assert list(kept.iterdir()) == []
