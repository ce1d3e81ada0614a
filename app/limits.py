"""Resource limits of a command: the memory a run will need, estimated before it starts.

A render holds every pixel's buffers (colour, depth, normal, (u, v), counts, then the file's
channels) and every primary ray's direction at once, and each surface's tree may grow to
``max_parts`` parts; ``paratrace`` refuses up front a run whose estimate exceeds
``--max-memory`` (default :func:`default_max_memory`), in one line that names the limit and how
to raise it, instead of running past the machine's memory.

The constants are measured peaks (``/usr/bin/time -f %M``, one thread) with a margin:

- ``paratrace render sphere --size 40x30`` 241 MB (the process: numpy, numba, kernels);
- ``--size 1600x1200`` +446 MB and ``--size 800x600 --samples 4`` +141 MB over that: about
  212 B per pixel and 20 B per ray;
- ``paratrace inspect cycloid --tolerance 0.01 --max-parts 1000000`` (two trees of 1e6
  parts, the build's growing arrays included) +1.33 GB: about 665 B per part.
"""

from __future__ import annotations

import math
import os
import re

#: Bytes of a render per pixel (buffers, statistics, the image file's channels).
BYTES_PER_PIXEL = 320
#: Bytes of a render per ray (directions of every sample, the band's working arrays).
BYTES_PER_RAY = 48
#: Bytes per part of a tree while it is built (the build's arrays grow by doubling).
BYTES_PER_PART = 700
#: The process itself: Python, numpy, numba and the compiled kernels.
BASE_BYTES = 300 * 2**20
#: Most rays per pixel, as a scene's ``[render] samples``.
MAX_SAMPLES = 256
#: The default limit's ceiling.
DEFAULT_CEILING = 4 * 2**30

_UNITS = {"": 1, "b": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def physical_memory() -> int | None:
    """The machine's memory in bytes, if the system says."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None


def default_max_memory() -> int:
    """4 GiB, or half the machine's memory where that is less."""
    phys = physical_memory()
    return min(DEFAULT_CEILING, phys // 2) if phys else DEFAULT_CEILING


def parse_bytes(text: str) -> int:
    """A size such as ``4G``, ``512M``, ``1.5GiB``, ``2e9`` (K, M, G, T: powers of 1024).

    Examples
    --------
    >>> parse_bytes("4G"), parse_bytes("512MiB"), parse_bytes("1000")
    (4294967296, 536870912, 1000)
    """
    m = re.fullmatch(r"\s*([0-9.eE+]+)\s*([kKmMgGtT]?)(i?[bB])?\s*", text)
    try:
        if m is None:
            raise ValueError
        value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    except (ValueError, OverflowError):
        raise ValueError(f"expected a size such as 4G or 512M, got '{text}'") from None
    if not math.isfinite(value) or value < 1:
        raise ValueError(f"expected a size of at least 1 byte, got '{text}'")
    return int(value)


def bytes_text(n: float) -> str:
    """A byte count for messages.

    Examples
    --------
    >>> bytes_text(4 * 2**30), bytes_text(1.5 * 2**20), bytes_text(10)
    ('4 GiB', '1.5 MiB', '10 B')
    """
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            value = n / size
            return f"{value:.0f} {unit}" if value >= 100 or value == int(value) \
                else f"{value:.3g} {unit}"
    return f"{int(n)} B"


def memory_needed(*, pixels: int = 0, rays: int = 0, trees: int = 0,
                  max_parts: int = 0) -> dict[str, int]:
    """The estimate, by part: ``{"image": ..., "trees": ..., "process": ...}`` in bytes.

    Examples
    --------
    >>> need = memory_needed(pixels=640 * 480, rays=640 * 480, trees=1, max_parts=10**6)
    >>> sorted(need), sum(need.values()) < 2**30 + BASE_BYTES
    (['image', 'process', 'trees'], True)
    """
    return {"image": pixels * BYTES_PER_PIXEL + rays * BYTES_PER_RAY,
            "trees": trees * max_parts * BYTES_PER_PART, "process": BASE_BYTES}


def check_memory(need: dict[str, int], limit: int, command: str, image_what: str = "",
                 ) -> str | None:
    """The one-line refusal if ``need`` exceeds ``limit`` bytes, else None."""
    total = sum(need.values())
    if total <= limit:
        return None
    parts = []
    if need["image"]:
        parts.append(f"image {bytes_text(need['image'])}" +
                     (f" for {image_what}" if image_what else ""))
    if need["trees"]:
        parts.append(f"trees {bytes_text(need['trees'])} for --max-parts")
    if need["image"] >= need["trees"]:
        hint = "use a smaller --size or --samples"
    else:
        hint = "lower --max-parts (or raise --tolerance)"
    return (f"paratrace {command}: needs about {bytes_text(total)} of memory "
            f"({', '.join(parts)}), more than --max-memory {bytes_text(limit)}: {hint}, "
            "or raise --max-memory")
