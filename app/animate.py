"""``paratrace animate``: frames of a camera orbit or a parameter morph, as a video or files.

``--orbit DEGREES`` turns the camera about the look-at point, around the camera's up
direction; ``--param NAME=FROM:TO`` morphs a parameter of the (first) surface from FROM to
TO (MathMod's morphing); both may be given. Frame k of N (k = 0 … N-1) is at k/(N-1) of the
way, so that the first and last frames show FROM and TO — except an orbit of a whole number
of turns, whose frames are at k/N of the way, so that the video loops without a repeated
frame. The camera is the scene's, or the one that frames its first frame, for every frame.

Each frame rebuilds only what changed: frames with the same parameter values share one
prepared scene (kernels and tree, :func:`core.render.with_camera`), so an orbit builds the
tree once; a morph builds one tree per frame (the kernels take parameters as arguments and
compile once). With ``--cluster`` each frame is one task; a worker keeps its prepared scenes
(:mod:`app.cluster`).

The output, by ``-o``: ``.mp4`` (H.264 by ``imageio-ffmpeg``; even sizes), ``.gif``, or a
folder of numbered frames ``frame_0000.png`` … (``--frame-format exr`` for every channel of
docs/formats.rst). Every file is written to a temporary and renamed when all frames are done
(:func:`app.files.together`).

Examples
--------
>>> from paratrace.core.scene import Camera
>>> cam = Camera((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
>>> [round(c, 12) + 0.0 for c in orbit(cam, 90.0).position]
[0.0, 1.0, 0.0]
>>> fractions(3, whole_turns=False), fractions(4, whole_turns=True)
([0.0, 0.5, 1.0], [0.0, 0.25, 0.5, 0.75])
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

#: Video formats by suffix; anything without a suffix is a folder of frames.
VIDEOS = (".mp4", ".gif")
#: File formats of a folder of frames.
FRAME_FORMATS = ("png", "exr")


def add_parser(sub) -> None:
    """The ``animate`` subcommand of :func:`app.cli.build_parser`."""
    from . import cli

    a = sub.add_parser(
        "animate", help="frames of a camera orbit or a parameter morph: mp4, gif or files",
        description="Render N frames of SCENE while the camera turns about the look-at point "
        "(--orbit) and/or a surface parameter moves from one value to another (--param "
        "NAME=FROM:TO); write them as a video (.mp4, .gif) or a folder of numbered PNG or "
        "EXR frames. A camera orbit builds the tree once.")
    a.add_argument("scene", metavar="SCENE")
    a.add_argument("-o", "--output", required=True, metavar="OUT.mp4|OUT.gif|FOLDER",
                   help="a video (.mp4, .gif) or a folder for frame_0000.png, ...")
    a.add_argument("--orbit", type=cli._number, default=0.0, metavar="DEGREES",
                   help="turn the camera this far about the look-at point (360: one turn)")
    a.add_argument("--param", action="append", default=[], metavar="NAME=FROM:TO",
                   help="morph a parameter of the (first) surface (may repeat)")
    a.add_argument("--frames", type=cli._count_positive, default=48, metavar="N",
                   help="number of frames (default 48)")
    a.add_argument("--fps", type=cli._positive, default=24.0, metavar="F",
                   help="frames per second of a video (default 24)")
    a.add_argument("--size", type=cli._size, metavar="WxH",
                   help="frame size (default: the scene's [render] size)")
    a.add_argument("--samples", type=cli._samples, metavar="N",
                   help="rays per pixel (default: the scene's)")
    a.add_argument("--frame-format", choices=FRAME_FORMATS, default="png",
                   help="file format of a folder of frames (default png)")
    a.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    cli.add_tree_options(a)
    cli.add_trace_options(a)
    cli.add_memory_option(a)
    cli.add_cluster_option(a)
    a.set_defaults(run=cmd_animate)


def orbit(camera, degrees: float):
    """``camera`` turned by ``degrees`` about the axis through its look-at point along its
    up direction (right-handed; the up direction stays)."""
    c = np.asarray(camera.look_at, dtype=np.float64)
    k = np.asarray(camera.up, dtype=np.float64)
    k = k / np.linalg.norm(k)
    p = np.asarray(camera.position, dtype=np.float64) - c
    a = math.radians(degrees)
    # Rodrigues' rotation of p about k
    q = p * math.cos(a) + np.cross(k, p) * math.sin(a) + k * np.dot(k, p) * (1 - math.cos(a))
    return replace(camera, position=tuple((c + q).tolist()))


def fractions(frames: int, whole_turns: bool) -> list[float]:
    """How far along each frame is: k/(N-1), or k/N for a looping orbit."""
    if frames == 1:
        return [0.0]
    return [k / (frames if whole_turns else frames - 1) for k in range(frames)]


def _morphs(args, surface) -> dict[str, tuple[float, float]]:
    """``--param NAME=FROM:TO`` as ``{name: (from, to)}``, checked as ``render --param``."""
    from .cli import UsageError, _param_values

    out = {}
    names = list(surface.params)
    for item in args.param:
        name, sep, span = item.partition("=")
        lo, colon, hi = span.partition(":")
        if not sep or not colon:
            raise UsageError(f"paratrace animate: --param needs NAME=FROM:TO, got '{item}'")
        name = name.strip()
        ends = [_param_values(surface, {name: text.strip()}, "animate")[names.index(name)]
                for text in (lo, hi)]
        out[name] = (float(ends[0]), float(ends[1]))
    return out


def plan(scene, morphs: dict, degrees: float, frames: int) -> list[tuple[dict, float]]:
    """Per frame: the first surface's parameters and the orbit angle (degrees)."""
    first = scene.surfaces[0]
    base = {**dict(zip(first.surface.params, first.surface.param_values.tolist(),
                       strict=True)), **first.params}
    whole = degrees != 0 and math.isclose(degrees / 360.0, round(degrees / 360.0)) \
        and not morphs
    out = []
    for f in fractions(frames, whole):
        params = dict(base)
        for name, (lo, hi) in morphs.items():
            params[name] = lo + f * (hi - lo)
        out.append((params, degrees * f))
    return out


