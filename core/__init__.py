"""paratrace core: pure computation (numpy and numba only).

Modules follow Barth, Lieger and Schindler 1994: formulas (:mod:`core.expr`), interval
arithmetic (:mod:`core.interval`, :mod:`core.rounding`), automatic differentiation
(:mod:`core.autodiff`), kernels (:mod:`core.codegen`), surface files (:mod:`core.scene`).
"""

import numba as _numba

from core.cache import numba_cache_dir as _numba_cache_dir

# before any kernel of core/ is compiled: see core/cache.py
_numba.config.CACHE_DIR = str(_numba_cache_dir())
