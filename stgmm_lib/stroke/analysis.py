"""Statistics of chapter 3 (thesis 3.6-3.7, appendices A5-A6) from KLD scores and per-trial measures.

Inputs are the nearest-neighbour KLD scores (``subject, group, joint, target, kld``; notebook 04 writes them to
``out_dir/data/ch3_kld_scores.csv``), the per-trial measures of the recordings pipeline (``ch3_trial_measures.csv``)
and the dataset's ``subjects.csv`` (``mas_biceps, mas_triceps, fma_arm56``).

All models are linear mixed models with a random intercept per subject, fitted by REML, with type III F tests
(:mod:`stgmm_lib.stats.mixed`), on one row per subject and target (the measures are averaged over the subject's
trials to that target, as in thesis 3.5):

* ``kld_EE``, ``kld_SA``, ``kld_SE``: ``kld ~ group * target`` (within-control and stroke-to-control KLD);
* ``EE FA``, ``SA FA``, ``SE FA``, ``Trunk``, ``Time``: ``measure ~ group * target``;
* ``<group>_<model>`` (one group): ``measure ~ target``, for the comparisons of targets within a group;
* ``mas_EE`` (stroke): ``kld_EE ~ (Biceps MAS + Triceps MAS) * target + time + EE final angle``;
* ``fma_EE`` (stroke): ``kld_EE ~ fma * target + time + EE final angle``;
* ``fma_SA``, ``fma_SE`` (stroke): ``kld ~ fma * target + final angle * time`` (the corresponding final angle,
  time and their interaction as covariates);

plus the ordinal logistic regression of Biceps MAS on EE final angle, time and EE KLD
(:func:`stgmm_lib.stats.ordinal.ordinal_logit`) and its variants (:func:`fit_ordinal_variants`).

The thesis leaves choices open; an :class:`AnalysisChoice` fixes them. :data:`THESIS_ANALYSIS`, the default, is the
most likely reading of the thesis:

* **MAS as a factor** (3.6: "Biceps and Triceps MAS ... as factors"; Figure 9A has a box per grade; R reads a
  column holding "1+" as text, i.e. a factor); ``mas="numeric"`` scores the grades 0, 1, 1+ = 1.5, 2 instead;
* **stroke-only models for every comparison within the stroke group** (3.6 names them for target differences;
  the groups' KLD SDs differ 10-20 times, which a pooled model ignores): Tables A5.1 and A6.1 and the stroke
  columns of A6.2 and Figure 10 come from ``stroke_<model>`` (``within="pooled"`` uses the group x target model);
* **covariates centred** at their mean over the rows of the model, so that a factor crossed with a covariate
  (target in ``fma * target``) is tested at the mean covariate, not at covariate = 0 (MAS 0 is one subject and FMA 0
  lies off the scale); the uncentred lmerTest reading is fitted alongside (:attr:`Ch3Models.uncentred`) and every
  term states what its test holds fixed (:func:`term_meaning`);
* the **refit without Subject 5** (3.7: "even when removing Subject 5, there is a significant difference ...");
* Satterthwaite df (3.6); ``ddf="kenward-roger"`` for emmeans' default.

Multiple comparisons use estimated marginal means with Holm-adjusted p-values (within each group).

Shoulder final angles (SA FA, SE FA) are in the thesis's form, 90 deg with the arm hanging
(:func:`stgmm_lib.stroke.kinematics.thesis_shoulder_angle`, derived from the pipeline's ``final_SA_deg`` and
``final_SE_deg`` by :func:`with_thesis_form`), so that Table 1 and Tables A5-A6 compare like with like; the map is
affine, so every test and every p-value is the same in both forms.
"""

from __future__ import annotations

import dataclasses
import re
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from stgmm_lib.stats.mixed import LmmFit, SingularFitWarning, fit_lmm
from stgmm_lib.stats.ordinal import OrdinalFit, SeparationWarning, mas_to_numeric, ordinal_logit
from stgmm_lib.stats.ordinal_mixed import ordinal_logit_mixed
from stgmm_lib.stroke.kinematics import thesis_shoulder_angle

