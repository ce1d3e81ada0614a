"""Image and data files: 8-bit sRGB PNG pictures, float32 EXR data, heatmaps, JSON statistics.

``core/`` computes buffers; this module owns the files (docs/formats.rst, "Image files" and
"Statistics"). Every file is written through :mod:`app.files`: to a temporary name beside the
target, then renamed, so a failed write leaves neither a partial file nor a temporary, and an
existing file is only ever replaced by a complete one.

Errors: a target in a missing directory, a target that is a directory, an unwritable folder and
a failing writer all raise :class:`OSError` (or a subclass) whose message names the target in
one line; bad arrays and unknown suffixes raise :class:`ValueError`.

OpenImageIO traps handled here (see ECOSYSTEM.md, section (d)):

- data channels are written as ``float`` (never ``uint``: OIIO's uint conversion is normalised,
  a count of 10 would be stored as 2**32 - 1);
- OpenEXR stores channels sorted by name and OIIO reads them back ``R G B A`` first, so the order
  given to :func:`write_exr` is kept in the ``paratrace:channels`` attribute and restored by
  :func:`read_exr`;
- OIIO treats in-memory RGBA as associated alpha and un-premultiplies it when writing a PNG
  (and premultiplies again when reading); :func:`write_png` sets ``oiio:UnassociatedAlpha`` so
  the colour bytes are written as given.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from .files import atomic_output, atomic_path, json_text

#: Colour of pixels without a hit in heatmaps: a neutral grey, far from every viridis colour.
NO_HIT_GREY = (0.5, 0.5, 0.5)
#: Perceptual colour map of heatmaps.
HEATMAP_CMAP = "viridis"
#: Name of the EXR attribute that keeps the channel order given to :func:`write_exr`.
CHANNEL_ORDER_ATTRIBUTE = "paratrace:channels"
#: Name of the EXR attribute that counts, per channel, the values stored as ±FLOAT32_MAX.
FLOAT32_CLIPPED_ATTRIBUTE = "paratrace:float32_clipped"

_SOFTWARE = "paratrace"
_FLOAT32_EXACT_INT = 2**24  # integers up to this magnitude are exact in float32
#: The largest finite float32: an EXR stores finite values beyond it as ± this (see
#: :func:`write_exr`), never as ±inf, which in ``Z`` means a miss.
FLOAT32_MAX = float(np.finfo(np.float32).max)


class Float32RangeWarning(UserWarning):
    """Finite values beyond float32's range were stored as ±:data:`FLOAT32_MAX`."""


_PNG_END = bytes.fromhex("0000000049454e44ae426082")  # the IEND chunk that ends every PNG


# Target checks and errors

def _check_target(path) -> Path:
    """Raise a one-line :class:`OSError` unless ``path`` can be created or replaced."""
    path = Path(path)
    folder = path.parent
    if not folder.exists():
        raise FileNotFoundError(f"cannot write '{path}': no such directory '{folder}'")
    if not folder.is_dir():
        raise NotADirectoryError(f"cannot write '{path}': '{folder}' is not a directory")
    if path.is_dir():
        raise IsADirectoryError(f"cannot write '{path}': is a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write '{path}': directory '{folder}' is not writable")
    return path


def _oiio_write(path: Path, spec, pixels: np.ndarray) -> None:
    """Write ``pixels`` with ``spec`` atomically to ``path`` (format from the suffix), and read
    the file back before it replaces anything: a full disk cuts a PNG short without an error
    from the writer."""
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise OSError(f"cannot write '{path}': {oiio.geterror() or 'no writer'}")
        try:
            if not out.open(str(tmp), spec):
                raise OSError(f"cannot write '{path}': {out.geterror()}")
            if not out.write_image(pixels):
                raise OSError(f"cannot write '{path}': {out.geterror()}")
        finally:
            closed = out.close()
        if not closed:
            raise OSError(f"cannot write '{path}': {out.geterror()}")
        _check_read_back(tmp, path, spec, pixels)


def _png_is_whole(path: Path) -> bool:
    """Whether a PNG file ends with its IEND chunk (a cut-off file does not)."""
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() < len(_PNG_END) + 8:
            return False
        f.seek(-len(_PNG_END), os.SEEK_END)
        return f.read() == _PNG_END