def cmd_animate(args) -> int:
    from ..core.scene import load_scene
    from . import cli
    from .files import together

    tree_opts, trace_opts = cli.tree_options(args), cli.trace_options(args)
    scene = load_scene(args.scene)
    out = Path(args.output)
    suffix = out.suffix.lower()
    if suffix and suffix not in VIDEOS:
        raise cli.UsageError(f"paratrace animate: -o {args.output}: unsupported format "
                             f"'{out.suffix}' (use .mp4, .gif or a folder)")
    morphs = _morphs(args, scene.surfaces[0].surface)
    if not morphs and args.orbit == 0:
        raise cli.UsageError("paratrace animate: nothing moves: give --orbit DEGREES and/or "
                             "--param NAME=FROM:TO")
    width, height = args.size or (scene.render.width, scene.render.height)
    samples = args.samples or scene.render.samples
    if suffix == ".mp4" and (width % 2 or height % 2):
        raise cli.UsageError(f"paratrace animate: -o {args.output}: an mp4 needs an even "
                             f"width and height, got {width}x{height}")
    scene.render = replace(scene.render, width=width, height=height, samples=samples)
    cli._check_memory(args, pixels=width * height * (2 if suffix else 1),
                      rays=width * height * samples, trees=len(scene.surfaces),
                      image_what=f"{width}x{height} pixels x {samples} samples")
    frames = plan(scene, morphs, args.orbit, args.frames)
    created = not suffix and not out.exists()      # a frame folder this run makes
    try:
        with together() as outputs:
            writer = _writer(outputs, args, scene, out, suffix)
            address = cli.cluster_address(args)
            with cli._progress_bar(args, "animate", "frames") as progress:
                if address:
                    _on_cluster(args, address, scene, frames, tree_opts, trace_opts, writer,
                                progress)
                else:
                    _here(args, scene, frames, tree_opts, trace_opts, writer, progress)
            writer.close()
    except BaseException:
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()                            # nothing left behind, not even the folder
        raise
    if not args.quiet:
        print(f"{scene.name}: {len(frames)} frames {width}x{height}x{samples}; wrote "
              f"{args.output}")
    return 0


def _here(args, scene, frames, tree_opts, trace_opts, writer, progress) -> None:
    """Render the frames in this process, reusing the prepared scene while the parameters
    stay."""
    from ..core.render import render, with_camera
    from . import cli

    prep, last, camera = None, None, None
    for k, (params, angle) in enumerate(frames):
        if params != last:
            scene.surfaces[0].params = params
            prep = cli._prepare(args, scene, tree_opts, trace_opts)
            last = params
        camera = camera or prep.camera               # the first frame's camera for all
        writer.add(k, render(with_camera(prep, orbit(camera, angle))))
        progress(k + 1, len(frames))