__all__ = [
    "TARGETS", "TARGET_NAMES", "MEASURES", "THESIS_FORM_COLUMNS", "KLD_JOINTS", "COVARIATE_MODELS", "sig_code",
    "with_thesis_form", "subject_target_table", "AnalysisChoice", "THESIS_ANALYSIS", "Ch3Models", "fit_ch3_models",
    "fit_ordinal_variants", "ORDINAL_VARIANTS", "term_meaning", "within_group_means", "within_group_pairs",
    "table_1", "table_a5_1", "table_a5_2", "table_a6_1", "table_a6_2", "anova_table", "singular_notes",
    "ordinal_table", "group_difference",
]

TARGETS = ("NC", "FC", "FCL", "FIL")
TARGET_NAMES = {"NC": "Near center", "FC": "Far center", "FCL": "Far contralateral", "FIL": "Far ipsilateral"}
KLD_JOINTS = ("EE", "SA", "SE")
MEASURES = {  # label -> column of the per-trial measures table
    "EE FA": "final_EE_deg",
    "SA FA": "final_SA_thesis_deg",
    "SE FA": "final_SE_thesis_deg",
    "Trunk": "trunk_displacement_cm",
    "Time": "movement_time_s",
}
THESIS_FORM_COLUMNS = {"final_SA_thesis_deg": "final_SA_deg", "final_SE_thesis_deg": "final_SE_deg"}
"""Shoulder final angles in the thesis's form -> the pipeline's column they are derived from."""
COVARIATE_MODELS = ("mas_EE", "fma_EE", "fma_SA", "fma_SE")
"""The stroke-group models with covariates (thesis 3.7.1)."""

ORDINAL_PREDICTORS = ["final_EE_deg", "movement_time_s", "kld_EE"]
ORDINAL_VARIANTS = {
    "rows": "one row per subject and target (the thesis's model), model-based SEs",
    "rows, cluster-robust": "one row per subject and target, SEs robust to the clustering by subject",
    "per subject": "one row per stroke subject, measures averaged over the targets",
    "random intercept": "one row per subject and target with a random intercept per subject (as ordinal::clmm)",
}
_SUBJECT_COLUMNS = ("subject_id", "group", "mas_biceps", "mas_triceps", "fma_arm56")


def sig_code(p: float, *, empty: str = "") -> str:
    """R's significance code: ``***`` < .001, ``**`` < .01, ``*`` < .05, ``°`` < .1, else ``empty``."""
    if p is None or not np.isfinite(p):
        return empty
    for limit, code in ((0.001, "***"), (0.01, "**"), (0.05, "*"), (0.1, "°")):
        if p < limit:
            return code
    return empty


# --------------------------------------------------------------------------- inputs


def with_thesis_form(measures: pd.DataFrame) -> pd.DataFrame:
    """The per-trial measures with the shoulder final angles added in the thesis's form
    (:data:`THESIS_FORM_COLUMNS`; columns already present are kept)."""
    out = measures.copy()
    for thesis_col, kit_col in THESIS_FORM_COLUMNS.items():
        if thesis_col not in out.columns and kit_col in out.columns:
            out[thesis_col] = thesis_shoulder_angle(out[kit_col].to_numpy(float))
    return out