def _check_read_back(tmp: Path, path: Path, spec, pixels: np.ndarray) -> None:
    """Raise a one-line :class:`OSError` unless the file ``tmp`` holds exactly ``pixels``
    (channel by channel, by name; NaN equals NaN)."""
    incomplete = f"cannot write '{path}': the file on disk is incomplete (is the disk full?)"
    if Path(path).suffix.lower() == ".png" and not _png_is_whole(tmp):
        raise OSError(incomplete)               # before libpng would complain on stderr
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)   # the bytes as stored
    inp = oiio.ImageInput.open(str(tmp), config)
    if inp is None:
        oiio.geterror()
        raise OSError(incomplete)
    try:
        got = inp.spec()
        back = inp.read_image(0, 0, 0, got.nchannels, spec.format)
        inp.geterror()
    finally:
        inp.close()
    if back is None or (got.width, got.height) != (spec.width, spec.height) or \
            sorted(got.channelnames) != sorted(spec.channelnames):
        raise OSError(incomplete)
    back = np.asarray(back).reshape(spec.height, spec.width, got.nchannels)
    order = [list(got.channelnames).index(name) for name in spec.channelnames]
    if not np.array_equal(back[:, :, order], pixels,
                          equal_nan=np.issubdtype(pixels.dtype, np.floating)):
        raise OSError(incomplete)


# PNG: 8-bit sRGB pictures

def srgb_encode(linear) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1), linear [0, 1] to encoded [0, 1].

    Values outside [0, 1] are clipped first; NaN counts as 0.

    Examples
    --------
    >>> float(srgb_encode(0.5).round(6))
    0.735357
    """
    c = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def _to_uint8(encoded: np.ndarray) -> np.ndarray:
    """Quantise [0, 1] to 0..255, rounding half up."""
    return np.floor(np.clip(encoded, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def _check_rgb(rgb) -> np.ndarray:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 1 or rgb.shape[1] < 1:
        raise ValueError(f"rgb must have shape (H, W, 3), got {rgb.shape}")
    if not (np.issubdtype(rgb.dtype, np.floating) or np.issubdtype(rgb.dtype, np.integer)
            or rgb.dtype == np.bool_):
        raise ValueError(f"rgb must be a real array, got dtype {rgb.dtype}")
    return rgb


def write_png(path, rgb, alpha=None) -> None:
    """Write a linear RGB picture as an 8-bit sRGB PNG, atomically.

    Parameters
    ----------
    path : str or Path
        Target file; should end in ``.png``.
    rgb : array (H, W, 3)
        Linear colour in [0, 1]; values outside are clipped, NaN is written as 0. Each value is
        encoded with the exact sRGB transfer function (not a 2.2 power) and rounded to 8 bits.
    alpha : array (H, W), optional
        Coverage in [0, 1] (clipped; not sRGB-encoded), written as a straight (unassociated)
        alpha channel: the colour bytes are the encoded ``rgb`` whatever the alpha.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "grey.png"
    >>> write_png(target, np.full((2, 3, 3), 0.5))
    >>> target.exists()
    True
    """
    rgb = _check_rgb(rgb)
    height, width = rgb.shape[:2]
    planes = [_to_uint8(srgb_encode(rgb))]
    if alpha is not None:
        alpha = np.asarray(alpha, dtype=np.float64)
        if alpha.shape != (height, width):
            raise ValueError(f"alpha must have shape {(height, width)}, got {alpha.shape}")
        planes.append(_to_uint8(np.nan_to_num(alpha, nan=0.0))[:, :, None])
    pixels = np.ascontiguousarray(np.concatenate(planes, axis=2))
    spec = oiio.ImageSpec(width, height, pixels.shape[2], oiio.UINT8)
    spec.attribute("oiio:ColorSpace", "sRGB")
    spec.attribute("Software", _SOFTWARE)
    if alpha is not None:
        spec.alpha_channel = 3
        spec.attribute("oiio:UnassociatedAlpha", 1)  # do not un-premultiply on write
    _oiio_write(_check_target(path), spec, pixels)


# EXR: float32 data channels

def _check_channels(channels, clipped=None) -> tuple[list[str], np.ndarray]:
    """Validate named (H, W) channels and stack them as float32 (H, W, C); finite values
    beyond float32's range become ±FLOAT32_MAX, counted per channel into ``clipped``."""
    if not isinstance(channels, dict) or not channels:
        raise ValueError("channels must be a non-empty dict of name -> (H, W) array")
    names, planes, shape = [], [], None
    for name, values in channels.items():
        if not isinstance(name, str) or not name or name != name.strip():
            raise ValueError(f"bad channel name {name!r}")
        values = np.asarray(values)
        if values.ndim != 2 or 0 in values.shape:
            raise ValueError(f"channel '{name}' must have shape (H, W), got {values.shape}")
        if shape is None:
            shape = values.shape
        elif values.shape != shape:
            raise ValueError(f"channel '{name}' has shape {values.shape}, "
                             f"the first channel has {shape}")
        if np.issubdtype(values.dtype, np.integer):
            if values.size and np.abs(values.astype(np.int64)).max() > _FLOAT32_EXACT_INT:
                raise ValueError(f"channel '{name}' holds integers beyond 2**24, "
                                 "which float32 cannot store exactly")
        elif not (np.issubdtype(values.dtype, np.floating) or values.dtype == np.bool_):
            raise ValueError(f"channel '{name}' must be real, got dtype {values.dtype}")
        names.append(name)
        with np.errstate(over="ignore"):
            plane = values.astype(np.float32)
        over = np.isinf(plane) & np.isfinite(values)
        if over.any():
            plane[over] = np.copysign(FLOAT32_MAX, values[over])
            if clipped is not None:
                clipped[name] = int(over.sum())
        planes.append(plane)
    return names, np.ascontiguousarray(np.stack(planes, axis=2))


