"""The Python API of paratrace: surfaces, trees, renders, checks and pyvista objects.

Everything here is also ``paratrace.<name>`` (imported on first use, so ``import paratrace``
stays light). The pieces, in the order of the method (Barth, Lieger and Schindler 1994):

- a surface from formulas (:func:`surface`) or a file or sample (:func:`load_surface`), a
  scene (:func:`load_scene`);
- interval enclosures of formulas over a box (:func:`enclose`, Sect. 3);
- the tree of parts and their parallelepipeds (:func:`build_tree`, Sects. 2 and 4), as pyvista
  data: the enclosures of one level (:func:`enclosures`), the leaves' parallelograms
  (:func:`parallelograms`), every level (:func:`tree_blocks`);
- a ray-traced image as numpy arrays with its statistics (:func:`render`, Sects. 4–5) and its
  check against the certified reference (:func:`verify`);
- meshes: the tessellated preview (:func:`preview`) and crack-free meshes within a proven
  distance of the surface (:func:`mesh`).

Options of the tree (:class:`TreeOptions`) and of Newton's iteration (:class:`TraceOptions`)
can be given as objects or as keywords (``tolerance=0.05``, ``max_iterations=20``).

Examples
--------
>>> import paratrace
>>> image = paratrace.render("sphere", size=(32, 24))
>>> image.rgb.shape, image.stats["primary_rays"]
((24, 32, 3), 768)
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..core.config import ReferenceOptions, TraceOptions, TreeOptions
from ..core.render import Image
from ..core.scene import PlacedSurface, Scene, Surface
from ..core.scene import load_scene as _load_scene
from ..core.scene import load_surface as _load_surface
from ..core.tree import Tree

if TYPE_CHECKING:
    import pyvista as pv

__all__ = ["Image", "ReferenceOptions", "Scene", "Surface", "TraceOptions", "Tree",
           "TreeOptions", "build_tree", "enclose", "enclosures", "load_scene", "load_surface",
           "mesh", "parallelograms", "preview", "render", "surface", "tree_blocks", "verify"]

def load_surface(name_or_path: str | Path) -> Surface:
    """A surface file (see :doc:`/formats`) or a sample surface by name.

    Examples
    --------
    >>> load_surface("cycloid").name
    'Cycloid surface'
    """
    return _load_surface(name_or_path)


def load_scene(name_or_path: str | Path) -> Scene:
    """A scene file, a surface file or a sample's name as a :class:`Scene` (see
    :doc:`/formats`).

    Examples
    --------
    >>> load_scene("tori").surfaces[0].surface.name
    'Torus'
    """
    return _load_scene(name_or_path)


def surface(x: str, y: str, z: str, u: tuple[Any, Any] = (0.0, 1.0),
            v: tuple[Any, Any] = (0.0, 1.0), params: dict[str, Any] | None = None,
            defs: dict[str, str] | None = None, name: str = "surface") -> Surface:
    """A surface s(u, v) = (x, y, z) from formula text (parsed, never evaluated as Python).

    Parameters
    ----------
    x, y, z : str
        Formulas of ``u``, ``v``, the parameters and the definitions (syntax:
        :doc:`/formats`).
    u, v : (lo, hi)
        The parameter domain; bounds may be constant formulas such as ``"2*pi"``.
    params : dict, optional
        Parameter names and values (numbers, or ``{"value": ., "min": ., "max": .}``).
    defs : dict, optional
        Helper names, each a formula of u, v, the parameters and earlier definitions.
    name : str

    Examples
    --------
    >>> s = surface("r*cos(u)", "r*sin(u)", "a*u", u=(0, "2*pi"), v=(0.5, 1),
    ...             params={"a": 0.2}, defs={"r": "1 + v"})
    >>> s.evaluate([0.0], [0.5])[0].tolist()
    [[1.5, 0.0, 0.0]]
    """
    table: dict[str, Any] = {"name": name, "x": x, "y": y, "z": z, "u": list(u), "v": list(v)}
    if params:
        table["params"] = {k: dict(p) if isinstance(p, dict) else p
                           for k, p in params.items()}
    if defs:
        table["defs"] = dict(defs)
    from ..core.scene import surface_from_dict

    return surface_from_dict(table)


def _options(options: dict[str, Any], tree_options: TreeOptions | None = None,
             trace_options: TraceOptions | None = None) -> tuple[TreeOptions, TraceOptions]:
    """Keywords split into the two option objects (on top of the given ones)."""
    tree_keys, trace_keys = set(TreeOptions.names()), set(TraceOptions.names())
    unknown = set(options) - tree_keys - trace_keys
    if unknown:
        raise TypeError(f"unknown option(s): {', '.join(sorted(unknown))} (tree options: "
                        f"{', '.join(TreeOptions.names())}; trace options: "
                        f"{', '.join(TraceOptions.names())})")
    tree = replace(tree_options or TreeOptions(),
                   **{k: v for k, v in options.items() if k in tree_keys})
    trace = replace(trace_options or TraceOptions(),
                    **{k: v for k, v in options.items() if k in trace_keys})
    return tree, trace


def _scene(scene, params: dict[str, float] | None = None) -> Scene:
    """A :class:`Scene` from a scene, a surface, or a file or sample name; ``params``
    override the first surface's parameters."""
    if isinstance(scene, Surface):
        scene = Scene([PlacedSurface(scene)], [], scene.camera, source=scene.source)
    elif not isinstance(scene, Scene):
        scene = _load_scene(scene)
    if params:
        first = scene.surfaces[0]
        first.surface._values(params)                   # unknown names raise KeyError
        first.params = {**first.params, **{k: float(v) for k, v in params.items()}}
    return scene