def subject_target_table(kld_scores: pd.DataFrame, measures: pd.DataFrame, subjects: pd.DataFrame) -> pd.DataFrame:
    """One row per subject and target: KLD scores, mean measures and clinical scores.

    Parameters
    ----------
    kld_scores : pandas.DataFrame
        ``subject, group, joint, target, kld``.
    measures : pandas.DataFrame
        Per-trial measures with the columns of :data:`MEASURES` (the thesis-form shoulder angles may instead be
        given in the pipeline's form, ``final_SA_deg`` and ``final_SE_deg``: see :func:`with_thesis_form`).
    subjects : pandas.DataFrame
        ``subject_id, group, mas_biceps, mas_triceps, fma_arm56`` (MAS as grade strings).

    Returns
    -------
    pandas.DataFrame
        ``subject, group, target`` (categorical, thesis order), ``kld_EE, kld_SA, kld_SE``, the mean of every
        measure column, ``n_trials``, ``mas_biceps``, ``mas_triceps`` (grades), ``mas_biceps_score``,
        ``mas_triceps_score`` (1+ = 1.5) and ``fma``; clinical columns are empty for controls.
    """
    measures = with_thesis_form(measures)
    for name, frame, cols in (("kld_scores", kld_scores, ("subject", "group", "joint", "target", "kld")),
                              ("measures", measures, ("subject", "group", "target", *MEASURES.values())),
                              ("subjects", subjects, _SUBJECT_COLUMNS)):
        missing = [c for c in cols if c not in frame.columns]
        if missing:
            raise ValueError(f"{name} table lacks columns {missing}")
    means = (measures.assign(subject=measures["subject"].astype(str))
             .groupby(["subject", "group", "target"], as_index=False)
             .agg(**{c: (c, "mean") for c in MEASURES.values()}, n_trials=("movement_time_s", "size")))
    kld = (kld_scores.assign(subject=kld_scores["subject"].astype(str))
           .pivot_table(index=["subject", "target"], columns="joint", values="kld").add_prefix("kld_").reset_index())
    kld.columns.name = None
    table = means.merge(kld, on=["subject", "target"], how="outer")
    subj = subjects.assign(subject=subjects["subject_id"].astype(str)).set_index("subject")
    stroke = (table["group"] == "stroke").to_numpy()
    for col in ("mas_biceps", "mas_triceps"):
        vals = subj[col].reindex(table["subject"]).astype(str).str.strip().str.replace(r"\.0$", "", regex=True)
        vals = vals.to_numpy()
        ok = stroke & ~np.isin(vals, ["", "nan", "NA", "None"])
        table[col] = np.where(ok, vals, None)
        score = np.full(len(table), np.nan)
        score[ok] = mas_to_numeric(vals[ok])
        table[f"{col}_score"] = score
    fma = pd.to_numeric(subj["fma_arm56"].reindex(table["subject"]), errors="coerce").to_numpy()
    table["fma"] = np.where(stroke, fma, np.nan)
    present = [t for t in TARGETS if t in set(table["target"])] + sorted(set(table["target"]) - set(TARGETS))
    table["target"] = pd.Categorical(table["target"], categories=present)
    return table.sort_values(["group", "subject", "target"]).reset_index(drop=True)


# --------------------------------------------------------------------------- analysis choices


@dataclass(frozen=True)
class AnalysisChoice:
    """How the chapter-3 models are run (the choices the thesis leaves open).

    Attributes
    ----------
    label : str
        Name shown in tables.
    mas : {"factor", "numeric"}
        Biceps / Triceps MAS as factors (grades) or as scores (1+ = 1.5).
    centre : bool
        Centre the covariates of the stroke-group models at their mean.
    within : {"separate", "pooled"}
        Comparisons of targets within a group from that group's own model, or from the group x target model.
    ddf : {"satterthwaite", "kenward-roger"}
        Denominator df of the F tests and of the marginal-mean comparisons.
    exclude : tuple of str
        Subjects left out of every model.
    refit_without : str or None
        Subject whose exclusion refit of the KLD group models is reported (thesis 3.7: Subject 5).
    ordinal : str
        Variant of the ordinal Biceps MAS model (:data:`ORDINAL_VARIANTS`; the thesis's: ``"rows"``).
    """

    label: str = "thesis reading"
    mas: str = "factor"
    centre: bool = True
    within: str = "separate"
    ddf: str = "satterthwaite"
    exclude: tuple = ()
    refit_without: str | None = "S05"
    ordinal: str = "rows"

    def __post_init__(self):
        if self.mas not in ("factor", "numeric"):
            raise ValueError(f"mas must be 'factor' or 'numeric', got {self.mas!r}")
        if self.within not in ("separate", "pooled"):
            raise ValueError(f"within must be 'separate' or 'pooled', got {self.within!r}")
        if self.ddf not in ("satterthwaite", "kenward-roger"):
            raise ValueError(f"ddf must be 'satterthwaite' or 'kenward-roger', got {self.ddf!r}")
        if self.ordinal not in ORDINAL_VARIANTS:
            raise ValueError(f"ordinal must be one of {list(ORDINAL_VARIANTS)}, got {self.ordinal!r}")

    def replace(self, **changes) -> AnalysisChoice:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


THESIS_ANALYSIS = AnalysisChoice()
"""MAS as factor, stroke-only models within the stroke group, centred covariates, Satterthwaite, Subject 5 refit."""


def _mas_terms(choice: AnalysisChoice) -> tuple[str, str]:
    if choice.mas == "factor":
        return "mas_biceps", "mas_triceps"
    return "mas_biceps_score", "mas_triceps_score"