def write_exr(path, channels: dict[str, np.ndarray], attributes: dict | None = None) -> None:
    """Write named float32 channels to a zip-compressed OpenEXR file, atomically.

    Parameters
    ----------
    path : str or Path
        Target file; should end in ``.exr``.
    channels : dict of str to array (H, W)
        The channels, in the order to keep (docs/formats.rst, "Image files": ``R G B A``, ``Z``,
        ``N.x N.y N.z``, ``uv.u uv.v``, ``surface.index``, ``stats.iterations``,
        ``stats.nodes``). Every channel is stored as 32-bit float, never as uint, so counts
        stay counts (integers must stay within 2**24) and NaN and ±inf survive.
    attributes : dict, optional
        Header attributes: a string, an int, a float, or a 4×4 array (stored as an OpenEXR
        ``m44f``; OpenImageIO's ``worldtocamera`` and ``worldtoNDC`` become OpenEXR's
        standard ``worldToCamera`` and ``worldToNDC``).

    Notes
    -----
    OpenEXR keeps a file's channel list sorted by name (the library's rule, whatever order
    a writer gives), and OpenImageIO reads ``R G B A Z`` first and the rest sorted; the order
    given is stored in the ``paratrace:channels`` attribute (a JSON list) and
    :func:`read_exr` restores it.

    Values beyond float32 (a hit farther than 3.4e38, a parameter of 1e300): a *finite*
    value whose magnitude exceeds :data:`FLOAT32_MAX` is stored as ``±FLOAT32_MAX`` (the
    sign kept), never as ±inf, so that ``Z = inf`` still means exactly "no hit" (and ``A``
    tells hits anyway); each file that needed it gets one :class:`Float32RangeWarning`
    naming the channels and the number of values, and the attribute
    ``paratrace:float32_clipped`` (JSON: channel name to count).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "depth.exr"
    >>> write_exr(target, {"Z": np.array([[1.0, np.inf]]), "uv.u": np.array([[0.5, np.nan]])})
    >>> list(read_exr(target))
    ['Z', 'uv.u']
    """
    clipped: dict[str, int] = {}
    names, pixels = _check_channels(channels, clipped)
    height, width = pixels.shape[:2]
    spec = oiio.ImageSpec(width, height, len(names), oiio.FLOAT)
    spec.channelnames = tuple(names)
    if "A" in names:
        spec.alpha_channel = names.index("A")
    if "Z" in names:
        spec.z_channel = names.index("Z")
    spec.attribute("compression", "zip")
    spec.attribute("Software", _SOFTWARE)
    spec.attribute(CHANNEL_ORDER_ATTRIBUTE, json.dumps(names, allow_nan=False))
    if clipped:
        spec.attribute(FLOAT32_CLIPPED_ATTRIBUTE, json.dumps(clipped, allow_nan=False))
    for name, value in (attributes or {}).items():
        if isinstance(value, np.ndarray) and value.shape == (4, 4):
            spec.attribute(name, oiio.TypeDesc("matrix"),
                           tuple(float(x) for x in value.ravel()))
        elif isinstance(value, (str, int, float)) and not isinstance(value, bool):
            spec.attribute(name, value)
        else:
            raise ValueError(f"attribute '{name}': not a string, number or 4x4 matrix")
    _oiio_write(_check_target(path), spec, pixels)
    if clipped:
        what = ", ".join(f"{n} in '{name}'" for name, n in clipped.items())
        warnings.warn(f"{Path(path).name}: {what} beyond float32's range (|x| > 3.4e38), "
                      f"stored as +-{FLOAT32_MAX:.8g}", Float32RangeWarning, stacklevel=2)


