"""The numerical settings, in one place: what each one means and where the paper uses it.

Every tunable number of the method lives here (as stumpy's ``config.py``): the subdivision
criterion and its limits (Sect. 4 of Barth, Lieger and Schindler 1994). The command line, the
GUI and the Python API all take a :class:`TreeOptions` and never their own defaults.

Examples
--------
>>> from paratrace.core.config import TreeOptions
>>> TreeOptions().tolerance
0.1
>>> TreeOptions(tolerance=0.02, enclosure="box").enclosure
'box'
"""

from __future__ import annotations

import enum
from dataclasses import asdict, dataclass, fields

#: How far Newton's iteration may leave a leaf, as a fraction of the leaf's widths on every
#: side (within the surface's domain; :func:`core.tree.newton_region`). Any root it converges
#: to is a true hit, and every nearer root lies in a leaf that the traversal still visits
#: (Sect. 4: the paper draws the iterate back into the part itself). The tree stores the
#: interval derivatives over this region, so that the tracer proves a root found beside a
#: leaf the only one of the region without a kernel call.
NEWTON_MARGIN = 0.5


class Enclosure(enum.StrEnum):
    """The kinds of enclosure of a part (Sect. 2): the paper's oriented parallelepiped, and the
    axis-aligned box of the interval values X, Y, Z that the paper argues against.

    Each member is its own string (``Enclosure.BOX == "box"``), and the strings are the public
    names (surface and scene files, ``--enclosure``, the statistics, ``TreeOptions``): what
    builds, inspects or shows the enclosures loops over this class, so that a new kind is one
    member here and its case in :func:`core.enclosure.directions` and
    :func:`core.enclosure.extent`.

    Examples
    --------
    >>> Enclosure("box").oriented, Enclosure.PARALLELEPIPED.oriented
    (False, True)
    >>> [str(kind) for kind in Enclosure]
    ['parallelepiped', 'box']
    """

    PARALLELEPIPED = "parallelepiped"
    BOX = "box"

    @property
    def oriented(self) -> bool:
        """Whether the slabs follow the part (the normal and the side faces of Fig. 5, and
        the mean value form of Eq. 2.7), rather than the axes."""
        return self is Enclosure.PARALLELEPIPED

    @property
    def plural(self) -> str:
        """The kind's name for many of them, in the GUI and the command line's tables."""
        return {Enclosure.PARALLELEPIPED: "parallelepipeds", Enclosure.BOX: "axis boxes"}[self]

    @classmethod
    def of(cls, name: str) -> Enclosure:
        """The member named ``name``; a ``ValueError`` in one line that lists the kinds."""
        try:
            return cls(name)
        except ValueError:
            raise ValueError(f"enclosure must be one of {', '.join(ENCLOSURES)}, "
                             f"got {name!r}") from None


#: The names of the kinds of :class:`Enclosure`, in order (the ``--enclosure`` choices).
ENCLOSURES = tuple(kind.value for kind in Enclosure)


class _Options:
    """What every options dataclass here offers."""

    def as_dict(self) -> dict:
        """The options as a plain dict (for statistics files)."""
        return asdict(self)

    @classmethod
    def names(cls) -> list[str]:
        """The option names, in order."""
        return [f.name for f in fields(cls)]


