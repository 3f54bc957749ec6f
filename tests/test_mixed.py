"""Type III tests (Satterthwaite, Kenward-Roger) and marginal means against R's lmerTest / pbkrtest / emmeans.

Reference values were computed once with R 4.2.2, lme4 1.1.31, lmerTest 3.1.3 and emmeans 1.8.4.1
by ``tests/data/lmertest_reference.R`` (full output in ``tests/data/lmertest_reference_output.txt``),
with ``options(contrasts = c("contr.sum", "contr.poly"))`` and a tight bobyqa tolerance
(``rhoend = 1e-12``) so that the R optimum itself is accurate to more than six digits.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.stats.mixed import SingularFitWarning, fit_lmm, holm_adjust, lmm_anova

DATA = Path(__file__).parent / "data"

# model id -> (formula, subset, {term: (num_df, den_df, F, p)})  [lmerTest anova(type = 3)]
LMERTEST = {
    "A": ("y ~ group * target", None, {
        "group": (1, 12.1391369627809, 18.616073880238783, 0.000979747259097147),
        "target": (3, 29.6129877472835, 0.827529402197079, 0.489289125678286863),
        "group:target": (3, 29.6129877469221, 0.170417870539506, 0.915513351851917734)}),
    "B": ("y ~ target", "stroke", {
        "target": (3, 16.5749023295984, 0.6555977904379, 0.590709862372384)}),
    "C": ("y ~ mas * target + x", "stroke", {
        "mas": (1, 5.65986493640095, 0.953106054714249, 0.3687911876096372),
        "target": (3, 11.99112738366535, 0.255414439487182, 0.8560240760727472),
        "x": (1, 13.61293975223767, 5.030045598316269, 0.0421183654245454),
        "mas:target": (3, 11.95725743990030, 1.004667455906725, 0.4244123192832969)}),
    "E": ("y ~ group * target + x", None, {
        "group": (1, 20.0680039978741, 5.563151119164144, 0.0285924431430185),
        "target": (3, 28.5058128952662, 0.454504624018642, 0.7161530520015694),
        "x": (1, 30.0165575860194, 5.989690587227986, 0.0204567702906802),
        "group:target": (3, 28.2852094062901, 0.667213056577591, 0.5791824249900428)}),
}
# REML criterion and (subject SD, residual SD) from lme4
LME4 = {"A": (240.035455191172, 3.52446850544886, 2.44456995429987),
        "B": (134.062513944048, 3.32301577172109, 2.72857820674506),
        "C": (113.263411825998, 3.72912766501730, 2.34668941026827),
        "E": (232.440763407872, 3.70085927312060, 2.23314221352467)}

SIG_DIGITS = 6
RTOL = 0.5 * 10.0 ** (1 - SIG_DIGITS)  # agreement to six significant digits


def _data(subset):
    d = pd.read_csv(DATA / "mixed_reference_data.csv")
    return d if subset is None else d[d["group"] == subset]


@pytest.mark.parametrize("model_id", sorted(LMERTEST))
def test_type3_satterthwaite_matches_lmertest(model_id):
    formula, subset, expected = LMERTEST[model_id]
    table = lmm_anova(_data(subset), formula, "subject").set_index("term")
    assert list(table.columns) == ["num_df", "den_df", "F", "p"]
    assert set(table.index) == set(expected)
    for term, (num_df, den_df, f_value, p_value) in expected.items():
        row = table.loc[term]
        assert row["num_df"] == num_df
        np.testing.assert_allclose(row["den_df"], den_df, rtol=RTOL, err_msg=f"{model_id} {term} den_df")
        np.testing.assert_allclose(row["F"], f_value, rtol=RTOL, err_msg=f"{model_id} {term} F")
        np.testing.assert_allclose(row["p"], p_value, rtol=RTOL, err_msg=f"{model_id} {term} p")


@pytest.mark.parametrize("model_id", sorted(LME4))
def test_reml_fit_matches_lme4(model_id):
    formula, subset, _ = LMERTEST[model_id]
    fit = fit_lmm(_data(subset), formula, "subject")
    crit, sd_subject, sd_resid = LME4[model_id]
    np.testing.assert_allclose(fit.reml_deviance, crit, rtol=1e-10)
    np.testing.assert_allclose([fit.sigma_subject, fit.sigma_residual], [sd_subject, sd_resid], rtol=1e-6)
    # the statsmodels MixedLM fit that the polish starts from is the same optimum
    sm = fit.statsmodels_result
    np.testing.assert_allclose(np.sqrt(sm.scale), sd_resid, rtol=1e-3)


def test_balanced_design_gives_classical_anova_df():
    """Balanced split-plot: Satterthwaite df equal the classical ones (subjects - groups; (k-1)(N-g))."""
    d = pd.read_csv(DATA / "mixed_balanced_data.csv")  # 10 subjects in 2 groups x 3 targets
    table = lmm_anova(d, "y ~ group * target", "subject").set_index("term")
    np.testing.assert_allclose(table.loc["group", "den_df"], 8.0, rtol=1e-9)
    np.testing.assert_allclose(table.loc[["target", "group:target"], "den_df"], 16.0, rtol=1e-9)
    # classical split-plot ANOVA F for the between-subject factor
    means = d.groupby("subject").agg(y=("y", "mean"), group=("group", "first"))
    grand = means["y"].mean()
    k = d["target"].nunique()
    ss_group = k * sum(len(g) * (g["y"].mean() - grand) ** 2 for _, g in means.groupby("group"))
    ss_subj = k * sum(((g["y"] - g["y"].mean()) ** 2).sum() for _, g in means.groupby("group"))
    # (lmerTest rounds its contrast matrices with zapsmall to 7 digits, hence not to machine precision)
    np.testing.assert_allclose(table.loc["group", "F"], ss_group / (ss_subj / 8.0), rtol=1e-6)
    # lmerTest reference values for the same data (R output, 8 and 16 df up to optimiser noise)
    np.testing.assert_allclose(table.loc["target", "F"], 8.126389925415115, rtol=RTOL)
    np.testing.assert_allclose(table.loc["group:target", "F"], 4.466160546877054, rtol=RTOL)


def test_emmeans_and_holm_pairs_match_emmeans():
    fit = fit_lmm(_data(None), "y ~ group * target", "subject")
    emm = fit.emmeans(["group", "target"]).set_index(["group", "target"])
    # emmeans(mA, ~ group * target, lmer.df = "satterthwaite")
    expected = {("control", "FC"): (6.31441071817822, 1.82306598409375, 22.1787517429673),
                ("stroke", "FIL"): (16.71945517384741, 1.70116962528039, 26.9925260846226),
                ("stroke", "NC"): (14.64888031217344, 1.56156868346682, 21.4573181852205)}
    for key, (est, se, df) in expected.items():
        np.testing.assert_allclose(emm.loc[key, ["estimate", "se", "df"]].to_numpy(float), [est, se, df], rtol=RTOL)
    pairs = fit.pairwise("target", by="group").set_index(["group", "level_1", "level_2"])
    # pairs(emmeans(mA, ~ target | group), adjust = "holm")
    np.testing.assert_allclose(pairs.loc[("stroke", "FCL", "FIL"), ["estimate", "se", "df", "t"]].to_numpy(float),
                               [-2.0237586182096470, 1.46607543007144, 29.6448137898677, -1.3803918793666878],
                               rtol=RTOL)
    fit_e = fit_lmm(_data(None), "y ~ group * target + x", "subject")
    emm_e = fit_e.emmeans("group").set_index("group")
    np.testing.assert_allclose(emm_e.loc["stroke", ["estimate", "se", "df"]].to_numpy(float),
                               [13.85537032033769, 1.49574753595611, 16.0740037702716], rtol=RTOL)


def test_holm_adjust_matches_r():
    # p.adjust(c(0.01, 0.04, 0.03, 0.005), "holm") = 0.03 0.06 0.06 0.02
    np.testing.assert_allclose(holm_adjust([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])


def test_clear_errors():
    d = _data(None)
    with pytest.raises(ValueError, match="not in the data"):
        lmm_anova(d, "y ~ nosuch", "subject")
    with pytest.raises(ValueError, match="not supported"):
        lmm_anova(d, "y ~ np.log(x)", "subject")
    with pytest.raises(ValueError, match="rank deficient"):
        lmm_anova(d.assign(x2=2 * d["x"]), "y ~ x + x2", "subject")


def test_singular_fit_matches_lmertest():
    """Subject variance at its boundary (0): lmerTest reports the df of the model without the random effect."""
    d = pd.read_csv(DATA / "mixed_singular_data.csv")  # 10 subjects x 3 targets, no subject effect
    with pytest.warns(SingularFitWarning):
        fit = fit_lmm(d, "y ~ group * target", "subject")
    assert fit.sigma_subject == 0.0
    table = fit.anova().set_index("term")
    np.testing.assert_allclose(table["den_df"], 24.0, rtol=1e-9)
    np.testing.assert_allclose(table["F"], [1.985428139887135, 0.722260794357642, 0.224201188548626], rtol=RTOL)
    np.testing.assert_allclose(table["p"], [0.171645310535678, 0.495910638483527, 0.800809256600773], rtol=RTOL)


# --------------------------------------------------------------------------- thesis covariate models, Kenward-Roger
# Reference: tests/data/ch3_models_reference.R (R 4.2.2, lme4 1.1.31, lmerTest 3.1.3, pbkrtest 0.5.2,
# emmeans 1.8.4.1) -> ch3_models_reference_anova.csv, ch3_models_reference_emmeans.csv, ch3_models_reference_output.txt.
# mixed_ch3_data.csv has the stroke-group structure of thesis 3.6: 16 subjects x 4 targets with 7 rows missing,
# Biceps / Triceps MAS grades (one subject at 0, two at 2), FMA, movement time and final angles.

MAS_FACTOR = "kld_EE ~ (mas_biceps + mas_triceps) * target + time + fa_EE"
MAS_NUMERIC = "kld_EE ~ (biceps_score + triceps_score) * target + time + fa_EE"
FMA_EE = "kld_EE ~ fma * target + time + fa_EE"
FMA_SA = "kld_SA ~ fma * target + fa_SA * time"  # covariate x covariate term
CH3_MODELS = {  # id -> (formula, data set, columns centred at their mean)
    "mas_factor": (MAS_FACTOR, "ch3", ()),
    "mas_factor_centred": (MAS_FACTOR, "ch3", ("time", "fa_EE")),
    "mas_numeric": (MAS_NUMERIC, "ch3", ()),
    "mas_numeric_centred": (MAS_NUMERIC, "ch3", ("biceps_score", "triceps_score", "time", "fa_EE")),
    "fma_EE": (FMA_EE, "ch3", ()),
    "fma_EE_centred": (FMA_EE, "ch3", ("fma", "time", "fa_EE")),
    "fma_SA": (FMA_SA, "ch3", ()),
    "fma_SA_centred": (FMA_SA, "ch3", ("fma", "time", "fa_SA")),
    "A": ("y ~ group * target", "reference", ()),
    "C": ("y ~ mas * target + x", "reference stroke", ()),
    "E": ("y ~ group * target + x", "reference", ()),
    "singular": ("y ~ group * target", "singular", ()),
}
KR_DESIGNS = ("A", "C", "E", "mas_factor", "mas_numeric", "fma_EE", "fma_SA", "singular")


def _ch3_data(model_id):
    from stgmm_lib.stats.ordinal import mas_to_numeric

    formula, source, centred = CH3_MODELS[model_id]
    if source == "ch3":
        d = pd.read_csv(DATA / "mixed_ch3_data.csv", dtype={"mas_biceps": str, "mas_triceps": str})
        d["biceps_score"] = mas_to_numeric(d["mas_biceps"])
        d["triceps_score"] = mas_to_numeric(d["mas_triceps"])
    elif source == "singular":
        d = pd.read_csv(DATA / "mixed_singular_data.csv")
    else:
        d = _data("stroke" if source.endswith("stroke") else None)
    for col in centred:
        d[col] = d[col] - d[col].mean()
    return formula, d


@pytest.fixture(scope="module")
def ch3_fits():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the singular design warns
        return {mid: fit_lmm(_ch3_data(mid)[1], CH3_MODELS[mid][0], "subject") for mid in CH3_MODELS}


def _reference(name):
    return pd.read_csv(DATA / f"ch3_models_reference_{name}.csv")


@pytest.mark.parametrize("ddf", ["Satterthwaite", "Kenward-Roger"])
@pytest.mark.parametrize("model_id", sorted(CH3_MODELS))
def test_type3_tables_match_lmertest(ch3_fits, model_id, ddf):
    ref = _reference("anova")
    expected = ref[(ref["model"] == model_id) & (ref["ddf"] == ddf)].set_index("term")
    table = ch3_fits[model_id].anova(ddf=ddf).set_index("term")
    assert list(table.columns) == ["num_df", "den_df", "F", "p"]
    assert table.attrs["ddf"] == ddf.lower()
    assert set(table.index) == set(expected.index)
    for term, row in expected.iterrows():
        assert table.loc[term, "num_df"] == row["num_df"]
        for col in ("den_df", "F", "p"):
            np.testing.assert_allclose(table.loc[term, col], float(row[col]), rtol=RTOL,
                                       err_msg=f"{model_id} {ddf} {term} {col}")


@pytest.mark.parametrize("model_id", sorted(CH3_MODELS))
def test_ch3_reml_fits_match_lme4(ch3_fits, model_id):
    ref = _reference("anova")
    fit_rows = ref[(ref["model"] == model_id) & (ref["ddf"] == "fit")].set_index("term")["F"].astype(float)
    fit = ch3_fits[model_id]
    np.testing.assert_allclose(fit.reml_deviance, fit_rows["REMLcrit"], rtol=1e-9)
    np.testing.assert_allclose(fit.sigma_residual, fit_rows["sd_residual"], rtol=RTOL)
    np.testing.assert_allclose(fit.sigma_subject, fit_rows["sd_subject"], rtol=RTOL, atol=1e-6)


def _python_emmeans(fit, kind, ddf):
    if kind == "pairs holm":
        by = "group" if "group" in fit._design.variables else None
        out = fit.pairwise("target", by=by, ddf=ddf)
        label = out["level_1"] + " - " + out["level_2"]
        if by:
            label = out["group"] + " | " + label
    else:
        specs = kind.split()[1].split(":")
        out = fit.emmeans(specs, ddf=ddf)
        label = out[specs].astype(str).agg(" | ".join, axis=1)
    return out.assign(label=label.to_numpy()).set_index("label")


@pytest.mark.parametrize("ddf", ["kenward-roger", "satterthwaite"])
@pytest.mark.parametrize("model_id", sorted(CH3_MODELS))
def test_marginal_means_and_holm_pairs_match_emmeans(ch3_fits, model_id, ddf):
    """emmeans(model, ~ target) and pairs(..., adjust = "holm"); emmeans' default for lmer is Kenward-Roger."""
    ref = _reference("emmeans")
    ref = ref[(ref["model"] == model_id) & (ref["ddf"] == ddf)]
    assert len(ref)
    for kind, expected in ref.groupby("kind"):
        got = _python_emmeans(ch3_fits[model_id], kind, ddf)
        expected = expected.set_index("label")
        se = expected["se"].astype(float).to_numpy()
        np.testing.assert_allclose(got.loc[expected.index, "estimate"], expected["estimate"].astype(float),
                                   rtol=RTOL, atol=1e-6 * se.max(), err_msg=f"{model_id} {kind} estimate")
        for col in ("se", "df") + (("p_adj",) if kind == "pairs holm" else ()):
            np.testing.assert_allclose(got.loc[expected.index, col], expected[col].astype(float), rtol=RTOL,
                                       err_msg=f"{model_id} {ddf} {kind} {col}")