def model_specs(choice: AnalysisChoice = THESIS_ANALYSIS) -> dict[str, tuple[str, str | None, tuple]]:
    """Model name -> (formula, group subset or None, covariates to centre when ``choice.centre``)."""
    specs = {f"kld_{j}": (f"kld_{j} ~ group * target", None, ()) for j in KLD_JOINTS}
    for label, col in MEASURES.items():
        specs[label] = (f"{col} ~ group * target", None, ())
    for group in ("stroke", "control"):
        for j in KLD_JOINTS:
            specs[f"{group}_kld_{j}"] = (f"kld_{j} ~ target", group, ())
        for label, col in MEASURES.items():
            specs[f"{group}_{label}"] = (f"{col} ~ target", group, ())
    biceps, triceps = _mas_terms(choice)
    mas_centred = () if choice.mas == "factor" else (biceps, triceps)
    specs["mas_EE"] = (f"kld_EE ~ ({biceps} + {triceps}) * target + movement_time_s + final_EE_deg", "stroke",
                       (*mas_centred, "movement_time_s", "final_EE_deg"))
    specs["fma_EE"] = ("kld_EE ~ fma * target + movement_time_s + final_EE_deg", "stroke",
                       ("fma", "movement_time_s", "final_EE_deg"))
    for j in ("SA", "SE"):
        angle = MEASURES[f"{j} FA"]
        specs[f"fma_{j}"] = (f"kld_{j} ~ fma * target + {angle} * movement_time_s", "stroke",
                             ("fma", angle, "movement_time_s"))
    return specs


# --------------------------------------------------------------------------- models


@dataclass
class Ch3Models:
    """The fitted chapter-3 models under one :class:`AnalysisChoice`.

    Attributes
    ----------
    fits : dict
        Model name -> :class:`~stgmm_lib.stats.mixed.LmmFit` (names in the module docstring).
    formulas : dict
        Model name -> formula.
    choice : AnalysisChoice
    centred : dict
        Model name -> {covariate: mean subtracted} for the models fitted with centred covariates.
    uncentred : dict
        Covariate model name -> the same model with the covariates as measured (the uncentred lmerTest reading).
    without : dict
        KLD group x target model name -> its refit without ``choice.refit_without``.
    ordinal : OrdinalFit, OrdinalMixedFit or None
        Biceps MAS ordinal model in the choice's variant (default: one row per subject and target, the thesis's).
    ordinal_variants : dict
        Variant name (:data:`ORDINAL_VARIANTS`) -> fit: the choice's variant, or all of them when requested.
    failed : dict
        Model name -> reason, for models that could not be fitted.
    """

    fits: dict = field(default_factory=dict)
    formulas: dict = field(default_factory=dict)
    choice: AnalysisChoice = THESIS_ANALYSIS
    centred: dict = field(default_factory=dict)
    uncentred: dict = field(default_factory=dict)
    without: dict = field(default_factory=dict)
    ordinal: OrdinalFit | None = None
    ordinal_variants: dict = field(default_factory=dict)
    failed: dict = field(default_factory=dict)
    _anova_cache: dict = field(default_factory=dict, repr=False)

    def anova(self, name: str, *, source: str = "fits") -> pd.DataFrame:
        """Type III table (``term, num_df, den_df, F, p``) of one model, with the choice's df method.

        ``source`` is ``"fits"``, ``"uncentred"`` or ``"without"``.
        """
        key = (source, name)
        if key not in self._anova_cache:
            self._anova_cache[key] = getattr(self, source)[name].anova(ddf=self.choice.ddf)
        return self._anova_cache[key]

    def p(self, name: str, term: str, *, source: str = "fits") -> float:
        """p-value of one term of one model (NaN if the model or term is missing)."""
        if name not in getattr(self, source):
            return float("nan")
        table = self.anova(name, source=source).set_index("term")
        return float(table.loc[term, "p"]) if term in table.index else float("nan")

    def singular(self, name: str) -> bool:
        """Whether a fitted model is singular (False when it is missing)."""
        return bool(name in self.fits and self.fits[name].singular)


def _centre(data: pd.DataFrame, formula: str, cols: tuple) -> tuple[pd.DataFrame, dict]:
    """Subtract from each covariate its mean over the complete rows of the model."""
    used = [c for c in data.columns if c in set(re.findall(r"\w+", formula))]
    complete = data[used].notna().all(axis=1)
    out = data.copy()
    means = {}
    for col in cols:
        means[col] = float(out.loc[complete, col].mean())
        out[col] = out[col] - means[col]
    return out, means


def _fit(data: pd.DataFrame, formula: str) -> LmmFit:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularFitWarning)  # recorded on the fit and shown in the tables
        return fit_lmm(data, formula, "subject")


