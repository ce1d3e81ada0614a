"""Surface files (TOML): formulas, parameter domain, parameters, helper definitions, camera.

The format is fixed in docs/formats.rst ("Surface files").  A surface file is read with
:mod:`tomllib`, validated field by field, and its formulas are parsed into one shared
expression graph (:mod:`core.expr`).  Every problem raises :class:`SceneError` (or
:class:`core.expr.FormulaError`) whose text is one line naming the file and the field.

Examples
--------
>>> s = load_surface("cycloid")
>>> s.name
'Cycloid surface'
>>> pts, su, sv = s.evaluate([0.0], [0.0])
>>> pts[0].tolist()
[1.0, 1.0, -0.5]
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .codegen import Kernels, compile_kernels, compile_second, evaluate_second, surface_outputs
from .expr import FormulaError, Graph, printable
from .transform import Transform, TransformError, axis_angle, euler

#: Folder of the sample surfaces shipped with paratrace.
SAMPLE_DIR = Path(__file__).resolve().parent.parent / "sample_surfaces"

_SURFACE_KEYS = ("name", "description", "x", "y", "z", "u", "v", "params", "defs", "camera")
_CAMERA_KEYS = ("position", "look_at", "up", "fov")
_PARAM_KEYS = ("value", "min", "max")


class SceneError(ValueError):
    """Bad content in a surface or scene file; ``str()`` is one line with file and field."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        self.message, self.source, self.field = message, source, field
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"field '{self.field}': " if self.field else ""
        prefix = f"{self.source}: " if self.source else ""
        return printable(f"{prefix}{where}{self.message}")


@dataclass(frozen=True)
class Param:
    """A named surface parameter (docs/formats.rst ``[params]``), tunable in the GUI."""

    value: float
    min: float
    max: float