def test_kenward_roger_covariance_and_scaling_match_pbkrtest(ch3_fits):
    """pbkrtest::vcovAdj and KRmodcomp (ch3_models_reference_output.txt) for the target term of fma_EE."""
    fit = ch3_fits["fma_EE"]
    kr = fit.kenward_roger()
    # R coefficient order: (Intercept) fma target1-3 time fa_EE fma:target1-3
    r_diag = [154.6204434990546872, 0.0416476931209171, 12.3449679810632418, 14.8648697918725627,
              14.2927948122432866, 11.5020308762655308, 0.0104774219862836, 0.0161298402215158,
              0.0182141843960449, 0.0201974292545811]
    names = ["(Intercept)", "fma", "target[S.FC]", "target[S.FCL]", "target[S.FIL]", "time", "fa_EE",
             "fma:target[S.FC]", "fma:target[S.FCL]", "fma:target[S.FIL]"]
    idx = [fit.coef_names.index(n) for n in names]
    np.testing.assert_allclose(np.diag(kr.vcov_adjusted)[idx], r_diag, rtol=RTOL)
    np.testing.assert_allclose(np.diag(kr.vcov)[idx], np.diag(fit.vcov)[idx], rtol=1e-12)
    assert np.all(np.diag(kr.vcov_adjusted) >= np.diag(kr.vcov))  # the adjustment inflates the variances here
    table = fit.anova(ddf="kenward-roger").set_index("term")
    np.testing.assert_allclose(table.loc["target", ["den_df", "F", "p"]].to_numpy(float),
                               [33.8492630793192, 1.34130550124635, 0.277313059376085], rtol=RTOL)