def read_attributes(path) -> dict:
    """The header attributes of an image file as OpenImageIO names them (a matrix as a
    4×4 array, the rest as their Python values)."""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise OSError(f"cannot read '{path}': {oiio.geterror()}")
    try:
        spec = inp.spec()
        out = {}
        for a in spec.extra_attribs:
            value = a.value
            if str(a.type) == "matrix":
                value = np.array(value, dtype=np.float64).reshape(4, 4)
            out[a.name] = value
        return out
    finally:
        inp.close()


def read_exr(path) -> dict[str, np.ndarray]:
    """Read every channel of an image file as float32 (H, W) arrays, keyed by channel name.

    The order is the one given to :func:`write_exr` when the file carries the
    ``paratrace:channels`` attribute, else the file's own order.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"cannot read '{path}': no such file")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise OSError(f"cannot read '{path}': {oiio.geterror()}")
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
        if pixels is None:
            raise OSError(f"cannot read '{path}': {inp.geterror()}")
        order = spec.getattribute(CHANNEL_ORDER_ATTRIBUTE)
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, -1)
    file_names = list(spec.channelnames)
    names = file_names
    if isinstance(order, str):
        try:
            given = json.loads(order)
        except ValueError:
            given = None
        if isinstance(given, list) and sorted(given) == sorted(file_names):
            names = given
    return {name: np.ascontiguousarray(pixels[:, :, file_names.index(name)]) for name in names}


# Format by suffix

def write_image(path, rgb, channels: dict[str, np.ndarray] | None = None,
                attributes: dict | None = None) -> None:
    """Write a render by the suffix of ``path``: ``.png`` or ``.exr``.

    ``.png`` gets the picture only (:func:`write_png` of ``rgb``; ``channels`` are data and are
    not written, ``A`` included, so the picture stays opaque). ``.exr`` gets ``R G B`` from
    ``rgb``, then ``A`` if ``channels`` has it, then the other channels in the order given.
    ``attributes`` go into an EXR's header (:func:`write_exr`). Any other suffix raises
    :class:`ValueError`.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in (".png", ".exr"):
        shown = suffix or Path(path).name
        raise ValueError(f"unsupported image format '{shown}' (use .png or .exr)")
    rgb = _check_rgb(rgb)
    channels = dict(channels or {})
    clash = [name for name in ("R", "G", "B") if name in channels]
    if clash:
        raise ValueError(f"channels must not repeat the colour channels {' '.join(clash)}")
    if suffix == ".png":
        write_png(path, rgb)
        return
    planes = {"R": rgb[:, :, 0], "G": rgb[:, :, 1], "B": rgb[:, :, 2]}
    if "A" in channels:
        planes["A"] = channels.pop("A")
    planes.update(channels)
    write_exr(path, planes, attributes)


# Heatmaps of per-pixel statistics