@dataclass(frozen=True)
class Camera:
    """A pinhole camera as docs/formats.rst fixes it ("Camera"); ``fov`` is vertical, in degrees."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov: float = 40.0


@dataclass
class Surface:
    """A parametric surface s(u,v) = (x, y, z) over the rectangle ``u × v`` (Eq. 2.1).

    Build one with :func:`load_surface` or :meth:`from_formulas`.
    """

    name: str
    x: str
    y: str
    z: str
    u: tuple[float, float]
    v: tuple[float, float]
    params: dict[str, Param] = field(default_factory=dict)
    defs: dict[str, str] = field(default_factory=dict)
    description: str = ""
    camera: Camera | None = None
    source: str | None = None

    def __post_init__(self):
        self.graph = Graph(self.params)
        try:
            for name, text in self.defs.items():
                self.graph.define(name, text)
            xyz = [self.graph.parse(getattr(self, f), field=f) for f in "xyz"]
        except FormulaError as err:
            raise (err.with_source(self.source) if self.source else err) from None
        self.outputs = surface_outputs(self.graph, xyz)
        self._kernels: Kernels | None = None
        self._second = None

    @classmethod
    def from_formulas(cls, x, y, z, u=(0.0, 1.0), v=(0.0, 1.0), params=None, **kw):
        """A surface from formula text; ``params`` maps names to values or :class:`Param`."""
        ps = {k: p if isinstance(p, Param) else Param(float(p), -math.inf, math.inf)
              for k, p in (params or {}).items()}
        return cls(kw.pop("name", "surface"), x, y, z, tuple(map(float, u)),
                   tuple(map(float, v)), ps, **kw)

    @property
    def param_values(self) -> np.ndarray:
        """Default parameter values, in the order the kernels take them."""
        return np.array([p.value for p in self.params.values()], dtype=np.float64)

    def kernels(self) -> Kernels:
        """The compiled point and interval kernels (compiled once, cached on disk)."""
        if self._kernels is None:
            try:
                self._kernels = compile_kernels(self.graph, self.outputs, self.name)
            except FormulaError as err:      # too large to compile: name the file, too
                raise (err.with_source(self.source) if self.source else err) from None
        return self._kernels

    def evaluate(self, u, v, params=None):
        """``s, s_u, s_v`` at points ``(u, v)``; see :meth:`core.codegen.Kernels.evaluate`."""
        return self.kernels().evaluate(u, v, self._values(params))

    def second_derivatives(self, u, v, params=None):
        """``s_uu, s_uv, s_vv`` at points ``(u, v)``: second-order automatic differentiation
        (:func:`core.codegen.compile_second`, compiled on first use)."""
        if self._second is None:
            xyz = [self.outputs[0], self.outputs[3], self.outputs[6]]
            try:
                self._second = compile_second(self.graph, xyz, self.name)
            except FormulaError as err:
                raise (err.with_source(self.source) if self.source else err) from None
        return evaluate_second(self._second, u, v, self._values(params))

    def enclose(self, u, v, params=None):
        """Enclosures over the box ``u × v``; see :meth:`core.codegen.Kernels.enclose`."""
        return self.kernels().enclose(u, v, self._values(params))

    def _values(self, params) -> np.ndarray:
        if params is None:
            return self.param_values
        if isinstance(params, dict):
            unknown = set(params) - set(self.params)
            if unknown:
                raise KeyError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
            return np.array([float(params.get(k, p.value)) for k, p in self.params.items()])
        return np.asarray(params, dtype=np.float64)


def sample_names() -> list[str]:
    """Names of the sample surfaces (file stems in ``sample_surfaces/``)."""
    return sorted(p.stem for p in SAMPLE_DIR.glob("*.toml"))


def sample_scene_names() -> list[str]:
    """Names of the sample scenes (``sample_surfaces/scenes/``), usable like sample names."""
    return sorted(p.stem for p in (SAMPLE_DIR / "scenes").glob("*.toml"))


def resolve(name_or_path: str | Path) -> Path:
    """A surface or scene file from a path or a sample surface's name (``"cycloid"``)."""
    p = Path(name_or_path)
    try:
        exists = p.exists()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        exists = False
    if p.suffix == ".toml" or exists:
        if not p.is_file():
            raise SceneError(f"no such file: {p}")
        return p
    names = sample_names()
    if str(name_or_path) in names:
        return SAMPLE_DIR / f"{name_or_path}.toml"
    scenes = sample_scene_names()
    if str(name_or_path) in scenes:
        return SAMPLE_DIR / "scenes" / f"{name_or_path}.toml"
    names = names + scenes
    close = difflib.get_close_matches(str(name_or_path), names, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else f"; samples: {', '.join(names)}"
    raise SceneError(f"'{name_or_path}' is not a file and not a sample surface{hint}")


def read_toml(path: Path) -> dict:
    """Read a TOML file; syntax errors become one-line :class:`SceneError` s."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"TOML syntax error: {err}", source=str(path)) from None
    except RecursionError:
        raise SceneError("TOML nested too deeply", source=str(path)) from None
    except UnicodeDecodeError:
        raise SceneError("not a UTF-8 text file", source=str(path)) from None
    except ValueError as err:                # e.g. an integer of more than 4300 digits
        raise SceneError(f"TOML value not readable: {err}", source=str(path)) from None
    except OSError as err:
        raise SceneError(f"cannot read: {err.strerror}", source=str(path)) from None


def load_surface(name_or_path: str | Path) -> Surface:
    """Load a surface file (docs/formats.rst "Surface files") or a sample surface by name."""
    path = resolve(name_or_path)
    return surface_from_dict(read_toml(path), source=str(path))


def surface_from_dict(data: dict, *, source: str | None = None) -> Surface:
    """Validate a parsed surface table and build the :class:`Surface`."""
    check_keys(data, _SURFACE_KEYS, source=source)
    for key in "xyzuv":
        if key not in data:
            raise SceneError("missing (a surface needs x, y, z, u and v)", source=source,
                             field=key)
    params = {}
    ptable = data.get("params", {})
    if not isinstance(ptable, dict):
        raise SceneError("must be a table", source=source, field="params")
    for name, spec in ptable.items():
        params[name] = _param(name, spec, source)
    defs = data.get("defs", {})
    if not isinstance(defs, dict):
        raise SceneError("must be a table", source=source, field="defs")
    for k in ("name", "description"):
        if k in data and not isinstance(data[k], str):
            raise SceneError("must be a string", source=source, field=k)
    for k in "xyz":
        if not isinstance(data[k], (str, int, float)) or isinstance(data[k], bool):
            raise SceneError("must be a formula string or a number", source=source, field=k)
    name = data.get("name") or (Path(source).stem if source else "surface")
    camera = camera_from_dict(data["camera"], source) if "camera" in data else None
    return Surface(name, str(data["x"]), str(data["y"]), str(data["z"]),
                   domain(data["u"], "u", source), domain(data["v"], "v", source), params,
                   {k: str(t) if not isinstance(t, str) else t for k, t in defs.items()},
                   data.get("description", ""), camera, source)


def check_keys(table: dict, allowed, *, source=None, prefix: str = "") -> None:
    """Reject unknown keys, with a close match for a typo."""
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, list(allowed), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise SceneError(f"unknown key{hint}", source=source, field=prefix + key)


def constant(value, field_name: str, source=None, side: str = "value") -> float:
    """A number, or a formula of constants such as ``"5*pi"`` (docs/formats.rst): its nearest
    double, or with ``side = "lo"``/``"hi"`` the lower/upper bound of its enclosure."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise SceneError(f"expected a number or a constant formula, got {value!r}",
                         source=source, field=field_name)
    g = Graph()
    try:
        node = g.nodes[g.parse(value, field=field_name)]
    except FormulaError as err:
        raise err.with_source(source) if source else err from None
    if node.op != "const":
        raise SceneError("must be a constant (no u, v or parameters)", source=source,
                         field=field_name)
    if not math.isfinite(node.value):
        raise SceneError("must be finite", source=source, field=field_name)
    return {"value": node.value, "lo": node.lo, "hi": node.hi}[side]