def test_kenward_roger_is_exact_in_a_balanced_split_plot():
    """Balanced split-plot: Kenward-Roger reproduces the classical F tests (8 and 16 df, F unscaled)."""
    d = pd.read_csv(DATA / "mixed_balanced_data.csv")
    fit = fit_lmm(d, "y ~ group * target", "subject")
    kr = fit.anova(ddf="kenward-roger").set_index("term")
    sat = fit.anova().set_index("term")
    np.testing.assert_allclose(kr["den_df"], [8.0, 16.0, 16.0], rtol=1e-8)
    np.testing.assert_allclose(kr["F"], sat["F"], rtol=1e-8)


def test_one_df_kenward_roger_is_satterthwaite_with_expected_information(ch3_fits):
    """For one contrast row, m = 2 (l' Phi l)^2 / (g' W g) with g_i = d(l' Phi l) / d sigma_i = -l' Phi P_i Phi l."""
    fit = ch3_fits["fma_SA"]
    kr = fit.kenward_roger()
    rng = np.random.default_rng(3)
    for _ in range(3):
        lrow = rng.normal(size=len(fit.beta))
        var = lrow @ kr.vcov @ lrow
        grad = np.array([-(lrow @ kr.vcov @ pm @ kr.vcov @ lrow) for pm in kr.p_matrices])
        np.testing.assert_allclose(kr.ddf(lrow), 2.0 * var**2 / (grad @ kr.w @ grad), rtol=1e-10)
        q, den_df, f_value, _ = kr.f_test(lrow, fit.beta)
        np.testing.assert_allclose(f_value, (lrow @ fit.beta) ** 2 / (lrow @ kr.vcov_adjusted @ lrow), rtol=1e-10)