def _heatmap_input(values, mask, vmax):
    """Values as float64 (H, W), the hit mask (finite values only) and the top of the scale."""
    values = np.asarray(values)
    if values.ndim != 2 or 0 in values.shape:
        raise ValueError(f"values must have shape (H, W), got {values.shape}")
    values = values.astype(np.float64)
    hit = np.isfinite(values)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != values.shape:
            raise ValueError(f"mask must have shape {values.shape}, got {mask.shape}")
        hit &= mask
    if vmax is None:
        vmax = float(values[hit].max()) if hit.any() else 1.0
    vmax = float(vmax)
    if not math.isfinite(vmax) or vmax <= 0:
        vmax = 1.0
    return values, hit, vmax


def heatmap_rgb(values, vmax=None, mask=None) -> np.ndarray:
    """Map per-pixel counts through the viridis colour map, without a colour bar.

    The scale runs from 0 to ``vmax`` (default: the largest value among hit pixels); values
    beyond it saturate. Pixels where ``mask`` is False, or whose value is NaN or infinite, are
    :data:`NO_HIT_GREY`.

    Returns
    -------
    array (H, W, 3) of float64
        Display colours in [0, 1], already sRGB-encoded as matplotlib's colour maps are: show
        them as they are (``* 255``), do not pass them through :func:`write_png`.

    Examples
    --------
    >>> heatmap_rgb([[0, 4]], mask=[[True, False]])[0, 1].tolist()
    [0.5, 0.5, 0.5]
    """
    import matplotlib

    values, hit, vmax = _heatmap_input(values, mask, vmax)
    cmap = matplotlib.colormaps[HEATMAP_CMAP]
    scaled = np.clip(np.where(hit, values, 0.0) / vmax, 0.0, 1.0)
    rgb = cmap(scaled)[:, :, :3].astype(np.float64)
    rgb[~hit] = NO_HIT_GREY
    return rgb


