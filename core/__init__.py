"""paratrace core: pure computation (numpy and numba only).

Modules follow Barth, Lieger and Schindler 1994: formulas (:mod:`core.expr`), interval
arithmetic (:mod:`core.interval`, :mod:`core.rounding`), automatic differentiation
(:mod:`core.autodiff`), kernels (:mod:`core.codegen`), surface files (:mod:`core.scene`).
"""
