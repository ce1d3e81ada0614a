"""paratrace installed as one import package that leaves the rest of the process alone.

- The built wheel, installed into a fresh virtual environment, provides ``paratrace`` and
  nothing else at the top level of site-packages; a user's own ``app.py`` and ``core/`` in
  the working folder are still what ``import app, core`` gives, and ``paratrace render``
  works beside them.
- ``import paratrace`` (and its core, app and CLI modules) changes no global setting of
  numba, logging, matplotlib or VTK; a user's own ``@njit(cache=True)`` function caches where
  numba would put it without paratrace, while paratrace's kernels cache under
  ``PARATRACE_CACHE_DIR``.
- ``paratrace --version`` and ``paratrace.__version__`` agree with the distribution.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import textwrap
import tomllib
from pathlib import Path

import paratrace

ROOT = Path(__file__).resolve().parents[1]
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def _run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, **kw)
    assert r.returncode == 0, f"{cmd}: {r.stdout}\n{r.stderr}"
    return r.stdout


def test_version_everywhere():
    assert paratrace.__version__ == VERSION
    out = _run([sys.executable, "-m", "paratrace", "--version"])
    assert out.strip() == f"paratrace {VERSION}"
    assert (Path(paratrace.__file__).parent / "py.typed").is_file()


_SNAPSHOT = textwrap.dedent("""
    import json, logging, warnings
    import numba, matplotlib, vtk
    def snap():
        return {
            "numba": {k: repr(getattr(numba.config, k)) for k in dir(numba.config)
                      if k.isupper()},
            "logging": [logging.getLogger().level, len(logging.getLogger().handlers),
                        sorted(logging.Logger.manager.loggerDict)],
            "matplotlib": [matplotlib.get_backend(),
                           {k: repr(v) for k, v in matplotlib.rcParams.items()}],
            "vtk": [vtk.vtkObject.GetGlobalWarningDisplay(),
                    type(vtk.vtkOutputWindow.GetInstance()).__name__],
            "warnings": [repr(f) for f in warnings.filters],
        }
    before = snap()
    import paratrace, paratrace.core.render, paratrace.core.verify, paratrace.app.cli
    import paratrace.app.images, paratrace.app.plots
    after = snap()
    changed = {k: [before[k], after[k]] for k in before if before[k] != after[k]}
    # loggers that paratrace's imports create (numba's own, say) are not settings
    if "logging" in changed:
        b, a = changed["logging"]
        if b[:2] == a[:2]:
            del changed["logging"]
    print(json.dumps(changed))
""")


def test_import_changes_no_global_settings():
    out = _run([sys.executable, "-c", _SNAPSHOT])
    assert json.loads(out.strip().splitlines()[-1]) == {}


_USER_NJIT = textwrap.dedent("""
    from numba import njit
    import paratrace.core.tree        # paratrace first, then the user's own cached function

    @njit(cache=True)
    def twice(x):
        return 2 * x

    assert twice(21) == 42
""")


def test_users_cached_functions_stay_where_numba_puts_them(tmp_path):
    user = tmp_path / "user"
    user.mkdir()
    (user / "mine.py").write_text(_USER_NJIT)
    cache = tmp_path / "cache"
    env = dict(os.environ, PARATRACE_CACHE_DIR=str(cache))
    env.pop("NUMBA_CACHE_DIR", None)
    _run([sys.executable, "mine.py"], cwd=user, env=env)
    # numba's default for a script: __pycache__ beside it
    assert list((user / "__pycache__").glob("mine.twice-*.nbi"))
    assert not [p for p in cache.rglob("*") if "mine" in p.name]


def test_wheel_installs_one_package_beside_a_users_app_and_core(tmp_path):
    """Build the wheel, install it into a fresh venv (dependencies are borrowed from this
    environment through a path file, so nothing is downloaded) and run it from a folder that
    has its own ``app.py`` and ``core/``."""
    wheels = tmp_path / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
          "-w", str(wheels), str(ROOT)])
    wheel, = wheels.glob("paratrace-*.whl")
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    py = venv / "bin" / "python"
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"])
                .strip())
    (site / "borrowed.pth").write_text(sysconfig.get_path("purelib") + "\n")
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps",
          "--no-index", str(wheel)])

    installed = {p.name for p in site.iterdir()} - {"borrowed.pth", "__pycache__"}
    top = {n for n in installed if not n.endswith((".dist-info", ".pth"))}
    assert top == {"paratrace"}, installed
    assert {"core", "app", "sample_surfaces", "__init__.py", "py.typed"} <= {
        p.name for p in (site / "paratrace").iterdir()}

    work = tmp_path / "work"
    (work / "core").mkdir(parents=True)
    (work / "app.py").write_text("WHO = 'user app'\n")
    (work / "core" / "__init__.py").write_text("WHO = 'user core'\n")
    out = _run([str(py), "-c", "import app, core, paratrace; "
                "print(app.WHO, '|', core.WHO, '|', paratrace.__file__)"], cwd=work)
    assert out.split("|")[0].strip() == "user app"
    assert out.split("|")[1].strip() == "user core"
    assert out.split("|")[2].strip().startswith(str(site))

    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    exe = venv / "bin" / "paratrace"
    _run([str(exe), "render", "sphere", "--size", "40x30", "-o", "sphere.png"], cwd=work,
         env=env)
    assert (work / "sphere.png").stat().st_size > 0
    assert _run([str(exe), "--version"]).strip() == f"paratrace {VERSION}"
