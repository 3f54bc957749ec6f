"""General statistics used by both chapters.

* linear mixed models by REML with type III F tests and Satterthwaite or Kenward-Roger denominator df
  (:mod:`.mixed`, :mod:`.kenward_roger`);
* ordinal (proportional-odds) logistic regression (:mod:`.ordinal`), with a random intercept (:mod:`.ordinal_mixed`);
* SPSS-style two-way and one-way ANOVA with type III sums of squares (:mod:`.anova`), estimated marginal means,
  Bonferroni comparisons and post hoc tests (:mod:`.comparisons`), descriptives (:mod:`.descriptives`), profile
  plots (:mod:`.profile_plot`) and SPSS's number formatting (:mod:`.spss_format`);
* the ANOVA's assumptions: Levene's test of equal error variances and residuals per cell (:mod:`.assumptions`);
* power and sample size by simulation on these models, with Monte Carlo standard errors (:mod:`.power`) and the
  designs it simulates (:mod:`.power_designs`), power curves (:mod:`.power_plot`).
"""

from __future__ import annotations

from .anova import ONE_WAY_COLUMNS, SOURCE_COLUMNS, TwoWayAnova, one_way_anova, two_way_anova
from .assumptions import LEVENE_COLUMNS, levene_test, residual_plot
from .comparisons import COMPARISON_COLUMNS, bonferroni_posthoc, emm_pairwise_comparisons, estimated_marginal_means
from .descriptives import LABEL_SEPARATOR, TOTAL_LABEL, cell_descriptives, group_descriptives
from .kenward_roger import KenwardRoger
from .mixed import DDF_METHODS, LmmFit, SingularFitWarning, fit_lmm, holm_adjust, lmm_anova
from .ordinal import MAS_GRADES, OrdinalFit, SeparationCheck, mas_to_numeric, ordinal_logit, separation_check
from .ordinal_mixed import OrdinalMixedFit, ordinal_logit_mixed
from .power import (
    POWER_COLUMNS,
    PowerResult,
    compare_power,
    level_check,
    mc_se,
    monotone_check,
    paired_t_power,
    power_summary,
    replicate_power,
    reps_for_se,
    simulate_power,
    smallest_analytic_n,
    smallest_n,
    standardized_difference,
    two_sample_power,
)
from .power_designs import LmmDesign, TwoSampleDesign, analyse_lmm, critical_slope, lmm_design
from .power_plot import plot_power_curves
from .profile_plot import profile_plot
from .spss_format import SPSS_MAX_DIGITS, format_number, format_table, round_half_up, spss_decimals

__all__ = [
    "LmmFit",
    "fit_lmm",
    "lmm_anova",
    "holm_adjust",
    "DDF_METHODS",
    "SingularFitWarning",
    "KenwardRoger",
    "OrdinalFit",
    "ordinal_logit",
    "SeparationCheck",
    "separation_check",
    "OrdinalMixedFit",
    "ordinal_logit_mixed",
    "MAS_GRADES",
    "mas_to_numeric",
    "SOURCE_COLUMNS",
    "ONE_WAY_COLUMNS",
    "TwoWayAnova",
    "two_way_anova",
    "one_way_anova",
    "LEVENE_COLUMNS",
    "levene_test",
    "residual_plot",
    "COMPARISON_COLUMNS",
    "estimated_marginal_means",
    "emm_pairwise_comparisons",
    "bonferroni_posthoc",
    "LABEL_SEPARATOR",
    "TOTAL_LABEL",
    "cell_descriptives",
    "group_descriptives",
    "profile_plot",
    "POWER_COLUMNS",
    "PowerResult",
    "mc_se",
    "reps_for_se",
    "two_sample_power",
    "paired_t_power",
    "smallest_analytic_n",
    "standardized_difference",
    "simulate_power",
    "replicate_power",
    "power_summary",
    "level_check",
    "monotone_check",
    "smallest_n",
    "compare_power",
    "LmmDesign",
    "lmm_design",
    "analyse_lmm",
    "critical_slope",
    "TwoSampleDesign",
    "plot_power_curves",
    "SPSS_MAX_DIGITS",
    "spss_decimals",
    "round_half_up",
    "format_number",
    "format_table",
]
