"""Compiled numerical kernels of the ST-GMM core (numba), and how they are compiled and cached.

* :mod:`~stgmm_lib.compiled.jit` - the compilation policy: numba in nopython mode, machine code cached outside the
  package, plain Python without numba or with ``STGMM_JIT=0`` (:data:`JIT_ENABLED`, :data:`PLAIN_REASON`);
* :mod:`~stgmm_lib.compiled.em_2d` - the K-means start and EM of two-dimensional full-covariance mixtures, the
  ``"compiled"`` backend of :func:`stgmm_lib.mixture.fit_gmm` (the default for 2-D data): the seeding numbers of
  scikit-learn's k-means++ (:func:`seeding_uniforms`), the seeding (:func:`kmeans_plusplus`), the Lloyd loop
  (:func:`lloyd`), the start of a partition (:func:`params_from_labels`), EM (:func:`em`) and the best of several
  starts (:func:`fit_components`).

The library calls them through :func:`stgmm_lib.mixture.fit_gmm`, :func:`~stgmm_lib.mixture.em_full` and
:func:`~stgmm_lib.mixture.kmeans_init` (``backend=...``), which check the arguments; the kernels take arrays as
they come.
"""

from __future__ import annotations

from .em_2d import OK, SINGULAR, SINGULAR_AT_END, UNDERFLOW, em, fit_components, kmeans_plusplus, lloyd, \
    params_from_labels, seeding_uniforms
from .jit import JIT_ENABLED, PLAIN_REASON

__all__ = ["JIT_ENABLED", "PLAIN_REASON", "OK", "SINGULAR", "SINGULAR_AT_END", "UNDERFLOW", "seeding_uniforms",
           "kmeans_plusplus", "lloyd", "params_from_labels", "em", "fit_components"]