def _heatmap_scale(height: int, width: int) -> int:
    """Integer magnification so that small renders give a legible heatmap (pixels stay square)."""
    scale = max(1, math.ceil(240 / min(height, width)))
    return max(1, min(scale, 2000 // max(height, width)))


# Heatmap layout, in pixels of the PNG
_DPI = 100
_MARGIN = 12          # around the figure
_TITLE = 46           # title band above the image
_GAP = 14             # between the image and the colour bar
_BAR = 18             # width of the colour bar
_BAR_TEXT = 82        # tick labels and the bar's label
_MIN_WIDTH = 460      # room for the title


def _heatmap_layout(height: int, width: int) -> dict[str, int]:
    """Pixel geometry of :func:`write_heatmap`'s PNG (for tests and tools)."""
    scale = _heatmap_scale(height, width)
    img_w, img_h = width * scale, height * scale
    content_w = img_w + _GAP + _BAR + _BAR_TEXT
    fig_w = max(2 * _MARGIN + content_w, _MIN_WIDTH)
    left = (fig_w - content_w) // 2
    fig_h = _MARGIN + _TITLE + img_h + _MARGIN
    return {"scale": scale, "fig_w": fig_w, "fig_h": fig_h, "left": left,
            "top": _MARGIN + _TITLE, "img_w": img_w, "img_h": img_h}


def heatmap_words(values, shown, hits=None) -> str:
    """The line under a heatmap's title: minimum, mean and maximum over the ``shown`` pixels,
    and how many pixels those are — and, given ``hits``, how many hit a surface.

    Examples
    --------
    >>> v = np.array([[3.0, 5.0], [1.0, 1.0]])
    >>> heatmap_words(v, np.ones((2, 2), bool), hits=np.array([[True, False], [False, False]]))
    'min 1   mean 2.5   max 5   (over 4 pixels; 1 of 4 hit a surface)'
    >>> heatmap_words(v, np.array([[True, True], [False, False]]))
    'min 3   mean 4   max 5   (2 of 4 pixels hit, grey: no hit)'
    """
    if not shown.any():
        return f"no pixel hit (0 of {shown.size})"
    x = values[shown]
    words = f"min {x.min():.4g}   mean {x.mean():.4g}   max {x.max():.4g}   "
    if hits is not None:
        return words + (f"(over {shown.sum()} pixels; {int(np.count_nonzero(hits))} of "
                        f"{shown.size} hit a surface)")
    words += f"({shown.sum()} of {shown.size} pixels hit"
    return words + (", grey: no hit)" if not shown.all() else ")")


def write_heatmap(path, values, label: str = "Newton iterations per pixel", mask=None,
                  vmax=None, hits=None) -> None:
    """Write a PNG heatmap of per-pixel counts with a colour bar, atomically.

    The render's pixels are drawn as they are (each one an integer-sized square, no smoothing:
    small renders are magnified by a whole factor), colours as in :func:`heatmap_rgb`, pixels
    without a hit in neutral grey. The title gives the minimum, mean and maximum over hit
    pixels; the colour bar carries ``label`` and marks the mean.

    Parameters
    ----------
    path : str or Path
        Target PNG.
    values : array (H, W), float or int
        Per-pixel counts, e.g. Newton iterations (``stats.iterations``).
    label : str
        What the values count.
    mask : array (H, W) of bool, optional
        True where the primary ray hit; default: every finite value.
    vmax : float, optional
        Top of the colour scale (default: the largest hit value); share it to compare heatmaps.
    hits : array (H, W) of bool, optional
        Where the primary ray hit a surface, when that is not ``mask`` (the nodes heatmap
        shows every pixel, since a missing ray visits nodes too): the title then counts the
        pixels shown and, separately, those that hit.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "heat.png"
    >>> write_heatmap(target, np.arange(12).reshape(3, 4))
    >>> target.exists()
    True
    """
    # matplotlib is imported here: most renders write no heatmap, and it is slow to import.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    values, hit, vmax = _heatmap_input(values, mask, vmax)
    rgb = heatmap_rgb(values, vmax=vmax, mask=hit)
    target = _check_target(path)
    height, width = values.shape
    lay = _heatmap_layout(height, width)
    scale = lay["scale"]
    pixels = _to_uint8(np.repeat(np.repeat(rgb, scale, axis=0), scale, axis=1))

    stats = heatmap_words(values, hit, hits)

    # Figure with the image placed pixel for pixel (figimage does not resample)
    fig_w, fig_h = lay["fig_w"], lay["fig_h"]
    fig = Figure(figsize=(fig_w / _DPI, fig_h / _DPI), dpi=_DPI, facecolor="white")
    FigureCanvasAgg(fig)
    img_bottom = fig_h - lay["top"] - lay["img_h"]
    fig.figimage(pixels, xo=lay["left"], yo=img_bottom, origin="upper")
    fig.text(0.5, 1 - _MARGIN / fig_h, label, ha="center", va="top", fontsize=11,
             fontweight="bold")
    fig.text(0.5, 1 - (_MARGIN + 20) / fig_h, stats, ha="center", va="top", fontsize=8.5,
             color="0.25")

    # Colour bar beside the image, as tall as the image
    bar_left = lay["left"] + lay["img_w"] + _GAP
    cax = fig.add_axes((bar_left / fig_w, img_bottom / fig_h, _BAR / fig_w,
                        lay["img_h"] / fig_h))
    mappable = ScalarMappable(norm=Normalize(0.0, vmax), cmap=HEATMAP_CMAP)
    extend = "max" if hit.any() and values[hit].max() > vmax else "neither"
    bar = fig.colorbar(mappable, cax=cax, extend=extend)
    bar.set_label(label, fontsize=9)
    bar.ax.tick_params(labelsize=8)
    integral = hit.any() and np.all(values[hit] == np.round(values[hit]))
    if integral:
        bar.locator = MaxNLocator(nbins=8, integer=True)
        bar.update_ticks()
    if hit.any():
        mean = float(values[hit].mean())
        bar.ax.axhline(min(mean, vmax), color="white", linewidth=1.5)
        bar.ax.axhline(min(mean, vmax), color="black", linewidth=0.6)

    with atomic_output(target, "wb") as f:
        fig.savefig(f, format="png", dpi=_DPI, metadata={"Software": _SOFTWARE})


# JSON statistics

def write_json(path, obj) -> None:
    """Write ``obj`` as strict JSON (indented, UTF-8, final newline), atomically.

    JSON has no infinities or NaN: by the convention of every paratrace JSON
    (:func:`app.files.json_ready`) infinities are the strings ``"inf"`` and ``"-inf"`` (as
    ``paratrace enclose --json`` writes unbounded bounds) and an undefined value is ``null``;
    numpy scalars and arrays become numbers and lists, paths become strings, other dict keys
    ``str(key)``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "stats.json"
    >>> write_json(target, {"depth_error_max": float("inf"), "hits": np.int64(3)})
    >>> json.loads(target.read_text())
    {'depth_error_max': 'inf', 'hits': 3}
    """
    text = json_text(obj, indent=2) + "\n"
    with atomic_output(_check_target(path), "wb") as f:
        f.write(text.encode("utf-8"))


# EXR metadata of a render

def render_attributes(stats: dict, inputs=()) -> dict:
    """The EXR header attributes of a render (docs/formats.rst "Image files"): OpenEXR's
    standard ``worldToCamera`` and ``worldToNDC`` of the camera
    (:func:`core.camera.world_to_camera`, :func:`core.camera.world_to_ndc`), the vertical
    field of view, the names of the surfaces in the order of ``surface.index``, the SHA-256
    of the scene file and of every file it reads, paratrace's version, the tree and
    iteration options and the colourings.

    ``stats`` are the render's statistics (:attr:`core.render.Image.stats`), ``inputs`` the
    files read (the scene file first).
    """
    import hashlib
    from types import SimpleNamespace

    from .. import __version__
    from ..core.camera import world_to_camera, world_to_ndc

    cam = SimpleNamespace(**stats["camera"])
    width, height = stats["width"], stats["height"]
    digests = {}
    for path in inputs:
        with open(path, "rb") as f:
            digests[str(path)] = hashlib.sha256(f.read()).hexdigest()
    out = {
        "worldtocamera": world_to_camera(cam),
        "worldtoNDC": world_to_ndc(cam, width, height),
        "paratrace:fov": float(cam.fov),
        "paratrace:camera": json.dumps(stats["camera"], allow_nan=False),
        "paratrace:surfaces": json.dumps(stats.get("surfaces") or [], allow_nan=False),
        "paratrace:version": __version__,
        "paratrace:tree_options": json_text(stats.get("tree_options") or {}),
        "paratrace:trace_options": json_text(stats.get("trace_options") or {}),
        "paratrace:colorings": json_text(stats.get("colorings") or []),
        "paratrace:inputs_sha256": json.dumps(digests, allow_nan=False),
    }
    if inputs:
        out["paratrace:scene_sha256"] = digests[str(inputs[0])]
    return out


# Colour bars of mapped colourings

def write_legend(path, entries) -> None:
    """Write a PNG with one labelled colour bar per mapped colouring, atomically.

    ``entries`` are ``(title, label, (lo, hi), table)``: the surface's name, what is mapped,
    the range, and the display colour table (:func:`core.coloring.colormap`), drawn as the
    render maps it (linearly between the table's rows, saturating beyond the range).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import LinearSegmentedColormap, Normalize
    from matplotlib.figure import Figure

    entries = list(entries)
    if not entries:
        raise ValueError("no mapped colouring to draw a legend for")
    target = _check_target(path)
    rows = len(entries)
    fig = Figure(figsize=(5.0, 1.1 * rows + 0.2), dpi=_DPI, facecolor="white")
    FigureCanvasAgg(fig)
    for k, (title, label, (lo, hi), table) in enumerate(entries):
        bottom = 1.0 - (k + 1) / rows
        ax = fig.add_axes((0.06, bottom + 0.55 / rows, 0.88, 0.18 / rows))
        cmap = LinearSegmentedColormap.from_list("paratrace", np.asarray(table), N=256)
        bar = fig.colorbar(ScalarMappable(norm=Normalize(lo, hi), cmap=cmap), cax=ax,
                           orientation="horizontal", extend="both")
        bar.ax.tick_params(labelsize=9)
        bar.set_label(label, fontsize=10)
        ax.set_title(title if len(title) <= 60 else title[:57] + "...", fontsize=10,
                     fontweight="bold")
    with atomic_output(target, "wb") as f:
        fig.savefig(f, format="png", dpi=_DPI, metadata={"Software": _SOFTWARE})
