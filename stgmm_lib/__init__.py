"""stgmm-kit: spatio-temporal Gaussian mixture models for movement analysis and robot skill learning.

The package's face is the ST-GMM core of thesis chapter 2 (mixtures and their fitting, Gaussian mixture regression,
KL divergences between mixtures, ellipse plots). The parts of the thesis live in subpackages, each with its own
face:

==================  ===========================================================================================
``stgmm_lib.stats``   general statistics: mixed models, ordinal regression, SPSS-style ANOVA and comparisons
``stgmm_lib.stroke``  chapter 3: G4 recordings to joint trajectories, per-subject ST-GMMs, KLD, spasticity statistics
``stgmm_lib.skill``   chapter 4's skill model: PCA, Varimax, Magnitude of Contribution, latent GMM and GMR
``stgmm_lib.robot``   the RV-2F-1D: kinematics, inverse kinematics, URDF, PyBullet execution, demonstrations
``stgmm_lib.rl``      SARSA(lambda), the adaptation task, the experiment of 4.3 and its statistics
``stgmm_lib.thesis``  the thesis's published values, its errata and the reproduction report
==================  ===========================================================================================

Running: :mod:`stgmm_lib.cache` (content-keyed cache), :mod:`stgmm_lib.workflow` (load-or-build steps of the
notebooks; the only module that uses the synthetic data generators), :mod:`stgmm_lib.notebook` (run context),
:mod:`stgmm_lib.cli` (the ``stgmm`` command), :mod:`stgmm_lib.book` (the HTML book of the executed notebooks) and
:mod:`stgmm_lib.exercises` (nbgrader-style exercises and their student version).
"""

from __future__ import annotations

from .divergence import (
    METHODS,
    MixtureStack,
    gaussian_kl,
    gaussian_kl_matrix,
    kl,
    kl_montecarlo,
    symmetric_kl,
    symmetric_kl_matrix,
    variational_kl_matrix,
)
from .gmr import conditional_components, regress
from .mixture import (
    GMM,
    EMResult,
    GMMFitResult,
    covariance_floor,
    em_full,
    find_degenerate,
    fit_gmm,
    information_criterion,
    kmeans_init,
    n_parameters,
)
from .plotting import draw_gmm_ellipses, figure_bic_sweep, figure_gmr_bands

__version__ = "0.1.0"

__all__ = [
    "GMM",
    "GMMFitResult",
    "EMResult",
    "fit_gmm",
    "em_full",
    "kmeans_init",
    "n_parameters",
    "information_criterion",
    "find_degenerate",
    "covariance_floor",
    "regress",
    "conditional_components",
    "gaussian_kl",
    "gaussian_kl_matrix",
    "kl",
    "kl_montecarlo",
    "symmetric_kl",
    "symmetric_kl_matrix",
    "variational_kl_matrix",
    "MixtureStack",
    "METHODS",
    "draw_gmm_ellipses",
    "figure_bic_sweep",
    "figure_gmr_bands",
]