def domain(value, name: str, source=None) -> tuple[float, float]:
    """A parameter interval ``[lo, hi]`` with lo < hi, enclosed outward: ``[-pi, pi]`` is
    the doubles just outside ±π, so that a closed surface has no crack at its seam (the
    double nearest π is 1.2e-16 short of it)."""
    if not isinstance(value, list) or len(value) != 2:
        raise SceneError("must be a list [lo, hi]", source=source, field=name)
    lo, hi = (constant(b, f"{name}[{k}]", source) for k, b in enumerate(value))
    if lo < hi:
        lo = constant(value[0], f"{name}[0]", source, side="lo")
        hi = constant(value[1], f"{name}[1]", source, side="hi")
    if not lo < hi:
        raise SceneError(f"empty interval [{lo}, {hi}]: need lo < hi", source=source,
                         field=name)
    return lo, hi


def _param(name: str, spec, source) -> Param:
    fname = f"params.{name}"
    if not name.isidentifier() or name in ("u", "v", "pi", "e"):
        raise SceneError("not a usable parameter name", source=source, field=fname)
    if not isinstance(spec, dict):
        value = constant(spec, fname, source)
        return Param(value, -math.inf, math.inf)
    check_keys(spec, _PARAM_KEYS, source=source, prefix=fname + ".")
    if "value" not in spec:
        raise SceneError("missing 'value'", source=source, field=fname)
    value = constant(spec["value"], fname + ".value", source)
    lo = constant(spec["min"], fname + ".min", source) if "min" in spec else -math.inf
    hi = constant(spec["max"], fname + ".max", source) if "max" in spec else math.inf
    if not lo <= value <= hi:
        raise SceneError(f"value {value} outside [min, max] = [{lo}, {hi}]", source=source,
                         field=fname)
    return Param(value, lo, hi)


def vector3(value, field_name: str, source=None) -> tuple[float, float, float]:
    """Three numbers (or constant formulas)."""
    if not isinstance(value, list) or len(value) != 3:
        raise SceneError("must be a list of three numbers", source=source, field=field_name)
    x, y, z = (constant(c, f"{field_name}[{k}]", source) for k, c in enumerate(value))
    return x, y, z