def fit_ch3_models(table: pd.DataFrame, choice: AnalysisChoice = THESIS_ANALYSIS, *,
                   ordinal_variants: bool = False) -> Ch3Models:
    """Fit every chapter-3 model to the subject x target table.

    Parameters
    ----------
    table : pandas.DataFrame
        Output of :func:`subject_target_table`.
    choice : AnalysisChoice
        How the models are run (default: :data:`THESIS_ANALYSIS`).
    ordinal_variants : bool
        Fit all variants of the ordinal model (:func:`fit_ordinal_variants`; the random-intercept one takes a few
        seconds), not only the choice's.

    Returns
    -------
    Ch3Models
        Models that cannot be fitted (e.g. a clinical score missing) are listed in ``failed``.
    """
    out = Ch3Models(choice=choice)
    data = table[~table["subject"].isin(choice.exclude)]
    for name, (formula, subset, covariates) in model_specs(choice).items():
        rows = data if subset is None else data[data["group"] == subset]
        out.formulas[name] = formula
        try:
            if covariates and choice.centre:
                centred, means = _centre(rows, formula, covariates)
                out.fits[name] = _fit(centred, formula)
                out.centred[name] = means
                out.uncentred[name] = _fit(rows, formula)
            else:
                out.fits[name] = _fit(rows, formula)
        except (ValueError, np.linalg.LinAlgError) as err:
            out.failed[name] = str(err)
    if choice.refit_without is not None and choice.refit_without in set(data["subject"]):
        for j in KLD_JOINTS:
            try:
                out.without[f"kld_{j}"] = _fit(data[data["subject"] != choice.refit_without], out.formulas[f"kld_{j}"])
            except (ValueError, np.linalg.LinAlgError) as err:
                out.failed[f"kld_{j} without {choice.refit_without}"] = str(err)
    variants, failures = fit_ordinal_variants(data, which=None if ordinal_variants else (choice.ordinal,))
    out.ordinal = variants.get(choice.ordinal)
    out.ordinal_variants = variants
    out.failed.update(failures)
    return out


def fit_ordinal_variants(table: pd.DataFrame, *, which: tuple | None = None) -> tuple[dict, dict]:
    """The ordinal model of Biceps MAS on EE final angle, time and EE KLD, in the variants of :data:`ORDINAL_VARIANTS`.

    Parameters
    ----------
    table : pandas.DataFrame
        Output of :func:`subject_target_table` (controls are ignored).
    which : tuple of str, optional
        Variants to fit (default: all).

    Returns
    -------
    fits, failed : dict, dict
        Variant -> :class:`~stgmm_lib.stats.ordinal.OrdinalFit` (or
        :class:`~stgmm_lib.stats.ordinal_mixed.OrdinalMixedFit` for ``"random intercept"``); variant -> reason.
        Failure keys are ``"ordinal_mas"`` for the thesis's model and ``"ordinal_mas (<variant>)"`` for the others.
    """
    which = tuple(ORDINAL_VARIANTS) if which is None else which
    stroke = table[table["group"] == "stroke"].dropna(subset=["mas_biceps", *ORDINAL_PREDICTORS])
    fits, failed = {}, {}
    if stroke["mas_biceps"].nunique() < 2:
        for v in which:
            failed["ordinal_mas" if v == "rows" else f"ordinal_mas ({v})"] = \
                "fewer than two Biceps MAS grades among the stroke subjects"
        return fits, failed
    per_subject = (stroke.groupby("subject", as_index=False)
                   .agg(mas_biceps=("mas_biceps", "first"), **{c: (c, "mean") for c in ORDINAL_PREDICTORS}))
    makers = {
        "rows": lambda: ordinal_logit(stroke, "mas_biceps", ORDINAL_PREDICTORS),
        "rows, cluster-robust": lambda: ordinal_logit(stroke, "mas_biceps", ORDINAL_PREDICTORS, cluster="subject"),
        "per subject": lambda: ordinal_logit(per_subject, "mas_biceps", ORDINAL_PREDICTORS),
        "random intercept": lambda: ordinal_logit_mixed(stroke, "mas_biceps", ORDINAL_PREDICTORS, "subject"),
    }
    for v in which:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SeparationWarning)  # recorded on the fit and shown in the tables
                fits[v] = makers[v]()
        except (ValueError, np.linalg.LinAlgError) as err:
            failed["ordinal_mas" if v == "rows" else f"ordinal_mas ({v})"] = str(err)
    return fits, failed


