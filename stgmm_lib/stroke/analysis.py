"""Statistics of chapter 3 (thesis 3.6-3.7, appendices A5-A6) from KLD scores and per-trial measures.

Inputs are the nearest-neighbour KLD scores (``subject, group, joint, target, kld``; notebook 04 writes them to
``out_dir/data/ch3_kld_scores.csv``), the per-trial measures of the recordings pipeline (``ch3_trial_measures.csv``)
and the dataset's ``subjects.csv`` (``mas_biceps, mas_triceps, fma_arm56``).

All models are linear mixed models with a random intercept per subject, fitted by REML, with type III F tests
and Satterthwaite denominator df (:mod:`stgmm_lib.stats.mixed`), on one row per subject and target (the
measures are averaged over the subject's trials to that target, as in thesis 3.5):

* ``kld_EE``, ``kld_SA``, ``kld_SE``: ``kld ~ group * target`` (within-control and stroke-to-control KLD);
* ``EE FA``, ``SA FA``, ``SE FA``, ``Trunk``, ``Time``: ``measure ~ group * target``;
* ``mas_EE`` (stroke): ``kld_EE ~ (mas_biceps + mas_triceps) * target + time + EE final angle``;
* ``fma_EE`` (stroke): ``kld_EE ~ fma * target + time + EE final angle``;
* ``fma_SA``, ``fma_SE`` (stroke): ``kld ~ fma * target + final angle * time`` (the corresponding final angle,
  time and their interaction as covariates);
* ``stroke_kld_EE/SA/SE`` (stroke): ``kld ~ target``;

plus the ordinal logistic regression of Biceps MAS on EE final angle, time and EE KLD
(:func:`stgmm_lib.stats.ordinal.ordinal_logit`). MAS grades enter the mixed models as scores
(0, 1, 1+ = 1.5, 2, ...), not as factors: with 16 subjects, one of them at grade 0, a factor coding
would leave MAS x target cells with a single subject.

Multiple comparisons use estimated marginal means with Holm-adjusted p-values.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from stgmm_lib.stats.mixed import LmmFit, fit_lmm
from stgmm_lib.stats.ordinal import OrdinalFit, mas_to_numeric, ordinal_logit

__all__ = [
    "TARGETS", "TARGET_NAMES", "MEASURES", "KLD_JOINTS", "sig_code", "subject_target_table", "Ch3Models", "fit_ch3_models",
    "table_1", "table_a5_1", "table_a5_2", "table_a6_1", "table_a6_2", "anova_table", "findings",
]

TARGETS = ("NC", "FC", "FCL", "FIL")
TARGET_NAMES = {"NC": "Near center", "FC": "Far center", "FCL": "Far contralateral", "FIL": "Far ipsilateral"}
KLD_JOINTS = ("EE", "SA", "SE")
MEASURES = {  # label -> column of the per-trial measures table
    "EE FA": "final_EE_deg",
    "SA FA": "final_SA_deg",
    "SE FA": "final_SE_deg",
    "Trunk": "trunk_displacement_cm",
    "Time": "movement_time_s",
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


def subject_target_table(kld_scores: pd.DataFrame, measures: pd.DataFrame, subjects: pd.DataFrame) -> pd.DataFrame:
    """One row per subject and target: KLD scores, mean measures and clinical scores.

    Parameters
    ----------
    kld_scores : pandas.DataFrame
        ``subject, group, joint, target, kld``.
    measures : pandas.DataFrame
        Per-trial measures with the columns of :data:`MEASURES`.
    subjects : pandas.DataFrame
        ``subject_id, group, mas_biceps, mas_triceps, fma_arm56`` (MAS as grade strings).

    Returns
    -------
    pandas.DataFrame
        ``subject, group, target`` (categorical, thesis order), ``kld_EE, kld_SA, kld_SE``, the mean of every
        measure column, ``n_trials``, ``mas_biceps`` (grade), ``mas_biceps_score``, ``mas_triceps_score``, ``fma``.
    """
    for name, table, cols in (("kld_scores", kld_scores, ("subject", "group", "joint", "target", "kld")),
                              ("measures", measures, ("subject", "group", "target", *MEASURES.values())),
                              ("subjects", subjects, _SUBJECT_COLUMNS)):
        missing = [c for c in cols if c not in table.columns]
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
    stroke = table["group"] == "stroke"
    grades = subj["mas_biceps"].reindex(table["subject"]).to_numpy()
    table["mas_biceps"] = np.where(stroke, grades, None)
    for col in ("mas_biceps", "mas_triceps"):
        vals = subj[col].reindex(table["subject"]).astype(str).str.strip().to_numpy()
        score = np.full(len(table), np.nan)
        ok = stroke.to_numpy() & ~np.isin(vals, ["", "nan", "NA", "None"])
        score[ok] = mas_to_numeric(vals[ok])
        table[f"{col}_score"] = score
    fma = pd.to_numeric(subj["fma_arm56"].reindex(table["subject"]), errors="coerce").to_numpy()
    table["fma"] = np.where(stroke, fma, np.nan)
    present = [t for t in TARGETS if t in set(table["target"])] + sorted(set(table["target"]) - set(TARGETS))
    table["target"] = pd.Categorical(table["target"], categories=present)
    return table.sort_values(["group", "subject", "target"]).reset_index(drop=True)


# --------------------------------------------------------------------------- models


@dataclass
class Ch3Models:
    """The fitted chapter-3 models.

    Attributes
    ----------
    fits : dict
        Model name -> :class:`~stgmm_lib.stats.mixed.LmmFit` (names in the module docstring).
    formulas : dict
        Model name -> formula.
    ordinal : OrdinalFit or None
        Biceps MAS ordinal model (None when fewer than two MAS grades are present).
    failed : dict
        Model name -> reason, for models that could not be fitted.
    """

    fits: dict = field(default_factory=dict)
    formulas: dict = field(default_factory=dict)
    ordinal: OrdinalFit | None = None
    failed: dict = field(default_factory=dict)

    def anova(self, name: str) -> pd.DataFrame:
        """Type III table (``term, num_df, den_df, F, p``) of one model."""
        return self.fits[name].anova()

    def p(self, name: str, term: str) -> float:
        """p-value of one term of one model (NaN if the model is missing)."""
        if name not in self.fits:
            return float("nan")
        table = self.anova(name).set_index("term")
        return float(table.loc[term, "p"]) if term in table.index else float("nan")


def _model_specs() -> dict:
    specs = {f"kld_{j}": (f"kld_{j} ~ group * target", None) for j in KLD_JOINTS}
    for label, col in MEASURES.items():
        specs[label] = (f"{col} ~ group * target", None)
    specs["mas_EE"] = ("kld_EE ~ (mas_biceps_score + mas_triceps_score) * target + movement_time_s + final_EE_deg",
                       "stroke")
    specs["fma_EE"] = ("kld_EE ~ fma * target + movement_time_s + final_EE_deg", "stroke")
    for j in ("SA", "SE"):
        specs[f"fma_{j}"] = (f"kld_{j} ~ fma * target + final_{j}_deg * movement_time_s", "stroke")
    for j in KLD_JOINTS:
        specs[f"stroke_kld_{j}"] = (f"kld_{j} ~ target", "stroke")
    return specs


def fit_ch3_models(table: pd.DataFrame) -> Ch3Models:
    """Fit every chapter-3 model to the subject x target table.

    Parameters
    ----------
    table : pandas.DataFrame
        Output of :func:`subject_target_table`.

    Returns
    -------
    Ch3Models
        Models that cannot be fitted (e.g. a clinical score missing) are listed in ``failed``.
    """
    out = Ch3Models()
    for name, (formula, subset) in _model_specs().items():
        data = table if subset is None else table[table["group"] == subset]
        out.formulas[name] = formula
        try:
            out.fits[name] = fit_lmm(data, formula, "subject")
        except (ValueError, np.linalg.LinAlgError) as err:
            out.failed[name] = str(err)
    stroke = table[(table["group"] == "stroke")].dropna(subset=["mas_biceps", "final_EE_deg", "movement_time_s",
                                                                 "kld_EE"])
    if stroke["mas_biceps"].nunique() >= 2:
        try:
            out.ordinal = ordinal_logit(stroke, "mas_biceps", ["final_EE_deg", "movement_time_s", "kld_EE"])
        except ValueError as err:
            out.failed["ordinal_mas"] = str(err)
    else:
        out.failed["ordinal_mas"] = "fewer than two Biceps MAS grades among the stroke subjects"
    return out


def anova_table(models: Ch3Models) -> pd.DataFrame:
    """All type III tables stacked: index ``model | term``; ``formula, num_df, den_df, F, p, sig``."""
    rows = []
    for name, fit in models.fits.items():
        for r in fit.anova().itertuples(index=False):
            rows.append({"row": f"{name} | {r.term}", "formula": models.formulas[name], "num_df": r.num_df,
                         "den_df": r.den_df, "F": r.F, "p": r.p, "sig": sig_code(r.p, empty="ns")})
    return pd.DataFrame(rows).set_index("row")


# --------------------------------------------------------------------------- tables


def _row_label(measure: str) -> str:
    return f"{measure} KLD" if measure in KLD_JOINTS else measure


def _column(measure: str) -> str:
    return f"kld_{measure}" if measure in KLD_JOINTS else MEASURES[measure]


def _model_name(measure: str) -> str:
    return f"kld_{measure}" if measure in KLD_JOINTS else measure


def table_1(table: pd.DataFrame, models: Ch3Models) -> pd.DataFrame:
    """Table 1: mean (SD) over subjects per group and target, with the group-effect significance.

    Rows ``Stroke | <measure>`` and ``Control | <measure>`` for EE/SA/SE KLD, EE/SA/SE final angle (deg),
    time (s) and trunk displacement (cm); columns ``<target name> mean`` and ``<target name> SD``, then
    ``group p`` and ``group sig`` (main effect of group in the measure's group x target model, printed on the
    stroke rows as in the thesis).
    """
    measures = [*KLD_JOINTS, "EE FA", "SA FA", "SE FA", "Time", "Trunk"]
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
            p = models.p(_model_name(m), "group")
            row["group p"] = p if group == "stroke" else np.nan
            row["group sig"] = sig_code(p, empty="ns") if group == "stroke" else ""
            rows[f"{label} | {_row_label(m)}"] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def _emm(fit: LmmFit, group: str | None = None) -> pd.Series:
    if group is None:
        e = fit.emmeans("target")
        return e.set_index("target")["estimate"]
    e = fit.emmeans(["group", "target"])
    return e[e["group"] == group].set_index("target")["estimate"]


def _pair(pairs: pd.DataFrame, a: str, b: str, by: str | None = None, level: str | None = None) -> tuple[float, float]:
    """(estimate a - b, Holm p) from a pairwise table, whatever the order of the pair in it."""
    sel = pairs if by is None else pairs[pairs[by] == level]
    hit = sel[(sel["level_1"] == a) & (sel["level_2"] == b)]
    if len(hit):
        return float(hit["estimate"].iloc[0]), float(hit["p_adj"].iloc[0])
    hit = sel[(sel["level_1"] == b) & (sel["level_2"] == a)]
    if len(hit):
        return -float(hit["estimate"].iloc[0]), float(hit["p_adj"].iloc[0])
    return np.nan, np.nan


def table_a5_1(models: Ch3Models) -> pd.DataFrame:
    """Table A5.1: stroke-group marginal means at NC and FC and the Holm-adjusted NC - FC comparison.

    From the group x target models; Holm over the six target pairs within the stroke group.
    """
    rows = {}
    for m in ("EE FA", "SA FA", "SE FA", *KLD_JOINTS):
        name = _model_name(m)
        if name not in models.fits:
            continue
        fit = models.fits[name]
        emm = _emm(fit, "stroke")
        diff, p = _pair(fit.pairwise("target", by="group"), "NC", "FC", "group", "stroke")
        rows[_row_label(m)] = {"NC": emm.get("NC", np.nan), "FC": emm.get("FC", np.nan), "NC - FC": diff,
                               "NC-FC p": p, "NC-FC sig": sig_code(p, empty="ns")}
    return pd.DataFrame.from_dict(rows, orient="index")


def table_a5_2(models: Ch3Models) -> pd.DataFrame:
    """Table A5.2: control minus stroke differences of EE final angle and time at the centre targets.

    Pairwise comparisons of the group x target marginal means, Holm over all pairs of the eight cells.
    """
    rows = {}
    cells = [("NC", "NC"), ("NC", "FC"), ("FC", "NC"), ("FC", "FC")]
    for m in ("EE FA", "Time"):
        if m not in models.fits:
            continue
        pairs = models.fits[m].pairwise(["group", "target"])
        row = {}
        for tc, ts in cells:
            diff, p = _pair(pairs, f"control | {tc}", f"stroke | {ts}")
            key = f"{tc} Control - {ts} Stroke"
            row[key] = diff
            row[f"{key} sig"] = sig_code(p, empty="ns")
        rows[m] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def table_a6_1(models: Ch3Models) -> pd.DataFrame:
    """Table A6.1: stroke-only KLD-by-target marginal means at the far targets, FCL and FIL vs FC, FCL - FIL.

    From the ``stroke_kld_*`` models; Holm over the six target pairs.
    """
    rows = {}
    for j in KLD_JOINTS:
        name = f"stroke_kld_{j}"
        if name not in models.fits:
            continue
        fit = models.fits[name]
        emm = _emm(fit)
        pairs = fit.pairwise("target")
        row = {"FC": emm.get("FC", np.nan), "FCL": emm.get("FCL", np.nan), "FIL": emm.get("FIL", np.nan)}
        for t in ("FCL", "FIL"):
            row[f"{t} vs FC sig"] = sig_code(_pair(pairs, t, "FC")[1], empty="ns")
        diff, p = _pair(pairs, "FCL", "FIL")
        row["FCL - FIL"] = diff
        row["FCL - FIL sig"] = sig_code(p, empty="ns")
        rows[f"{j} KLD"] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def table_a6_2(models: Ch3Models) -> pd.DataFrame:
    """Table A6.2: per-group marginal means at the far targets, FCL and FIL vs FC within each group.

    From the group x target models of the final angles and time; Holm over the six target pairs per group.
    """
    rows = {}
    for m in ("EE FA", "SA FA", "SE FA", "Time"):
        if m not in models.fits:
            continue
        fit = models.fits[m]
        pairs = fit.pairwise("target", by="group")
        row = {}
        for group, label in (("control", "Control"), ("stroke", "Stroke")):
            emm = _emm(fit, group)
            for t in ("FC", "FCL", "FIL"):
                row[f"{label} {t}"] = emm.get(t, np.nan)
            for t in ("FCL", "FIL"):
                row[f"{label} {t} sig"] = sig_code(_pair(pairs, t, "FC", "group", group)[1], empty="ns")
        rows[m] = row
    return pd.DataFrame.from_dict(rows, orient="index")


# --------------------------------------------------------------------------- findings


def group_difference(models: Ch3Models, name: str) -> tuple[float, float]:
    """Estimated stroke - control difference (marginal over targets) and the group-effect p-value."""
    fit = models.fits[name]
    emm = fit.emmeans("group").set_index("group")["estimate"]
    return float(emm["stroke"] - emm["control"]), models.p(name, "group")


# thesis 3.7 target-effect findings: model -> (thesis text, {term: significant at .05 expected})
_TERM_FINDINGS = {
    "Time": ("only a group effect (P < 0.001)", {"group": True, "target": False, "group:target": False}),
    "Trunk": ("group, target and interaction P < 0.001", {"group": True, "target": True, "group:target": True}),
    "EE FA": ("group P < 0.01, target P < 0.001, interaction P < 0.001",
              {"group": True, "target": True, "group:target": True}),
    "SA FA": ("no group effect; target and interaction P < 0.001",
              {"group": False, "target": True, "group:target": True}),
    "SE FA": ("group P < 0.001, target P < 0.05, interaction P < 0.05",
              {"group": True, "target": True, "group:target": True}),
    "mas_EE": ("target P < 0.001 and Biceps MAS x target interaction P < 0.001",
               {"target": True, "mas_biceps_score:target": True}),
    **{f"kld_{j}": ("no main effect of target and no interaction", {"target": False, "group:target": False})
       for j in KLD_JOINTS},
}


def findings(table: pd.DataFrame, models: Ch3Models) -> pd.DataFrame:
    """Each thesis finding of 3.7 with the regenerated value and whether the regenerated data show it.

    Significance is judged at the 5 % level; "shown" means the direction (where the thesis states one) and the
    pattern of significant and non-significant terms agree with the thesis.

    Returns
    -------
    pandas.DataFrame
        Index: finding; columns ``thesis`` (as published), ``regenerated`` (computed here), ``shown`` (bool).
    """
    rows = {}
    thesis_diff = {"EE": "21.61 (P < 0.05)", "SA": "20.25 (P < 0.01)", "SE": "47.22 (P < 0.001)"}
    for j in KLD_JOINTS:
        if f"kld_{j}" in models.fits:
            diff, p = group_difference(models, f"kld_{j}")
            rows[f"{j} KLD: stroke above control (group effect; estimated difference)"] = {
                "thesis": thesis_diff[j], "regenerated": f"{diff:.2f} (p = {p:.3g})",
                "shown": bool(diff > 0 and p < 0.05)}
    for m, text, sign in (("Time", "stroke movement time above control", 1),
                          ("Trunk", "stroke trunk displacement above control", 1),
                          ("EE FA", "stroke EE final angle below control", -1)):
        if m in models.fits:
            diff, p = group_difference(models, m)
            rows[f"{m}: {text}"] = {"thesis": "P < 0.001" if m != "EE FA" else "P < 0.01",
                                    "regenerated": f"{diff:+.2f} (p = {p:.3g})",
                                    "shown": bool(sign * diff > 0 and p < 0.05)}
    if "mas_EE" in models.fits:
        pb, pt = models.p("mas_EE", "mas_biceps_score"), models.p("mas_EE", "mas_triceps_score")
        slope = _slope_sign(models.fits["mas_EE"], "mas_biceps_score")
        rows["EE KLD related to Biceps MAS (higher MAS, higher KLD)"] = {
            "thesis": "P < 0.05", "regenerated": f"p = {pb:.3g}, slope sign {slope:+d}",
            "shown": bool(pb < 0.05 and slope > 0)}
        rows["EE KLD not related to Triceps MAS"] = {"thesis": "n.s.", "regenerated": f"p = {pt:.3g}",
                                                     "shown": bool(pt >= 0.05)}
    fma_p = {j: models.p(f"fma_{j}", "fma") for j in KLD_JOINTS if f"fma_{j}" in models.fits}
    if fma_p:
        rows["KLD (EE, SA, SE) not related to FMA"] = {
            "thesis": "n.s.", "regenerated": ", ".join(f"{j} p = {p:.3g}" for j, p in fma_p.items()),
            "shown": bool(all(p >= 0.05 for p in fma_p.values()))}
    if models.ordinal is not None:
        coef = models.ordinal.coefficients.set_index("term")["p"]
        rows["Ordinal Biceps MAS model: only EE KLD significant"] = {
            "thesis": "EE KLD P < 0.001; final angle, time n.s.",
            "regenerated": f"EE KLD p = {coef['kld_EE']:.3g}, EE FA p = {coef['final_EE_deg']:.3g}, "
                           f"time p = {coef['movement_time_s']:.3g}",
            "shown": bool(coef["kld_EE"] < 0.05 and coef["final_EE_deg"] >= 0.05 and coef["movement_time_s"] >= 0.05)}
    for name, (text, expected) in _TERM_FINDINGS.items():
        if name not in models.fits:
            continue
        ps = {term: models.p(name, term) for term in expected}
        rows[f"{name}: pattern of effects"] = {
            "thesis": text, "regenerated": ", ".join(f"{t} p = {p:.3g}" for t, p in ps.items()),
            "shown": bool(all((ps[t] < 0.05) == sig for t, sig in expected.items()))}
    return pd.DataFrame.from_dict(rows, orient="index")


def _slope_sign(fit: LmmFit, name: str) -> int:
    """Sign of a covariate's average slope (its main-effect coefficient under sum coding)."""
    return int(np.sign(fit.beta[fit.coef_names.index(name)]))
