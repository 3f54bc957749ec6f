"""Chapter 4's skill model: PCA with Varimax, the Magnitude of Contribution (eq. 2.15), the latent GMM and
GMR of the demonstrations (thesis 4.3, Appendices B1-B3, B9), and its figures (Figures 13-17, the learning set
and the execution in PyBullet).
"""

from __future__ import annotations

from .figures import (
    figure_demonstrations,
    figure_gmr,
    figure_joint_gmm,
    figure_latent_data,
    figure_latent_gmm,
    figure_tracking_error,
    figure_variance_extracted,
)
from .latent import (
    JOINT_LABELS,
    SKILL_MODEL_FILE,
    PCAResult,
    SkillModel,
    SkillModelSettings,
    align_demonstrations,
    build_skill_model,
    criterion_sample_size,
    integrated_autocorrelation_time,
    magnitude_of_contribution,
    non_principal_joints,
    pca,
    skill_model_settings,
    table_2,
    table_b9_1,
    table_b9_2,
    trajectory_quality,
    trajectory_smoothness,
    varimax,
)

__all__ = [
    "PCAResult",
    "SkillModel",
    "pca",
    "varimax",
    "magnitude_of_contribution",
    "non_principal_joints",
    "table_2",
    "table_b9_1",
    "table_b9_2",
    "align_demonstrations",
    "build_skill_model",
    "SkillModelSettings",
    "skill_model_settings",
    "integrated_autocorrelation_time",
    "criterion_sample_size",
    "trajectory_smoothness",
    "trajectory_quality",
    "SKILL_MODEL_FILE",
    "JOINT_LABELS",
    "figure_demonstrations",
    "figure_variance_extracted",
    "figure_latent_data",
    "figure_latent_gmm",
    "figure_joint_gmm",
    "figure_gmr",
    "figure_tracking_error",
]