# --------------------------------------------------------------------------- what the tests mean


_VARIABLE_NAMES = {"movement_time_s": "time", "final_EE_deg": "EE FA", "final_SA_deg": "SA FA",
                   "final_SE_deg": "SE FA", "final_SA_thesis_deg": "SA FA", "final_SE_thesis_deg": "SE FA",
                   "fma": "FMA", "mas_biceps": "Biceps MAS", "mas_triceps": "Triceps MAS",
                   "mas_biceps_score": "Biceps MAS", "mas_triceps_score": "Triceps MAS"}


def term_meaning(fit: LmmFit, term: str, centred: dict | None = None) -> str:
    """What the type III test of one term holds fixed, in words (e.g. ``"at FMA = 0"``).

    Parameters
    ----------
    fit : LmmFit
    term : str
        Term label.
    centred : dict, optional
        Covariate -> mean subtracted before the fit (:attr:`Ch3Models.centred`).

    Returns
    -------
    str
        '' when the term holds nothing fixed.
    """
    centred = centred or {}
    averaged, held = fit.term_conditions(term)
    parts = []
    for v in held:
        name = _VARIABLE_NAMES.get(v, v)
        parts.append(f"at mean {name} ({centred[v]:.3g})" if v in centred else f"at {name} = 0")
    if averaged:
        parts.append("averaged over " + ", ".join(_VARIABLE_NAMES.get(v, v) for v in averaged))
    return "; ".join(parts)


def anova_table(models: Ch3Models) -> pd.DataFrame:
    """All type III tables stacked, with what each test means and the uncentred reading beside it.

    Returns
    -------
    pandas.DataFrame
        Index ``model | term``; ``formula, num_df, den_df, F, p, sig, tested`` (what the test holds fixed),
        ``F uncentred, p uncentred, tested uncentred`` (covariate models fitted with centred covariates) and
        ``singular`` (True for a fit with subject SD 0; see :func:`singular_notes`).
    """
    rows = []
    for name, fit in models.fits.items():
        plain = models.uncentred.get(name)
        other = models.anova(name, source="uncentred").set_index("term") if plain is not None else None
        for r in models.anova(name).itertuples(index=False):
            row = {"row": f"{name} | {r.term}", "formula": models.formulas[name], "num_df": r.num_df,
                   "den_df": r.den_df, "F": r.F, "p": r.p, "sig": sig_code(r.p, empty="ns"),
                   "tested": term_meaning(fit, r.term, models.centred.get(name)),
                   "F uncentred": np.nan, "p uncentred": np.nan, "tested uncentred": "", "singular": fit.singular}
            if other is not None:
                row.update({"F uncentred": other.loc[r.term, "F"], "p uncentred": other.loc[r.term, "p"],
                            "tested uncentred": term_meaning(plain, r.term)})
            rows.append(row)
    return pd.DataFrame(rows).set_index("row")


def singular_notes(models: Ch3Models) -> list[str]:
    """One line per singular model: its name and the effective-sample-size warning."""
    return [f"{name}: {fit.singular_message}" for name, fit in models.fits.items() if fit.singular]


# --------------------------------------------------------------------------- comparisons within a group


def _within_fit(models: Ch3Models, name: str, group: str) -> tuple[LmmFit | None, bool]:
    """The model for comparisons of targets within ``group``: its own (separate) or the pooled one."""
    if models.choice.within == "separate":
        return models.fits.get(f"{group}_{name}"), False
    return models.fits.get(name), True


def within_group_means(models: Ch3Models, name: str, group: str) -> pd.DataFrame | None:
    """Marginal means per target within one group (``target, estimate, se, df, lower, upper``), or None."""
    fit, pooled = _within_fit(models, name, group)
    if fit is None:
        return None
    if pooled:
        e = fit.emmeans(["group", "target"], ddf=models.choice.ddf)
        return e[e["group"] == group].drop(columns="group").reset_index(drop=True)
    return fit.emmeans("target", ddf=models.choice.ddf)


def within_group_pairs(models: Ch3Models, name: str, group: str) -> pd.DataFrame | None:
    """Holm-adjusted pairwise target differences within one group (as :meth:`LmmFit.pairwise`), or None."""
    fit, pooled = _within_fit(models, name, group)
    if fit is None:
        return None
    if pooled:
        pairs = fit.pairwise("target", by="group", ddf=models.choice.ddf)
        return pairs[pairs["group"] == group].drop(columns="group").reset_index(drop=True)
    return fit.pairwise("target", ddf=models.choice.ddf)