def build_tree(surface: Surface | str | Path, options: TreeOptions | None = None,
               params: dict[str, float] | None = None, **option_values: Any) -> Tree:
    """The tree of parts of a surface and their enclosures (Sects. 2 and 4).

    Parameters
    ----------
    surface : Surface, or a surface file or sample name
    options : TreeOptions, optional
    params : dict, optional
        Parameter values (default: the surface's own).
    **option_values
        Fields of :class:`TreeOptions` (``tolerance=0.05``, ``enclosure="box"``, ...).

    Returns
    -------
    Tree
        Flat arrays per node (``domain``, ``level``, ``children``, ``directions``,
        ``slabs``...), ``leaves``, ``depth``, ``build_seconds``, ``levels()``.

    Examples
    --------
    >>> tree = build_tree("sphere", tolerance=0.2)
    >>> tree.leaves < build_tree("sphere").leaves
    True
    """
    from ..core.tree import build_tree as _build

    if not isinstance(surface, Surface):
        surface = _load_surface(surface)
    tree_options, _ = _options(option_values, options)
    return _build(surface, tree_options, params)


def render(scene: Scene | Surface | str | Path, size: tuple[int, int] | None = None,
           samples: int | None = None, params: dict[str, float] | None = None,
           tree_options: TreeOptions | None = None, trace_options: TraceOptions | None = None,
           progress=None, **options: Any) -> Image:
    """Ray-trace a scene or a surface to numpy arrays (Sects. 4–5).

    Parameters
    ----------
    scene : Scene, Surface, or a scene or surface file or sample name
    size : (width, height), optional
        Default: the scene's ``[render]`` size (640 × 480).
    samples : int, optional
        Rays per pixel (> 1 antialiases).
    params : dict, optional
        Parameter values of the (first) surface.
    tree_options, trace_options : optional
    progress : callable, optional
        ``progress(rows_done, rows)``, called per band of rows.
    **options
        Fields of :class:`TreeOptions` and :class:`TraceOptions`.

    Returns
    -------
    Image
        ``rgb`` (H, W, 3) linear colour, ``alpha``, ``depth`` (inf: miss), ``normal``
        (H, W, 3), ``uv`` (H, W, 2), ``surface_index`` (-1: miss), ``iterations`` and
        ``nodes`` per pixel, and ``stats`` (the statistics of :doc:`/formats`);
        ``channels()`` gives the EXR channels by name.

    Examples
    --------
    >>> im = render("torus", size=(40, 30), tolerance=0.2)
    >>> hit = im.surface_index >= 0
    >>> bool(hit.any()), bool((im.depth[hit] < float("inf")).all()), im.stats["enclosure"]
    (True, True, 'parallelepiped')
    """
    from ..core.render import prepare
    from ..core.render import render as _render

    scene = _scene(scene, params)
    tree, trace = _options(options, tree_options, trace_options)
    width, height = size or (scene.render.width, scene.render.height)
    scene.render = replace(scene.render, width=int(width), height=int(height),
                           samples=int(samples or scene.render.samples))
    return _render(prepare(scene, tree, trace), progress=progress)


