"""paratrace core: pure computation (numpy and numba only).

Modules follow Barth, Lieger and Schindler 1994: formulas (:mod:`paratrace.core.expr`), interval
arithmetic (:mod:`paratrace.core.interval`, :mod:`paratrace.core.rounding`), automatic
differentiation (:mod:`paratrace.core.autodiff`), kernels (:mod:`paratrace.core.codegen`),
surface files (:mod:`paratrace.core.scene`).
"""

from .cache import install_locator as _install_locator

# before any kernel of core/ is compiled: see core/cache.py (numba.config is left alone)
_install_locator()