def test_centring_sets_what_the_target_test_means(ch3_fits):
    """Uncentred, 'target' in fma * target is tested at FMA = 0; centred, at the mean FMA (emmeans' grid)."""
    uncentred, centred = ch3_fits["fma_EE"], ch3_fits["fma_EE_centred"]
    f_u = uncentred.anova().set_index("term").loc["target", "F"]
    f_c = centred.anova().set_index("term").loc["target", "F"]
    assert abs(f_u / f_c - 1) > 0.05
    # the centred test is the joint test of the marginal-mean differences at the covariates' means
    _, lmat = uncentred._grid_rows(["target"])
    diffs = lmat[1:] - lmat[0]
    np.testing.assert_allclose(uncentred.contrast_test(diffs)[2], f_c, rtol=1e-8)
    # interactions, covariate slopes and the model fit do not depend on the centring
    for term in ("fma:target", "fma", "time"):
        np.testing.assert_allclose(uncentred.anova().set_index("term").loc[term, "F"],
                                   centred.anova().set_index("term").loc[term, "F"], rtol=1e-7)
    # with MAS as a factor, 'target' is averaged over the MAS grades, whatever the covariates' origin
    np.testing.assert_allclose(ch3_fits["mas_factor"].anova().set_index("term").loc["target", "F"],
                               ch3_fits["mas_factor_centred"].anova().set_index("term").loc["target", "F"], rtol=1e-8)


