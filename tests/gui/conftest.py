"""Off-screen GUI tests: a small fixed theme, and apps built small and fast.

Screenshots are compared with pytest-pyvista's image cache (``tests/gui/image_cache``;
failures go to ``tests/gui/_failed_images``). Create or refresh the cache with
``pytest tests/gui --reset_image_cache`` (or ``--add_missing_images``) and look at the
pictures before committing them.
"""

from __future__ import annotations

import pytest
import pyvista as pv

pv.OFF_SCREEN = True

#: Every app in these tests: a small window and a small render pass (PNG files stay small).
WINDOW = (900, 360)
RENDER = (120, 108)


@pytest.fixture(autouse=True)
def _deterministic_theme():
    """A fixed theme (pyvista's own tests use one too): no anti-aliasing, one sample."""
    pv.set_plot_theme("document")
    pv.global_theme.window_size = list(WINDOW)
    pv.global_theme.anti_aliasing = None
    pv.global_theme.multi_samples = 1
    pv.global_theme.smooth_shading = False
    yield
    pv.set_plot_theme("default")


@pytest.fixture
def make_app():
    """Build apps (closed after the test): ``make_app("torus", level=5, tolerance=0.2)``."""
    from paratrace.app.gui import build_app

    apps = []

    def make(scene="torus", **kw):
        kw.setdefault("window_size", WINDOW)
        kw.setdefault("size", RENDER)
        app = build_app(scene, **kw)
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.close()


@pytest.fixture
def snap(verify_image_cache):
    """Compare the app's window now with the cache (several snaps per test are numbered)."""
    verify_image_cache.error_value = 500

    def take(app):
        app.draw()
        verify_image_cache(app.plotter)

    return take