def pair(pairs: pd.DataFrame | None, a: str, b: str) -> tuple[float, float]:
    """(estimate a - b, Holm p) from a pairwise table, whatever the order of the pair in it."""
    if pairs is None:
        return np.nan, np.nan
    hit = pairs[(pairs["level_1"] == a) & (pairs["level_2"] == b)]
    if len(hit):
        return float(hit["estimate"].iloc[0]), float(hit["p_adj"].iloc[0])
    hit = pairs[(pairs["level_1"] == b) & (pairs["level_2"] == a)]
    if len(hit):
        return -float(hit["estimate"].iloc[0]), float(hit["p_adj"].iloc[0])
    return np.nan, np.nan


# --------------------------------------------------------------------------- tables


def _row_label(measure: str) -> str:
    return f"{measure} KLD" if measure in KLD_JOINTS else measure


def _column(measure: str) -> str:
    return f"kld_{measure}" if measure in KLD_JOINTS else MEASURES[measure]


def model_name(measure: str) -> str:
    """Model name of a measure label (``"EE"`` -> ``"kld_EE"``, ``"EE FA"`` -> ``"EE FA"``)."""
    return f"kld_{measure}" if measure in KLD_JOINTS else measure


def table_1(table: pd.DataFrame, models: Ch3Models) -> pd.DataFrame:
    """Table 1: mean (SD) over subjects per group and target, with the group-effect significance.

    Rows ``Stroke | <measure>`` and ``Control | <measure>`` for EE/SA/SE KLD, EE/SA/SE final angle (deg),
    time (s) and trunk displacement (cm); columns ``<target name> mean`` and ``<target name> SD``, then
    ``group p`` and ``group sig`` (main effect of group in the measure's group x target model, printed on the
    stroke rows as in the thesis).
    """
    measures = [*KLD_JOINTS, "EE FA", "SA FA", "SE FA", "Time", "Trunk"]
    table = table[~table["subject"].isin(models.choice.exclude)]
    rows = {}
    for group, label in (("stroke", "Stroke"), ("control", "Control")):
        sub = table[table["group"] == group]
        for m in measures:
            col = _column(m)
            row = {}
            for t in TARGETS:
                vals = sub.loc[sub["target"] == t, col].dropna()
                row[f"{TARGET_NAMES[t]} mean"] = float(vals.mean()) if len(vals) else np.nan
                row[f"{TARGET_NAMES[t]} SD"] = float(vals.std(ddof=1)) if len(vals) > 1 else np.nan
            p = models.p(model_name(m), "group")
            row["group p"] = p if group == "stroke" else np.nan
            row["group sig"] = sig_code(p, empty="ns") if group == "stroke" else ""
            rows[f"{label} | {_row_label(m)}"] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def table_a5_1(models: Ch3Models) -> pd.DataFrame:
    """Table A5.1: stroke-group marginal means at NC and FC and the Holm-adjusted NC - FC comparison.

    From the stroke-only models (``within="separate"``) or the group x target models (``"pooled"``); Holm over
    the six target pairs within the stroke group.
    """
    rows = {}
    for m in ("EE FA", "SA FA", "SE FA", *KLD_JOINTS):
        emm = within_group_means(models, model_name(m), "stroke")
        if emm is None:
            continue
        emm = emm.set_index("target")["estimate"]
        diff, p = pair(within_group_pairs(models, model_name(m), "stroke"), "NC", "FC")
        rows[_row_label(m)] = {"NC": emm.get("NC", np.nan), "FC": emm.get("FC", np.nan), "NC - FC": diff,
                               "NC-FC p": p, "NC-FC sig": sig_code(p, empty="ns")}
    return pd.DataFrame.from_dict(rows, orient="index")