def test_singular_fit_is_flagged():
    d = pd.read_csv(DATA / "mixed_singular_data.csv")
    with pytest.warns(SingularFitWarning, match="effects that vary between subjects rest on 10 subjects"):
        fit = fit_lmm(d, "y ~ group * target", "subject")
    assert fit.singular
    table = fit.anova(ddf="kenward-roger")
    assert table.attrs["singular"] is True
    assert table.attrs["warning"].startswith("singular fit: subject SD estimated as 0")
    regular = fit_lmm(_data(None), "y ~ group * target", "subject")
    assert not regular.singular and regular.singular_message == ""
    assert regular.anova().attrs["singular"] is False


@pytest.mark.parametrize("change, formula, message", [
    (lambda d: d.assign(y=3.5), "y ~ group * target", r"response 'y' is constant \(3.5 in all"),
    (lambda d: d.assign(y=np.nan), "y ~ group * target", r"response 'y' has no values \(all 49 rows are missing\)"),
    (lambda d: d, "", "formula is empty"),
    (lambda d: d, "   ", "formula is empty"),
    (lambda d: d, "y ~ ", "has no fixed-effect terms after '~'"),
    (lambda d: d, "y ~ group +", "cannot be parsed: expected a noun"),
    (lambda d: d, "y group", "has no '~'"),
    (lambda d: d.assign(subject="S00"), "y ~ group * target", "must have at least two subjects, got 1"),
    (lambda d: d.drop_duplicates("subject"), "y ~ x", "every subject in 'subject' has a single observation"),
    (lambda d: d[d["subject"].isin(["S00", "S08"])], "y ~ group + target",
     "factor 'group' has a single subject in every level"),
    (lambda d: d.assign(y=d["y"].astype(str)), "y ~ group", "response 'y' must be numeric"),
])
def test_bad_input_gives_a_clear_error(change, formula, message):
    d = change(_data(None))
    with pytest.raises(ValueError, match=message) as info:
        lmm_anova(d, formula, "subject")
    assert info.value.__cause__ is None  # no chained patsy traceback