def camera_from_dict(table, source=None) -> Camera:
    """Validate a ``[camera]`` table."""
    if not isinstance(table, dict):
        raise SceneError("must be a table", source=source, field="camera")
    check_keys(table, _CAMERA_KEYS, source=source, prefix="camera.")
    for k in ("position", "look_at"):
        if k not in table:
            raise SceneError("missing", source=source, field=f"camera.{k}")
    pos = vector3(table["position"], "camera.position", source)
    at = vector3(table["look_at"], "camera.look_at", source)
    up = vector3(table.get("up", [0, 0, 1]), "camera.up", source)
    fov = constant(table.get("fov", 40.0), "camera.fov", source)
    if not 0.0 < fov < 180.0:
        raise SceneError(f"{fov} is not in (0, 180) degrees", source=source,
                         field="camera.fov")
    with np.errstate(all="ignore"):              # huge coordinates: judged below
        f = np.subtract(at, pos)
        norm_f = np.linalg.norm(f)
        side = np.linalg.norm(np.cross(f, up))
        norm_up = np.linalg.norm(up)
    if not np.all(np.isfinite(f)) or not math.isfinite(norm_f) or not math.isfinite(side):
        raise SceneError("position, look_at and up must be finite and not huge",
                         source=source, field="camera")
    if not norm_f > 0:
        raise SceneError("position and look_at coincide", source=source, field="camera")
    if not side > 1e-12 * norm_f * norm_up:
        raise SceneError("up is parallel to the viewing direction (or zero)", source=source,
                         field="camera.up")
    return Camera(pos, at, up, fov)


# -- scenes ------------------------------------------------------------------------------

_SCENE_KEYS = ("camera", "render", "surface", "light")
_RENDER_KEYS = ("width", "height", "samples", "max_bounces", "background")
_TRANSFORM_KEYS = ("scale", "rotate", "translate", "matrix")
_PLACED_KEYS = ("file", "color", "back_color", "mirror", "specular", "shininess", "params",
                "color_by", "uv_pattern", "uv_period", "color_range", *_TRANSFORM_KEYS)
_LIGHT_KEYS = ("position", "intensity", "shadows", "color")
#: The colouring modes of a surface (``color_by``, docs/formats.rst "Colouring").
COLOR_MODES = ("constant", "uv", "normal", "gaussian_curvature", "mean_curvature", "area",
               "iterations", "nodes")
#: The patterns of ``color_by = "uv"``.
UV_PATTERNS = ("checker", "stripes")
#: Cells of the uv pattern per parameter direction when ``uv_period`` is not given.
UV_CELLS = 8

#: Direction (from the centre) of the camera that frames a surface without a ``[camera]``.
DEFAULT_VIEW = (1.0, -2.0, 1.2)


@dataclass(frozen=True)
class RenderSettings:
    """The ``[render]`` table (docs/formats.rst "Scene files")."""

    width: int = 640
    height: int = 480
    samples: int = 1
    max_bounces: int = 2
    background: tuple[float, float, float] = (0.2, 0.3, 0.6)


@dataclass(frozen=True)
class Light:
    """A point light; ``shadows`` asks for shadow rays toward it."""

    position: tuple[float, float, float]
    intensity: float = 1.0
    shadows: bool = False
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)


#: Specular strength and exponent of the Blinn–Phong highlight when a surface names none.
SPECULAR = 0.25
SHININESS = 40.0


def default_back(color) -> tuple[float, float, float]:
    """The back side's colour when ``back_color`` is not given: the front's complement,
    pulled toward a mid grey — orange (0.9, 0.6, 0.3) gets a slate blue, green a mauve, grey
    stays a (lighter or darker) grey — so that the other side reads as the other side.

    Examples
    --------
    >>> default_back((0.9, 0.6, 0.3))
    (0.3, 0.45, 0.6)
    """
    return tuple(round(0.25 + 0.5 * (1.0 - c), 12) for c in color)


@dataclass
class PlacedSurface:
    """A surface in a scene, with its material, colouring and placement.

    ``transform`` maps the surface's frame into the scene (:class:`core.transform.Transform`);
    without one, the surface is only shifted by ``translate``; with one, ``translate`` is
    its offset b (p' = A·p + b). Every view places the surface by ``transform``: the
    tracer (rays into the surface's frame), the GUI's enclosures, previews and inspector,
    ``paratrace mesh`` and POV-Ray's scene.
    """

    surface: Surface
    color: tuple[float, float, float] = (0.9, 0.6, 0.3)
    back_color: tuple[float, float, float] | None = None
    mirror: float = 0.0
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    params: dict[str, float] = field(default_factory=dict)
    transform: Transform | None = None
    color_by: str = "constant"
    uv_pattern: str = "checker"
    uv_period: tuple[float, float] | None = None
    color_range: tuple[float, float] | None = None
    specular: float = SPECULAR
    shininess: float = SHININESS

    def __post_init__(self):
        if self.transform is None:
            self.transform = Transform.compose(translate=self.translate)
        else:               # the shift of the placement
            self.translate = tuple(float(x) for x in self.transform.offset)
        if self.color_by not in COLOR_MODES:
            raise ValueError(f"color_by must be one of {', '.join(COLOR_MODES)}")

    @property
    def back(self) -> tuple[float, float, float]:
        """The back side's colour: given, else :func:`default_back` of the front."""
        if self.back_color is not None:
            return self.back_color
        return default_back(self.color)

    @property
    def period(self) -> tuple[float, float]:
        """The uv pattern's period in u and in v: given, or the domain in
        :data:`UV_CELLS` cells."""
        if self.uv_period is not None:
            return self.uv_period
        s = self.surface
        return ((s.u[1] - s.u[0]) / UV_CELLS, (s.v[1] - s.v[0]) / UV_CELLS)


