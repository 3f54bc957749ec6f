"""Proportional-odds logistic regression against R's ordinal::clm (tests/data/ordinal_reference.R)."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.stats.ordinal import mas_to_numeric, ordinal_logit

DATA = Path(__file__).parent / "data"

# ordinal::clm(mas ~ fa + time + kld, link = "logit"), R 4.2.2
CLM_THRESHOLDS = {"0|1": (-0.31051122440196932, 2.0561037740161052),
                  "1|1+": (2.15852525373307458, 2.0663618739169030),
                  "1+|2": (5.59112638021701613, 2.2006824300359127)}
CLM_SLOPES = {"fa": (-0.00372987054933444, 0.0155575945041109, 8.10527196893118e-01),
              "time": (0.33150074364769744, 0.3971245051215294, 4.03856975756097e-01),
              "kld": (0.07959035760554115, 0.0178357592253757, 8.10453619546534e-06)}
CLM_LOGLIK = -58.2206754784781


@pytest.fixture(scope="module")
def fit():
    d = pd.read_csv(DATA / "ordinal_reference_data.csv", dtype={"mas": str})
    return ordinal_logit(d, "mas", ["fa", "time", "kld"])


def test_thresholds_on_original_scale_match_clm(fit):
    thr = fit.thresholds.set_index("threshold")
    assert list(thr.index) == ["0|1", "1|1+", "1+|2"]
    assert np.all(np.diff(thr["estimate"]) > 0)
    for name, (est, se) in CLM_THRESHOLDS.items():
        np.testing.assert_allclose(thr.loc[name, "estimate"], est, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(thr.loc[name, "se"], se, rtol=1e-3)


def test_slopes_match_clm(fit):
    coef = fit.coefficients.set_index("term")
    for name, (est, se, p) in CLM_SLOPES.items():
        np.testing.assert_allclose(coef.loc[name, "estimate"], est, rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(coef.loc[name, "se"], se, rtol=1e-3)
        np.testing.assert_allclose(coef.loc[name, "p"], p, rtol=1e-2)
    np.testing.assert_allclose(fit.log_likelihood, CLM_LOGLIK, rtol=1e-9)
    assert fit.n_obs == 60


def test_mas_grades():
    np.testing.assert_array_equal(mas_to_numeric(["0", "1", "1+", "2"]), [0, 1, 1.5, 2])
    with pytest.raises(ValueError, match="Ashworth"):
        mas_to_numeric(["1-"])
    with pytest.raises(ValueError, match="not in the data"):
        ordinal_logit(pd.DataFrame({"mas": ["0", "1"]}), "mas", ["kld"])


# ---- random intercept (ordinal::clmm), tests/data/ordinal_clmm_reference.R -> ordinal_clmm_reference_output.txt
# clmm(mas ~ fa + time + kld + (1 | subject), nAGQ = q, control = clmm.control(gradTol = 1e-9))
CLMM = {
    1: {"thresholds": [(0.52763448574662530, 1.7128064327603305), (1.91228045296212112, 1.7072331413276427),
                       (2.85657941915387381, 1.7303531350415666)],
        "slopes": [(-0.00116479295431188, 0.0152669974304830), (0.77532069847196383, 0.4236294645163794),
                   (0.04479612963423139, 0.0152120106922373)],
        "sd": 0.485636294850194, "loglik": -98.1705854259545},
    10: {"thresholds": [(0.51623780506711314, 1.7203015049589270), (1.90712601254128522, 1.7142468235731814),
                        (2.85624168230309650, 1.7372821526457518)],
         "slopes": [(-0.00131743953103076, 0.0153333815303165), (0.77898519621158457, 0.4254881658424090),
                    (0.04506764118409878, 0.0153371511105832)],
         "sd": 0.517588773521834, "loglik": -98.1415271219053},
}


@pytest.mark.parametrize("n_agq", sorted(CLMM))
def test_random_intercept_model_matches_clmm(n_agq):
    from stgmm_lib.stats.ordinal_mixed import ordinal_logit_mixed

    d = pd.read_csv(DATA / "ordinal_clmm_data.csv", dtype={"mas": str})
    fit = ordinal_logit_mixed(d, "mas", ["fa", "time", "kld"], "subject", n_agq=n_agq)
    ref = CLMM[n_agq]
    assert fit.estimable and fit.message == "" and fit.n_groups == 20 and fit.n_obs == 80
    est, se = np.array(ref["thresholds"]).T
    np.testing.assert_allclose(fit.thresholds["estimate"], est, rtol=1e-5)
    np.testing.assert_allclose(fit.thresholds["se"], se, rtol=1e-4)
    est, se = np.array(ref["slopes"]).T
    np.testing.assert_allclose(fit.coefficients["estimate"], est, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(fit.coefficients["se"], se, rtol=1e-4)
    np.testing.assert_allclose(fit.sd_subject, ref["sd"], rtol=1e-5)
    np.testing.assert_allclose(fit.log_likelihood, ref["loglik"], rtol=1e-8)


def test_random_intercept_is_not_estimable_when_the_grade_is_constant_within_subjects():
    """Biceps MAS repeated over a subject's four targets: the subject intercepts absorb the response."""
    from stgmm_lib.stats.ordinal_mixed import ordinal_logit_mixed

    d = pd.read_csv(DATA / "mixed_ch3_data.csv", dtype={"mas_biceps": str})
    fit = ordinal_logit_mixed(d, "mas_biceps", ["fa_EE", "time", "kld_EE"], "subject")
    assert not fit.estimable
    assert "Hessian not positive definite" in fit.message or "subject SD diverges" in fit.message
    assert fit.sd_subject > 5.0  # (where the optimiser stops along the ridge is arbitrary)