def _on_cluster(args, address, scene, frames, tree_opts, trace_opts, writer, progress):
    """Render the frames on a Dask cluster, one task each; written in order as they come."""
    from . import cli
    from .cluster import SceneData

    data = SceneData.of(scene)
    first = scene.surfaces[0].surface.params

    def frame_data(params, camera):
        values = list(data.params)
        values[0] = tuple(sorted({k: params[k] for k in first}.items()))
        return replace(data, params=tuple(values), camera=camera)

    with cli.on_cluster(args, address) as cluster:
        camera = scene.camera or cluster.camera(frame_data(frames[0][0], None), tree_opts,
                                                trace_opts)
        todo = [frame_data(params, orbit(camera, angle)) for params, angle in frames]
        cluster.frames(todo, tree_opts, trace_opts, writer.add, progress)


def _writer(outputs, args, scene, out: Path, suffix: str):
    from . import cli

    if suffix:
        cli._stage_outputs(outputs, "animate", [("-o", str(out))], cli._inputs(scene))
        return _Video(out, suffix, args.fps)
    if out.exists() and not out.is_dir():
        raise cli.UsageError(f"paratrace animate: -o {out}: not a folder (give .mp4 or .gif "
                             "for a video)")
    if not out.parent.resolve().is_dir():
        raise cli.UsageError(f"paratrace animate: -o {out}: no such directory "
                             f"'{out.parent.resolve()}'")
    out.mkdir(exist_ok=True)
    names = [("-o", str(out / f"frame_{k:04d}.{args.frame_format}"))
             for k in range(args.frames)]
    cli._stage_outputs(outputs, "animate", names, cli._inputs(scene))
    return _Folder([Path(p) for _, p in names])


class _Ordered:
    """Frames handed over in any order, written in order."""

    def __init__(self):
        self.next = 0
        self.pending = {}

    def add(self, k: int, image) -> None:
        self.pending[k] = image
        while self.next in self.pending:
            self.write(self.next, self.pending.pop(self.next))
            self.next += 1

    def close(self) -> None:
        if self.pending:
            raise RuntimeError(f"frames {sorted(self.pending)} came without their "
                               "predecessors")


class _Folder(_Ordered):
    def __init__(self, paths):
        super().__init__()
        self.paths = paths

    def write(self, k, image) -> None:
        from . import images

        data = {k: v for k, v in image.channels().items() if k not in ("R", "G", "B")}
        images.write_image(self.paths[k], image.rgb, data)   # to its reserved temporary


class _Video(_Ordered):
    """An mp4 streamed to ffmpeg, or a gif written at the end, through a temporary."""

    def __init__(self, path: Path, suffix: str, fps: float):
        super().__init__()
        from .files import atomic_path

        self.suffix, self.fps = suffix, fps
        self._file = atomic_path(path)
        self.tmp = self._file.__enter__()
        self.frames = []
        self.stream = None
        if suffix == ".mp4":
            try:
                import imageio.v2 as iio
                import imageio_ffmpeg  # noqa: F401  (the ffmpeg binary)
            except ImportError:
                raise _missing("an .mp4") from None
            self.stream = iio.get_writer(self.tmp, format="FFMPEG", mode="I", fps=fps,
                                         codec="libx264", pixelformat="yuv420p",
                                         macro_block_size=2, quality=8)

    def write(self, k, image) -> None:
        from . import images

        rgb = images._to_uint8(images.srgb_encode(image.rgb))
        if self.stream is not None:
            self.stream.append_data(rgb)
        else:
            self.frames.append(rgb)

    def close(self) -> None:
        super().close()
        try:
            if self.stream is not None:
                self.stream.close()
            else:
                try:
                    import imageio.v3 as iio
                except ImportError:
                    raise _missing("a .gif") from None
                iio.imwrite(self.tmp, np.stack(self.frames), extension=".gif",
                            duration=1000.0 / self.fps, loop=0)
        except BaseException:
            self._abort()
            raise
        self._file.__exit__(None, None, None)

    def _abort(self) -> None:
        """Stop ffmpeg; the temporary is removed with the others by
        :func:`app.files.together`."""
        if self.stream is not None:
            stream, self.stream = self.stream, None
            try:
                stream.close()
            except Exception:          # the error that brought us here is the one to show
                pass


def _missing(what: str):
    from .cli import UsageError

    return UsageError(f"paratrace animate: {what} needs imageio and imageio-ffmpeg "
                      "(pip install \"paratrace[cluster]\")")