@dataclass(frozen=True)
class TreeOptions(_Options):
    """How the surface is subdivided into parts (Sect. 4) and how parts are enclosed (Sect. 2).

    A part is halved while its corner boxes are not small against it: while
    ``corner_size / part_size > tolerance``, where ``corner_size`` is the diagonal of the corner
    boxes' growth ``w(S0) + h_u w(S_u) + h_v w(S_v)`` (Eq. 2.8) and ``part_size`` the diagonal of
    the part's parallelogram ``2 sqrt(|h_u s_u|^2 + |h_v s_v|^2)`` at its centre — and while an
    interval is unbounded or a formula is undefined somewhere in the part. A part whose corner
    boxes are below ``min_size`` times the surface's size is not halved further: it is negligible
    whatever its shape (this ends the refinement at cusps and poles, where the ratio does not
    fall).

    Attributes
    ----------
    tolerance : float
        Largest ratio of corner-box size to part size of a leaf. The ratio falls linearly with
        the part's size, so halving the tolerance multiplies the leaves of a smooth surface by
        about 4 (``benchmarks/tree.py``). The default is chosen for the
        tracer: at 0.1 Newton needs about 3.2 steps per hit to a relative 1e-12 and rarely
        fails (rain drop 2872 leaves, cycloid 28540); at 0.25 (close to the paper's 420 and
        3437 parts) failed iterations and their retries make tracing 3-4 times slower
        (``benchmarks/trace.py``).
    max_corner : float
        Corner-box size, relative to the surface's size, above which a part is halved
        whatever its ratio: long thin parts of a ruled surface (Whitney's umbrella, the
        Möbius strip) pass the ratio yet are thick for a ray.
    min_size : float
        Corner-box size, relative to the surface's size, below which a part is never halved.
    max_depth : int
        Limit: deepest level of the tree (the root is level 0).
    min_width : float
        Limit: smallest parameter width of a part, relative to the root's width in u or v.
    max_parts : int
        Limit: most nodes (parts, inner ones included) of the tree.
    singular_width : float
        Limit: a part whose enclosure stays unbounded (a formula undefined or infinite in it,
        as 1/u at u = 0) is not halved once its parameter width across the singular line
        (both widths where both tangents are unbounded) is below this share of the root's;
        nor is a part that narrow whose corner boxes still exceed its parallelogram
        (``core.tree.SINGULAR_RATIO``: finite but huge tangents beside such a line). Without
        it, the parts along a singular line would multiply until ``max_parts``.
    enclosure : str
        The name of an :class:`Enclosure`: ``"parallelepiped"`` (Sect. 2) or ``"box"``
        (axis-aligned interval box).
    reduce : bool
        Bottom-up reduction of each parent by its children's extents (Sect. 4).
    box_if_tighter : bool
        Each node keeps its axis box instead of its parallelepiped where the box is tighter
        (fewer unbounded widths, else a smaller volume), and the traversal uses it (with the
        reduction only). Off, every node keeps the paper's parallelepiped (Figs. 6-7).

    A limit that stops the subdivision is never silent: the tree counts the parts it stopped
    (``Tree.limits``) and the command line warns.
    """

    tolerance: float = 0.1
    max_corner: float = 0.01
    min_size: float = 1e-5
    max_depth: int = 40
    min_width: float = 1e-10
    max_parts: int = 1_000_000
    singular_width: float = 1e-3
    enclosure: str = Enclosure.PARALLELEPIPED.value
    reduce: bool = True
    box_if_tighter: bool = True

    def __post_init__(self):
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be > 0, got {self.tolerance!r}")
        if not self.max_corner > 0:
            raise ValueError(f"max_corner must be > 0, got {self.max_corner!r}")
        if not self.min_size >= 0:
            raise ValueError(f"min_size must be >= 0, got {self.min_size!r}")
        if not 0 <= self.max_depth <= 60:
            raise ValueError(f"max_depth must be in 0..60, got {self.max_depth!r}")
        if not 0 <= self.min_width < 1:
            raise ValueError(f"min_width must be in [0, 1), got {self.min_width!r}")
        if not 0 <= self.singular_width < 1:
            raise ValueError(f"singular_width must be in [0, 1), got {self.singular_width!r}")
        if not self.max_parts >= 1:
            raise ValueError(f"max_parts must be >= 1, got {self.max_parts!r}")
        Enclosure.of(self.enclosure)