def verify(scene: Scene | Surface | str | Path, size: tuple[int, int] = (160, 120),
           params: dict[str, float] | None = None,
           reference_options: ReferenceOptions | None = None, **options: Any) -> dict:
    """Every primary ray traced by the tree and Newton, and by the certified reference.

    Returns
    -------
    dict
        ``passed``, ``missed``, ``false_hits``, ``wrong_depth``, ``undecided``,
        ``depth_error_max``, ``normal_error_deg_max``, ``pixels`` (up to 20 failing
        ``(column, row, kind)``) and more (:doc:`/formats`, "Statistics").

    Examples
    --------
    >>> result = verify("sphere", size=(16, 12))
    >>> result["passed"], result["missed"], result["false_hits"]
    (True, 0, 0)
    """
    from ..core.render import prepare
    from ..core.verify import verify as _verify

    scene = _scene(scene, params)
    tree, trace = _options(options)
    return _verify(prepare(scene, tree, trace), int(size[0]), int(size[1]), reference_options)


def enclose(formula: str | Surface, u: tuple[float, float] | None = None,
            v: tuple[float, float] | None = None,
            params: dict[str, float] | None = None) -> dict:
    """Interval enclosures of a formula (or of a surface's x, y, z) and of its two partial
    derivatives over the box ``u × v`` (Sect. 3: interval arithmetic and automatic
    differentiation, outward rounded).

    Returns
    -------
    dict
        For a formula: ``value``, ``du``, ``dv`` as ``(lo, hi)`` and ``defined_everywhere``;
        for a surface the same per coordinate under ``x``, ``y``, ``z``.

    Examples
    --------
    >>> e = enclose("u*v", u=(1, 2), v=(-1, 3))
    >>> e["value"], e["du"], e["dv"]
    ((-2.0, 6.0), (-1.0, 3.0), (1.0, 2.0))
    """
    if isinstance(formula, Surface):
        s, fields = formula, ("x", "y", "z")
    else:
        names = dict.fromkeys(params or {}, 0.0)
        s = Surface.from_formulas(formula, "0", "0", params=names, name="formula")
        fields = ("formula",)
    u = tuple(map(float, u)) if u is not None else s.u
    v = tuple(map(float, v)) if v is not None else s.v
    value, du, dv, flag = s.enclose(u, v, s._values(params))

    def pair(b):
        return float(b[0]), float(b[1])

    out = {f: {"value": pair(value[k]), "du": pair(du[k]), "dv": pair(dv[k])}
           for k, f in enumerate(fields)}
    if fields == ("formula",):
        return {**out["formula"], "defined_everywhere": not flag}
    return {**out, "defined_everywhere": not flag}


# -- pyvista objects ----------------------------------------------------------------------