@dataclass
class Scene:
    """Surfaces, lights, a camera and render settings (docs/formats.rst "Scene files").

    A surface file or a sample name is a scene too: its own camera (or one that frames it
    from :data:`DEFAULT_VIEW`), one light near the camera without shadows.
    """

    surfaces: list[PlacedSurface]
    lights: list[Light]
    camera: Camera | None
    render: RenderSettings = field(default_factory=RenderSettings)
    source: str | None = None

    @property
    def name(self) -> str:
        """The title of the scene: a surface file's ``name``, a scene file's stem."""
        if len(self.surfaces) == 1 and self.source is not None and \
                self.surfaces[0].surface.source == self.source:
            return self.surfaces[0].surface.name
        if self.source and Path(self.source).parent != SAMPLE_DIR:
            return Path(self.source).stem
        return self.surfaces[0].surface.name if len(self.surfaces) == 1 else "scene"


def load_scene(name_or_path: str | Path) -> Scene:
    """A scene file, a surface file, or a sample surface's name, as a :class:`Scene`."""
    path = resolve(name_or_path)
    data = read_toml(path)
    source = str(path)
    if "surface" not in data and "light" not in data and "render" not in data:
        s = surface_from_dict(data, source=source)
        return Scene([PlacedSurface(s)], [], s.camera, RenderSettings(), source)
    return scene_from_dict(data, path)


def scene_from_dict(data: dict, path: Path | None = None) -> Scene:
    """Validate a parsed scene table (files of ``[[surface]]`` are relative to ``path``)."""
    source = str(path) if path else None
    check_keys(data, _SCENE_KEYS, source=source)
    camera = camera_from_dict(data["camera"], source) if "camera" in data else None
    render = _render_settings(data.get("render", {}), source)
    tables = data.get("surface", [])
    if not isinstance(tables, list) or not tables:
        raise SceneError("a scene needs at least one [[surface]]", source=source,
                         field="surface")
    surfaces = [_placed(t, k, path) for k, t in enumerate(tables)]
    lights = data.get("light", [])
    if not isinstance(lights, list):
        raise SceneError("must be a list of [[light]] tables", source=source, field="light")
    return Scene(surfaces, [_light(t, k, source) for k, t in enumerate(lights)], camera,
                 render, source)


def _integer(value, name, lo, hi, source) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SceneError(f"must be an integer, got {value!r}", source=source, field=name)
    if not lo <= value <= hi:
        raise SceneError(f"{value} is not in {lo}..{hi}", source=source, field=name)
    return value


def _unit_interval(value, name, source) -> float:
    x = constant(value, name, source)
    if not 0.0 <= x <= 1.0:
        raise SceneError(f"{x} is not in [0, 1]", source=source, field=name)
    return x


def _color(value, name, source) -> tuple[float, float, float]:
    c = vector3(value, name, source)
    if not all(0.0 <= x <= 1.0 for x in c):
        raise SceneError("colour components must be in [0, 1]", source=source, field=name)
    return c


def _render_settings(table, source) -> RenderSettings:
    if not isinstance(table, dict):
        raise SceneError("must be a table", source=source, field="render")
    check_keys(table, _RENDER_KEYS, source=source, prefix="render.")
    d = RenderSettings()
    return RenderSettings(
        _integer(table.get("width", d.width), "render.width", 1, 16384, source),
        _integer(table.get("height", d.height), "render.height", 1, 16384, source),
        _integer(table.get("samples", d.samples), "render.samples", 1, 256, source),
        _integer(table.get("max_bounces", d.max_bounces), "render.max_bounces", 0, 16, source),
        _color(table.get("background", list(d.background)), "render.background", source))