def test_unknown_ddf_method():
    with pytest.raises(ValueError, match="ddf must be one of"):
        lmm_anova(_data(None), "y ~ group", "subject", ddf="containment")


def test_term_conditions_state_what_each_type3_test_means(ch3_fits):
    fma = ch3_fits["fma_SA"]
    assert fma.term_conditions("target") == ([], ["fma"])  # target differences at FMA = 0
    assert fma.term_conditions("fma") == (["target"], [])  # the FMA slope averaged over the targets
    assert fma.term_conditions("fa_SA") == ([], ["time"])  # the final-angle slope at time = 0
    assert fma.term_conditions("fa_SA:time") == ([], [])
    mas = ch3_fits["mas_factor"]
    assert mas.term_conditions("target") == (["mas_biceps", "mas_triceps"], [])
    assert ch3_fits["mas_numeric"].term_conditions("target") == ([], ["biceps_score", "triceps_score"])
    with pytest.raises(ValueError, match="not a term"):
        mas.term_conditions("fma")


@pytest.mark.parametrize("formula, change, message", [
    ("", None, r"formula is empty: give 'response ~ terms'"),
    ("y x", None, r"formula 'y x' has no '~': give 'response ~ terms'"),
    ("y ~ ", None, r"formula 'y ~ ' has no fixed-effect terms after '~'"),
    ("y ~ x", lambda d: d.assign(y=np.nan), r"response 'y' has no values \(all \d+ rows are missing\)"),
    ("y ~ x", lambda d: d.assign(y=3.0), r"response 'y' is constant \(3 in all \d+ rows\): there is no variation"),
    ("y ~ g", lambda d: d.assign(g=d["subject"].astype(str)),
     r"factor 'g' has a single subject in every level: its effect cannot be separated from the subjects' random "
     r"intercepts \('subject'\)"),
], ids=["empty", "no-tilde", "no-terms", "all-nan", "constant", "one-subject-per-level"])
def test_anova_input_errors_say_what_is_wrong(formula, change, message):
    d = _data(None)
    with pytest.raises(ValueError, match=message):
        lmm_anova(change(d) if change else d, formula, "subject")