def test_cluster_robust_standard_errors_are_the_subject_sandwich():
    d = pd.read_csv(DATA / "mixed_ch3_data.csv", dtype={"mas_biceps": str})
    naive = ordinal_logit(d, "mas_biceps", ["fa_EE", "time", "kld_EE"])
    robust = ordinal_logit(d, "mas_biceps", ["fa_EE", "time", "kld_EE"], cluster="subject")
    assert robust.cov_type == "cluster" and robust.n_clusters == 16 and naive.n_clusters == robust.n_obs == 57
    np.testing.assert_allclose(robust.coefficients["estimate"], naive.coefficients["estimate"], rtol=1e-6)
    # H^-1 (sum over subjects of s_g s_g') H^-1, times G/(G-1) (N-1)/(N-K)
    model, params = naive.result.model, np.asarray(naive.result.params)
    scores = model.score_obs(params)
    groups = pd.factorize(d["subject"])[0]
    per_subject = np.zeros((16, len(params)))
    np.add.at(per_subject, groups, scores)
    h_inv = np.linalg.inv(-model.hessian(params))
    n, k, g = 57, len(params), 16
    cov = h_inv @ per_subject.T @ per_subject @ h_inv * g / (g - 1) * (n - 1) / (n - k)
    np.testing.assert_allclose(robust.coefficients["se"], np.sqrt(np.diag(cov))[:3], rtol=1e-3)
    with pytest.raises(ValueError, match="fewer than two clusters"):
        ordinal_logit(d.assign(one="a"), "mas_biceps", ["kld_EE"], cluster="one")


def test_separation_is_detected():
    from stgmm_lib.stats.ordinal import separation_check

    rng = np.random.default_rng(0)
    x = np.column_stack([rng.normal(size=30), rng.normal(size=30)])
    codes = np.digitize(x[:, 0], [-0.5, 0.5])  # the category is a step function of the first predictor
    check = separation_check(x, codes, np.array([30.0, 0.1]), ["a", "b"])
    assert check.separated and not check.trusted
    assert abs(check.direction["a"]) == 1.0 and abs(check.direction["b"]) < 0.5
    assert "likelihood keeps rising along +1*a" in check.message
    # (any direction close enough to the first predictor separates)
    # the likelihood indeed rises along that direction: scale the slope, keep the cut points in place
    noisy = np.digitize(x[:, 0] + rng.logistic(size=30) * 0.8, [-0.5, 0.5])
    assert not separation_check(x, noisy, np.array([2.0, 0.1]), ["a", "b"]).separated


def test_a_separated_fit_warns():
    """Under perfect separation ordinal_logit used to return p = 0.997 without a word."""
    from stgmm_lib.stats.ordinal import SeparationWarning

    rng = np.random.default_rng(1)
    x = rng.normal(size=40)
    data = pd.DataFrame({"mas": np.where(x < -0.3, "0", np.where(x < 0.4, "1", "2")), "x": x,
                         "noise": rng.normal(size=40)})
    with pytest.warns(SeparationWarning, match=r"ordinal model of 'mas' on x, noise: separation: the likelihood keeps "
                                                r"rising .*not to be trusted"):
        fit = ordinal_logit(data, "mas", ["x", "noise"])
    assert not fit.separation.trusted


def test_reference_fit_is_trusted_and_steep_slopes_are_flagged(fit):
    assert fit.separation.trusted and fit.separation.message == ""
    assert fit.separation.steepest < 5.0
    from stgmm_lib.stats.ordinal import separation_check

    d = pd.read_csv(DATA / "ordinal_reference_data.csv", dtype={"mas": str})
    codes = pd.Categorical(d["mas"], categories=["0", "1", "1+", "2"]).codes
    steep = separation_check(d[["fa", "time", "kld"]].to_numpy(), codes, np.array([0.0, 20.0, 0.08]),
                             ["fa", "time", "kld"])
    assert steep.steep_terms == ("time",) and "near-separation: slope of time" in steep.message