def _placed(table, k: int, path: Path | None) -> PlacedSurface:
    source = str(path) if path else None
    prefix = f"surface[{k}]."
    if not isinstance(table, dict):
        raise SceneError("must be a table", source=source, field=f"surface[{k}]")
    inline = {key: table[key] for key in table if key not in _PLACED_KEYS}
    if "file" in table:
        if inline:
            key = next(iter(inline))
            close = difflib.get_close_matches(key, list(_PLACED_KEYS), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else \
                " (give either file or the formulas inline, not both)"
            raise SceneError(f"unknown key{hint}", source=source, field=prefix + key)
        if not isinstance(table["file"], str):
            raise SceneError("must be a string", source=source, field=prefix + "file")
        target = Path(table["file"])
        if path is not None and not target.is_absolute():
            target = path.parent / target       # the scene's folder, never the cwd
        if not target.is_file() and table["file"] in sample_names():
            target = SAMPLE_DIR / f"{table['file']}.toml"
        if not target.is_file():
            raise SceneError(f"no such surface file '{table['file']}'", source=source,
                             field=prefix + "file")
        surface = load_surface(target)
    else:
        try:
            surface = surface_from_dict(inline, source=source)
        except SceneError as err:
            raise SceneError(err.message, source=source,
                             field=prefix + (err.field or "")) from None
    color = _color(table.get("color", [0.9, 0.6, 0.3]), prefix + "color", source)
    back = _color(table["back_color"], prefix + "back_color", source) \
        if "back_color" in table else None
    mirror = _unit_interval(table.get("mirror", 0.0), prefix + "mirror", source)
    specular = _unit_interval(table.get("specular", SPECULAR), prefix + "specular", source)
    shininess = constant(table.get("shininess", SHININESS), prefix + "shininess", source)
    if not 1.0 <= shininess <= 10000.0:
        raise SceneError(f"{shininess:g} is not in [1, 10000]", source=source,
                         field=prefix + "shininess")
    transform = _transform(table, prefix, source)
    translate = tuple(float(x) for x in transform.offset)
    coloring = _coloring(table, prefix, source)
    overrides = table.get("params", {})
    if not isinstance(overrides, dict):
        raise SceneError("must be a table", source=source, field=prefix + "params")
    params = {}
    for name, value in overrides.items():
        if name not in surface.params:
            close = difflib.get_close_matches(name, list(surface.params), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise SceneError(f"unknown parameter{hint}", source=source,
                             field=f"{prefix}params.{name}")
        params[name] = constant(value, f"{prefix}params.{name}", source)
        spec = surface.params[name]
        if not spec.min <= params[name] <= spec.max:
            raise SceneError(f"value {params[name]:g} outside [min, max] = [{spec.min:g}, "
                             f"{spec.max:g}]", source=source, field=f"{prefix}params.{name}")
    return PlacedSurface(surface, color, back, mirror, translate, params, transform,
                         specular=specular, shininess=shininess, **coloring)


def _transform(table, prefix: str, source) -> Transform:
    """The placement of a ``[[surface]]``: ``scale``, ``rotate``, ``translate`` (p' = T·R·S·p)
    or ``matrix`` alone (docs/formats.rst "Transforms")."""
    if "matrix" in table:
        others = [k for k in ("scale", "rotate", "translate") if k in table]
        if others:
            raise SceneError(f"give either matrix or {'/'.join(others)}, not both",
                             source=source, field=prefix + "matrix")
        rows = table["matrix"]
        if not isinstance(rows, list) or len(rows) not in (3, 4) or \
                not all(isinstance(r, list) and len(r) == 4 for r in rows):
            raise SceneError("must be 3 or 4 rows of 4 numbers (row major)", source=source,
                             field=prefix + "matrix")
        m = [[constant(c, f"{prefix}matrix[{i}][{j}]", source) for j, c in enumerate(r)]
             for i, r in enumerate(rows)]
        try:
            return Transform.from_matrix(m)
        except TransformError as err:
            raise SceneError(str(err), source=source, field=prefix + "matrix") from None
    scale = table.get("scale", 1.0)
    if isinstance(scale, list):
        scale = vector3(scale, prefix + "scale", source)
    else:
        scale = (constant(scale, prefix + "scale", source),) * 3
    if not all(c != 0.0 for c in scale):
        raise SceneError("scale factors must not be 0", source=source, field=prefix + "scale")
    rotation = _rotation(table["rotate"], prefix + "rotate", source) \
        if "rotate" in table else None
    translate = vector3(table.get("translate", [0, 0, 0]), prefix + "translate", source)
    try:
        return Transform.compose(scale, rotation, translate)
    except TransformError as err:
        raise SceneError(str(err), source=source,
                         field=prefix + ("scale" if "scale" in table else "rotate")) from None


def _rotation(value, name: str, source) -> np.ndarray:
    """``[angle_degrees, ax, ay, az]`` (axis–angle) or ``{ x = .., y = .., z = .. }``
    (degrees about x, then y, then z)."""
    if isinstance(value, dict):
        check_keys(value, ("x", "y", "z"), source=source, prefix=name + ".")
        return euler(*(constant(value.get(k, 0.0), f"{name}.{k}", source) for k in "xyz"))
    if not isinstance(value, list) or len(value) != 4:
        raise SceneError("must be [angle_degrees, ax, ay, az] or { x = .., y = .., z = .. }",
                         source=source, field=name)
    angle = constant(value[0], f"{name}[0]", source)
    axis = [constant(c, f"{name}[{k + 1}]", source) for k, c in enumerate(value[1:])]
    try:
        return axis_angle(angle, axis)
    except TransformError as err:
        raise SceneError(str(err), source=source, field=name) from None


def _coloring(table, prefix: str, source) -> dict:
    """``color_by``, ``uv_pattern``, ``uv_period`` and ``color_range`` (docs/formats.rst
    "Colouring"), as keyword arguments of :class:`PlacedSurface`."""
    mode = table.get("color_by", "constant")
    if mode not in COLOR_MODES:
        close = difflib.get_close_matches(str(mode), COLOR_MODES, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else \
            f"; one of {', '.join(COLOR_MODES)}"
        raise SceneError(f"unknown colouring {mode!r}{hint}", source=source,
                         field=prefix + "color_by")
    pattern = table.get("uv_pattern", "checker")
    if pattern not in UV_PATTERNS:
        raise SceneError(f"must be one of {', '.join(UV_PATTERNS)}", source=source,
                         field=prefix + "uv_pattern")
    period = None
    if "uv_period" in table:
        p = table["uv_period"]
        if not isinstance(p, list) or len(p) != 2:
            raise SceneError("must be [period_u, period_v]", source=source,
                             field=prefix + "uv_period")
        period = tuple(constant(c, f"{prefix}uv_period[{k}]", source) for k, c in enumerate(p))
        if not all(c > 0 for c in period):
            raise SceneError("periods must be > 0", source=source, field=prefix + "uv_period")
    rng = None
    if "color_range" in table:
        r = table["color_range"]
        if not isinstance(r, list) or len(r) != 2:
            raise SceneError("must be [low, high]", source=source, field=prefix + "color_range")
        rng = tuple(constant(c, f"{prefix}color_range[{k}]", source) for k, c in enumerate(r))
        if not rng[0] < rng[1]:
            raise SceneError("need low < high", source=source, field=prefix + "color_range")
    return {"color_by": mode, "uv_pattern": pattern, "uv_period": period, "color_range": rng}


def _light(table, k: int, source) -> Light:
    prefix = f"light[{k}]."
    if not isinstance(table, dict):
        raise SceneError("must be a table", source=source, field=f"light[{k}]")
    check_keys(table, _LIGHT_KEYS, source=source, prefix=prefix)
    if "position" not in table:
        raise SceneError("missing", source=source, field=prefix + "position")
    intensity = constant(table.get("intensity", 1.0), prefix + "intensity", source)
    if not intensity >= 0:
        raise SceneError("must be >= 0", source=source, field=prefix + "intensity")
    shadows = table.get("shadows", False)
    if not isinstance(shadows, bool):
        raise SceneError("must be true or false", source=source, field=prefix + "shadows")
    color = _color(table.get("color", [1, 1, 1]), prefix + "color", source)
    return Light(vector3(table["position"], prefix + "position", source), intensity, shadows,
                 color)