@dataclass(frozen=True)
class TraceOptions(_Options):
    """How a ray meets the surface in a leaf (Sect. 4): Newton's iteration and its retries.

    Attributes
    ----------
    max_iterations : int
        Newton steps per start point (Fig. 11 of the paper shows what stopping at two costs).
    newton_tolerance : float
        A hit is converged when the residual ``|s(u,v) - o - t d|`` (max norm) is at most this
        times ``(size + |s|)``, size the surface's size: relative 1e-12 by default.
    retry_depth : int
        Where Newton fails in a leaf the ray's enclosure test could not exclude, or its hit is
        not provably the leaf's only root, the leaf's domain is split for this ray (quarters,
        nearest first, tested against the leaf's stored enclosure before they are enclosed
        afresh) down to this many levels, and Newton restarts in every sub-part the ray may
        meet — so that a grazing ray never settles on a farther root. Deep splits are rare
        (a near-double root at a tangency, a ray along a line of the surface) and cheap,
        with at most 64 sub-parts per leaf visit and no deeper than 2 where a derivative is
        unbounded; 8 resolves roots 1e-9 apart in depth that 3 misses, and the Whitney
        umbrella's handle seen end-on to 1e-9 (``tests/test_hard_cases.py``). 0 turns
        retries off.
    slab_pad : float
        Relative padding of the slabs in the ray test, covering the rounding of m·o.
    tiles : bool
        Rays that share an origin (a pinhole camera's primary rays) are traced in tiles of
        64: one walk of the tree with the tile's box of directions collects the leaves any
        of them can enter, and each ray then tests only those (the answers are the same;
        ``False`` traverses the tree ray by ray, for comparison).
    """

    max_iterations: int = 10
    newton_tolerance: float = 1e-12
    retry_depth: int = 8
    slab_pad: float = 1e-12
    tiles: bool = True

    def __post_init__(self):
        if not 1 <= self.max_iterations <= 1000:
            raise ValueError(f"max_iterations must be in 1..1000, got {self.max_iterations!r}")
        if not 0 < self.newton_tolerance < 1:
            raise ValueError(f"newton_tolerance must be in (0, 1), got "
                             f"{self.newton_tolerance!r}")
        if not 0 <= self.retry_depth <= 8:
            raise ValueError(f"retry_depth must be in 0..8, got {self.retry_depth!r}")
        if not 0 <= self.slab_pad < 1e-3:
            raise ValueError(f"slab_pad must be in [0, 1e-3), got {self.slab_pad!r}")


@dataclass(frozen=True)
class ReferenceOptions(_Options):
    """The numerical settings of the certified reference intersection (:mod:`core.reference`).

    Attributes
    ----------
    max_boxes : int
        Budget: boxes examined per ray (each costs two to four interval-kernel calls, a
        Krawczyk attempt up to ``2 (krawczyk_steps + 1)`` more). When it runs out the ray is
        UNDECIDED (``REASON_BUDGET``) unless it is already decided.
    min_width : float
        A box is not halved in u (v) below this fraction of the domain's width in u (v); a box
        unresolved at that size in both is given up (``REASON_WIDTH``).
    heap_size : int
        Capacity of the per-ray work heap; a box that does not fit is given up
        (``REASON_HEAP``).
    inflate : float
        The Krawczyk box is the popped box widened by this fraction of its width on every
        side (epsilon-inflation), so that a root on an edge lies in its interior.
    krawczyk_steps : int
        Most refinements ``X ← K(X) ∩ X`` after a root is proven (they stop earlier when the
        box stops shrinking or the root cannot be the nearest).
    contraction : float
        Krawczyk is tried on a box when the estimate ``‖|Y| rad J‖∞`` of ``|I - Y J|`` is
        below this (it must be well below 1 for the test to succeed).
    """

    max_boxes: int = 20_000
    min_width: float = 2.0**-40
    heap_size: int = 4096
    inflate: float = 0.25
    krawczyk_steps: int = 20
    contraction: float = 0.5

    def __post_init__(self):
        if not self.max_boxes >= 1:
            raise ValueError(f"max_boxes must be >= 1, got {self.max_boxes!r}")
        if not 0.0 <= self.min_width < 1.0:
            raise ValueError(f"min_width must be in [0, 1), got {self.min_width!r}")
        if not self.heap_size >= 2:
            raise ValueError(f"heap_size must be >= 2, got {self.heap_size!r}")
        if not 0.0 <= self.inflate <= 1.0:
            raise ValueError(f"inflate must be in [0, 1], got {self.inflate!r}")
        if not self.krawczyk_steps >= 0:
            raise ValueError(f"krawczyk_steps must be >= 0, got {self.krawczyk_steps!r}")
        if not 0.0 < self.contraction <= 1.0:
            raise ValueError(f"contraction must be in (0, 1], got {self.contraction!r}")