def table_a5_2(models: Ch3Models) -> pd.DataFrame:
    """Table A5.2: control minus stroke differences of EE final angle and time at the centre targets.

    Pairwise comparisons of the group x target marginal means (a comparison between the groups needs the pooled
    model), Holm over all pairs of the eight cells.
    """
    rows = {}
    cells = [("NC", "NC"), ("NC", "FC"), ("FC", "NC"), ("FC", "FC")]
    for m in ("EE FA", "Time"):
        if m not in models.fits:
            continue
        pairs = models.fits[m].pairwise(["group", "target"], ddf=models.choice.ddf)
        row = {}
        for tc, ts in cells:
            diff, p = pair(pairs, f"control | {tc}", f"stroke | {ts}")
            key = f"{tc} Control - {ts} Stroke"
            row[key] = diff
            row[f"{key} sig"] = sig_code(p, empty="ns")
        rows[m] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def table_a6_1(models: Ch3Models) -> pd.DataFrame:
    """Table A6.1: stroke KLD marginal means at the far targets, FCL and FIL vs FC, FCL - FIL (Holm).

    From the stroke-only KLD models (or the pooled ones, ``within="pooled"``).
    """
    rows = {}
    for j in KLD_JOINTS:
        emm = within_group_means(models, f"kld_{j}", "stroke")
        if emm is None:
            continue
        emm = emm.set_index("target")["estimate"]
        pairs = within_group_pairs(models, f"kld_{j}", "stroke")
        row = {"FC": emm.get("FC", np.nan), "FCL": emm.get("FCL", np.nan), "FIL": emm.get("FIL", np.nan)}
        for t in ("FCL", "FIL"):
            row[f"{t} vs FC sig"] = sig_code(pair(pairs, t, "FC")[1], empty="ns")
        diff, p = pair(pairs, "FCL", "FIL")
        row["FCL - FIL"] = diff
        row["FCL - FIL sig"] = sig_code(p, empty="ns")
        rows[f"{j} KLD"] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def table_a6_2(models: Ch3Models) -> pd.DataFrame:
    """Table A6.2: per-group marginal means at the far targets, FCL and FIL vs FC within each group (Holm).

    From each group's own model (or the pooled ones, ``within="pooled"``).
    """
    rows = {}
    for m in ("EE FA", "SA FA", "SE FA", "Time"):
        row = {}
        for group, label in (("control", "Control"), ("stroke", "Stroke")):
            emm = within_group_means(models, m, group)
            if emm is None:
                continue
            emm = emm.set_index("target")["estimate"]
            pairs = within_group_pairs(models, m, group)
            for t in ("FC", "FCL", "FIL"):
                row[f"{label} {t}"] = emm.get(t, np.nan)
            for t in ("FCL", "FIL"):
                row[f"{label} {t} sig"] = sig_code(pair(pairs, t, "FC")[1], empty="ns")
        if row:
            rows[m] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def ordinal_table(models: Ch3Models) -> pd.DataFrame:
    """The ordinal model's slopes in every fitted variant, with what the fit rests on.

    Returns
    -------
    pandas.DataFrame
        Index ``variant | term``; ``n_obs, n_clusters, estimate, se, z, p, sig, trusted, issue, note``: ``issue``
        is ``separation``, ``near-separation`` or ``not estimable`` (a random intercept whose subject SD runs off
        or whose Hessian is singular), '' for a trusted fit; ``note`` says why in full.
    """
    rows = []
    for variant, fit in models.ordinal_variants.items():
        check = fit.separation
        issues = [k for k, bad in (("not estimable", not getattr(fit, "estimable", True)),
                                   ("separation", check.separated),
                                   ("near-separation", bool(check.steep_terms))) if bad]
        notes = [getattr(fit, "message", ""), check.message]
        note = "; ".join(dict.fromkeys(n for n in notes if n))  # (the mixed fit's message may repeat the check's)
        n_clusters = fit.n_groups if hasattr(fit, "n_groups") else fit.n_clusters
        for r in fit.coefficients.itertuples(index=False):
            rows.append({"row": f"{variant} | {r.term}", "n_obs": fit.n_obs, "n_clusters": n_clusters,
                         "estimate": r.estimate, "se": r.se, "z": r.z, "p": r.p, "sig": sig_code(r.p, empty="ns"),
                         "trusted": not issues, "issue": ", ".join(issues), "note": note})
    return pd.DataFrame(rows).set_index("row") if rows else pd.DataFrame()


# --------------------------------------------------------------------------- findings


def group_difference(models: Ch3Models, name: str, *, source: str = "fits") -> tuple[float, float]:
    """Estimated stroke - control difference (marginal over targets) and the group-effect p-value."""
    fit = getattr(models, source)[name]
    emm = fit.emmeans("group", ddf=models.choice.ddf).set_index("group")["estimate"]
    return float(emm["stroke"] - emm["control"]), models.p(name, "group", source=source)