def enclosures(tree: Tree, level: int, cover: bool = False,
               translate=(0.0, 0.0, 0.0)) -> pv.UnstructuredGrid:
    """The enclosures (parallelepipeds, or axis boxes for ``enclosure="box"``) of one tree
    level as one grid of hexahedra (Fig. 6 of the paper).

    Parameters
    ----------
    tree : Tree
    level : int
    cover : bool
        Also the leaves above ``level``, so that the boxes cover the whole surface.
    translate : (3,) float

    Returns
    -------
    pyvista.UnstructuredGrid
        Cell data: ``node_id`` (the node in the tree), ``level``, ``tightness`` (the axis
        box's volume over the enclosure's, Sect. 2) and ``surface`` (0).

    Examples
    --------
    >>> grid = enclosures(build_tree("sphere"), 3)
    >>> grid.n_cells, sorted(grid.cell_data.keys())
    (8, ['level', 'node_id', 'surface', 'tightness'])
    """
    from .gui_views import LevelBoxes

    return LevelBoxes([tree], [translate]).grid(level, cover)


def tree_blocks(tree: Tree, translate=(0.0, 0.0, 0.0)) -> pv.MultiBlock:
    """Every level of the tree as a :class:`pyvista.MultiBlock` of the :func:`enclosures`
    grids, block ``level_k`` for level k.

    Examples
    --------
    >>> blocks = tree_blocks(build_tree("sphere", tolerance=0.3))
    >>> blocks.keys()[:3], blocks[0].n_cells
    (['level_0', 'level_1', 'level_2'], 1)
    """
    import pyvista as pv

    from .gui_views import LevelBoxes

    boxes = LevelBoxes([tree], [translate])
    return pv.MultiBlock({f"level_{k}": boxes.grid(k) for k in range(tree.depth + 1)})


def parallelograms(tree: Tree, translate=(0.0, 0.0, 0.0)) -> pv.PolyData:
    """The leaves' approximating parallelograms ``s0 + a s_u + b s_v`` (the tangent planes
    of Sect. 2, Fig. 7 of the paper, gaps and all), cell data ``node_id``.

    Examples
    --------
    >>> tree = build_tree("sphere")
    >>> parallelograms(tree).n_cells == tree.leaves
    True
    """
    from .gui_views import parallelograms as _parallelograms

    return _parallelograms(tree, translate)


def preview(surface: Surface | str | Path, params: dict[str, float] | None = None,
            resolution: int = 96) -> pv.DataSet:
    """The surface on a ``resolution``² grid of (u, v), as the GUI shows it (orientation
    only): a :class:`pyvista.StructuredGrid` with point arrays ``u`` and ``v``.

    Examples
    --------
    >>> preview("torus", resolution=10).n_points
    100
    """
    from .gui_views import surface_preview

    if not isinstance(surface, Surface):
        surface = _load_surface(surface)
    return surface_preview(surface, params, resolution=resolution)


def mesh(scene: Scene | Surface | str | Path, max_error: float | None = None,
         grid: int | None = None, params: dict[str, float] | None = None) -> pv.PolyData:
    """A triangle mesh of a surface or of every surface of a scene (``paratrace mesh``).

    Parameters
    ----------
    scene : Scene, Surface, or a file or sample name
    max_error : float, optional
        Adaptive and crack-free, within this distance of the surface both ways (proven from
        interval derivatives; see :mod:`paratrace.core.mesh`). Default: 1e-3 of the
        surface's size, unless ``grid`` is given.
    grid : int, optional
        A uniform ``grid × grid`` mesh of (u, v) instead.
    params : dict, optional
        Parameter values of the (first) surface.

    Returns
    -------
    pyvista.PolyData
        Point data ``Normals`` and ``uv``; cell data ``surface``; field data
        ``max_error``, ``error_bound``, ``unproven_cells`` for an adaptive mesh.

    Examples
    --------
    >>> m = mesh("torus", max_error=0.01)
    >>> bool(m.field_data["error_bound"][0] <= 0.01), m.is_all_triangles
    (True, True)
    """
    from ..core.tree import surface_scale
    from .mesh import scene_mesh

    scene = _scene(scene, params)
    if max_error is None and grid is None:
        max_error = 1e-3 * max(
            surface_scale(p.surface.kernels(), p.surface.u, p.surface.v,
                          p.surface._values(p.params or None)) for p in scene.surfaces)
    return scene_mesh(scene, max_error=max_error, grid=grid)