def test_kenward_roger_moments_at_the_degenerate_point_follow_r_arithmetic():
    """A1 = A2 = 1/2 with one numerator df makes 1 - c3 B exactly 0 (met with a lab's own table): R's pbkrtest
    divides by zero in IEEE arithmetic (rho = Inf, so m = 4 and lambda = 1); the kit gives the same, not an error."""
    from stgmm_lib.stats.kenward_roger import _moments

    assert _moments(0.5, 0.5, 1) == (4.0, 1.0)


def test_a_nan_start_from_statsmodels_does_not_hang(monkeypatch):
    """Regression: statsmodels can return a NaN subject variance (seen on a lab's four-subject cohort); the REML
    polish then searched an ever-widening NaN grid forever. It now starts from theta = 1 and finds lme4's optimum."""
    from statsmodels.regression.mixed_linear_model import MixedLM

    class NanFit:
        cov_re = np.array([[np.nan]])
        scale = 1.0

    monkeypatch.setattr(MixedLM, "fit", lambda self, **kwargs: NanFit())
    fit = fit_lmm(_data(None), "y ~ group * target", "subject")
    reml, sd_subject, sd_residual = LME4["A"]
    assert fit.sigma_subject == pytest.approx(sd_subject, rel=1e-6)
    assert fit.sigma_residual == pytest.approx(sd_residual, rel=1e-6)


@pytest.mark.parametrize("model_id", sorted(LMERTEST))
@pytest.mark.parametrize("start", [0.0, 1.0, 20.0])
def test_a_given_start_skips_statsmodels_and_reaches_the_same_optimum(model_id, start, monkeypatch):
    """``start`` (what a power simulation knows: the true variance ratio) replaces statsmodels' estimate as the
    start of the REML search; every start gives lme4's optimum and the same lmerTest tables."""
    formula, subset, _ = LMERTEST[model_id]
    default = fit_lmm(_data(subset), formula, "subject")
    from statsmodels.regression.mixed_linear_model import MixedLM

    monkeypatch.setattr(MixedLM, "fit", lambda self, **kwargs: pytest.fail("statsmodels ran despite a start"))
    fit = fit_lmm(_data(subset), formula, "subject", start=start)
    assert fit.statsmodels_result is None
    reml, sd_subject, sd_residual = LME4[model_id]
    assert fit.reml_deviance == pytest.approx(reml, rel=1e-9)
    assert fit.sigma_subject == pytest.approx(sd_subject, rel=1e-6)
    for ddf in ("satterthwaite", "kenward-roger"):
        np.testing.assert_allclose(fit.anova(ddf=ddf)[["num_df", "den_df", "F", "p"]].to_numpy(),
                                   default.anova(ddf=ddf)[["num_df", "den_df", "F", "p"]].to_numpy(), rtol=1e-9)
    with pytest.raises(ValueError, match="start must be"):
        fit_lmm(_data(subset), formula, "subject", start=-1.0)
