"""Chapter-3 statistics on a small made-up cohort with known effects; table labels match the thesis values file."""

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.stats.mixed import fit_lmm
from stgmm_lib.stroke import analysis as ch3
from stgmm_lib.stroke.verdicts import findings
from stgmm_lib.thesis.report import load_reference

GRADES = ["0", "1", "1+", "2"]


@pytest.fixture(scope="module")
def inputs():
    rng = np.random.default_rng(7)
    subjects, scores, measures = [], [], []
    for i in range(14):
        stroke = i >= 6
        sid = f"S{i:02d}" if stroke else f"C{i:02d}"
        grade = GRADES[i % 4] if stroke else ""
        mas = {"": 0.0, "0": 0.0, "1": 1.0, "1+": 1.5, "2": 2.0}[grade]
        subjects.append({"subject_id": sid, "group": "stroke" if stroke else "control", "mas_biceps": grade,
                         "mas_triceps": GRADES[(i + 1) % 3] if stroke else "", "fma_arm56": 30 + i if stroke else ""})
        b = rng.normal(0, 1)
        for t in ch3.TARGETS:
            for j in ch3.KLD_JOINTS:
                kld = (20 + 15 * mas + 3 * b + rng.normal(0, 8)) if stroke else (3 + abs(rng.normal(0, 1)))
                scores.append({"subject": sid, "group": subjects[-1]["group"], "joint": j, "target": t, "kld": kld})
            for trial in range(5):
                measures.append({"subject": sid, "group": subjects[-1]["group"], "target": t, "trial": trial,
                                 "final_EE_deg": (100 if stroke else 120) + (10 if t != "NC" else 0) + rng.normal(0, 3),
                                 "final_SA_deg": 60 + rng.normal(0, 5), "final_SE_deg": 20 + rng.normal(0, 5),
                                 "trunk_displacement_cm": (8 if stroke else 2) + rng.normal(0, 1),
                                 "movement_time_s": (1.9 if stroke else 0.7) + rng.normal(0, 0.1)})
    subjects = pd.DataFrame(subjects).astype(str)
    table = ch3.subject_target_table(pd.DataFrame(scores), pd.DataFrame(measures), subjects)
    return table, ch3.fit_ch3_models(table), pd.DataFrame(scores)


def test_subject_target_table(inputs):
    table, _, scores = inputs
    assert len(table) == 14 * 4
    assert list(table["target"].cat.categories) == list(ch3.TARGETS)
    row = table[(table["subject"] == "S07") & (table["target"] == "FC")].iloc[0]
    expected = scores[(scores.subject == "S07") & (scores.target == "FC") & (scores.joint == "EE")]["kld"].iloc[0]
    assert row["kld_EE"] == pytest.approx(expected)
    assert row["mas_biceps_score"] == 2.0 and np.isnan(table.loc[table.group == "control", "fma"]).all()
    assert row["mas_biceps"] == "2" and row["mas_triceps"] == "1+" and row["mas_triceps_score"] == 1.5
    assert table.loc[table.group == "control", "mas_biceps"].isna().all()


def test_models_and_findings(inputs):
    table, models, _ = inputs
    assert not models.failed
    assert set(models.fits) >= {"kld_EE", "kld_SA", "kld_SE", "EE FA", "Time", "Trunk", "mas_EE", "fma_EE",
                                "stroke_kld_EE"}
    t1 = ch3.table_1(table, models)
    raw = table[(table.group == "stroke") & (table.target == "NC")]["kld_EE"]
    assert t1.loc["Stroke | EE KLD", "Near center mean"] == pytest.approx(raw.mean())
    assert t1.loc["Stroke | EE KLD", "Near center SD"] == pytest.approx(raw.std(ddof=1))
    assert t1.loc["Stroke | Time", "group sig"] == "***"
    found = findings(table, models)
    for key in ("kld_EE_group", "time", "mas_biceps", "kld_EE_target"):  # the effects built into this cohort
        assert found.loc[key, "shown"], (key, found.loc[key, "regenerated"])
    assert found.loc["kld_EE_group_without_s5", "shown"] is None  # this cohort has no S05
    diff, p = ch3.group_difference(models, "kld_EE")
    assert diff > 15 and p < 1e-3


def test_table_labels_match_thesis_values(inputs):
    """Every published cell of Table 1 and Tables A5.1-A6.2 has a cell with the same labels in the regenerated table."""
    table, models, _ = inputs
    ref = load_reference()
    built = {"table_1": ch3.table_1(table, models), "table_a5_1": ch3.table_a5_1(models),
             "table_a5_2": ch3.table_a5_2(models), "table_a6_1": ch3.table_a6_1(models),
             "table_a6_2": ch3.table_a6_2(models)}
    for table_id, frame in built.items():
        cells = ref[ref["table_id"] == table_id]
        assert len(cells) > 0, table_id
        for cell in cells.itertuples():
            assert cell.row in frame.index and cell.column in frame.columns, (table_id, cell.row, cell.column)
    assert built["table_a5_2"].loc["EE FA", "NC Control - NC Stroke"] > 0  # controls extend more


def test_sig_code():
    assert [ch3.sig_code(p) for p in (0.0005, 0.005, 0.03, 0.07, 0.5)] == ["***", "**", "*", "°", ""]


def test_gmm_example_figure_draws_one_ellipse_per_component():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    from stgmm_lib.stroke.figures import plot_gmm_example
    from data_synth.toy_trials import reach_like_trials
    from stgmm_lib.mixture import fit_gmm
    from stgmm_lib.stroke.subject_models import SubjectModel

    points, trials = reach_like_trials(4, 30, random_state=0, return_trials=True)
    tidy = pd.DataFrame({"subject": "S01", "group": "stroke", "joint": "EE", "target": "NC", "trial": trials,
                         "time": points[:, 0], "value": points[:, 1]})
    fit = fit_gmm(points, k_range=range(2, 9), random_state=0)
    assert fit.at_edge == ""
    model = SubjectModel("S01", "stroke", "EE", "NC", fit.gmm, fit.k, fit.scores, 4, len(points), fit.k_lowest,
                         fit.selected_by, fit.at_edge)
    fig = plot_gmm_example(model, tidy)
    assert f"K = {fit.k} (lowest BIC)" in fig.axes[0].get_title()
    filtered = SubjectModel("S01", "stroke", "EE", "NC", fit.gmm, fit.k, fit.scores, 4, len(points), fit.k + 1,
                            "validity", "upper")
    title = plot_gmm_example(filtered, tidy).axes[0].get_title()
    assert f"K = {fit.k + 1} lower but invalid" in title and "upper end of the K range" in title
    ellipses = [p for p in fig.axes[0].patches if isinstance(p, Ellipse)]
    assert len(ellipses) == fit.gmm.n_components
    widths = sorted(e.get_linewidth() for e in ellipses)
    assert widths[0] < widths[-1] or np.allclose(fit.gmm.weights, fit.gmm.weights[0])  # width grows with weight
    assert "angle" in fig.axes[0].get_ylabel() and "time" in fig.axes[0].get_xlabel()
    plt.close(fig)


@pytest.fixture(scope="module")
def sensitivity(inputs):
    """The thesis reading and five alternatives (the others are exercised in the tests below)."""
    from stgmm_lib.stroke.sensitivity import analysis_choices, run_sensitivity

    table, _, _ = inputs
    keep = ("thesis reading", "MAS numeric", "uncentred covariates", "without S07", "ordinal: one row per subject",
            "ordinal: random intercept")
    return run_sensitivity(table, [c for c in analysis_choices("S07") if c.label in keep], progress=False)


@pytest.fixture(scope="module")
def pooled(inputs):
    return ch3.fit_ch3_models(inputs[0], ch3.THESIS_ANALYSIS.replace(within="pooled"))


# ---- analysis choices


def test_mas_coding_and_centring_follow_the_choice(inputs, sensitivity):
    table, models, _ = inputs
    assert models.choice == ch3.THESIS_ANALYSIS
    factor = models.anova("mas_EE").set_index("term")
    assert factor.loc["mas_biceps", "num_df"] == 3 and factor.loc["mas_triceps", "num_df"] == 2
    numeric = sensitivity.models["MAS numeric"]
    assert numeric.anova("mas_EE").set_index("term").loc["mas_biceps_score", "num_df"] == 1
    # centred: the covariates have mean 0 over the model's rows; the uncentred fit sits beside it
    assert set(models.centred["fma_SA"]) == {"fma", "final_SA_thesis_deg", "movement_time_s"}
    stroke = table[table.group == "stroke"]
    assert models.centred["fma_EE"]["fma"] == pytest.approx(stroke["fma"].mean())
    np.testing.assert_allclose(models.fits["fma_EE"]._frame["fma"].mean(), 0.0, atol=1e-12)
    anova = ch3.anova_table(models)
    assert anova.loc["fma_EE | target", "tested"].startswith("at mean FMA (")
    assert anova.loc["fma_EE | target", "tested uncentred"] == "at FMA = 0"
    assert anova.loc["mas_EE | target", "tested"] == "averaged over Biceps MAS, Triceps MAS"
    assert anova.loc["fma_SA | final_SA_thesis_deg", "tested uncentred"] == "at time = 0"
    assert anova.loc["fma_EE | fma", "F"] == pytest.approx(anova.loc["fma_EE | fma", "F uncentred"], rel=1e-6)
    assert np.isnan(anova.loc["kld_EE | group", "F uncentred"])
    uncentred = sensitivity.models["uncentred covariates"]
    assert not uncentred.centred and not uncentred.uncentred
    assert uncentred.p("fma_EE", "target") == pytest.approx(models.p("fma_EE", "target", source="uncentred"))


def test_within_group_comparisons_use_the_groups_own_models(inputs, pooled):
    table, models, _ = inputs
    stroke = table[table.group == "stroke"]
    own = fit_lmm(stroke, "kld_EE ~ target", "subject")
    a51 = ch3.table_a5_1(models)
    emm = own.emmeans("target").set_index("target")["estimate"]
    assert a51.loc["EE KLD", "NC"] == pytest.approx(emm["NC"])
    nc_fc = own.pairwise("target").set_index(["level_1", "level_2"]).loc[("NC", "FC")]
    assert a51.loc["EE KLD", "NC - FC"] == pytest.approx(nc_fc["estimate"])
    assert a51.loc["EE KLD", "NC-FC p"] == pytest.approx(nc_fc["p_adj"])
    p51 = ch3.table_a5_1(pooled)
    emm_pooled = models.fits["kld_EE"].emmeans(["group", "target"]).set_index(["group", "target"])["estimate"]
    assert p51.loc["EE KLD", "NC"] == pytest.approx(emm_pooled[("stroke", "NC")])
    # the control KLD SD is far smaller: the separate model's intervals for controls are narrower
    sep = ch3.within_group_means(models, "kld_EE", "control")
    pool = ch3.within_group_means(pooled, "kld_EE", "control")
    assert (sep["upper"] - sep["lower"]).max() < (pool["upper"] - pool["lower"]).min()


def test_kenward_roger_choice_changes_df_not_estimates(inputs):
    table, models, _ = inputs
    kr = ch3.fit_ch3_models(table, ch3.THESIS_ANALYSIS.replace(ddf="kenward-roger"))
    a, b = models.anova("mas_EE").set_index("term"), kr.anova("mas_EE").set_index("term")
    assert not np.allclose(a["den_df"], b["den_df"])
    assert ch3.table_a5_1(kr).loc["EE KLD", "NC"] == pytest.approx(ch3.table_a5_1(models).loc["EE KLD", "NC"])


def test_exclusion_refit_and_excluded_subjects(inputs, sensitivity):
    table, _, _ = inputs
    models = sensitivity.models["thesis reading"]
    assert models.choice.refit_without == "S07"
    assert set(models.without) == {"kld_EE", "kld_SA", "kld_SE"}
    assert models.without["kld_EE"].n_groups == 13
    found = findings(table, models)
    assert found.loc["kld_EE_group_without_s5", "shown"] == True  # noqa: E712 (numpy bool)
    dropped = sensitivity.models["without S07"]
    assert dropped.fits["kld_EE"].n_groups == 13 and not dropped.without
    assert findings(table, dropped).loc["kld_EE_group_without_s5", "shown"] == True  # noqa: E712


def test_singular_fits_are_flagged_in_tables(inputs):
    table, _, _ = inputs
    flat = table.copy()
    stroke = flat.group == "stroke"
    noise = pd.Series(np.random.default_rng(1).normal(0, 1, stroke.sum()), index=flat.index[stroke])
    # every stroke subject with the same mean SA KLD: the subject variance is estimated as 0
    flat.loc[stroke, "kld_SA"] = 10 + noise - noise.groupby(flat.loc[stroke, "subject"]).transform("mean")
    models = ch3.fit_ch3_models(flat)
    assert models.fits["stroke_kld_SA"].singular
    anova = ch3.anova_table(models)
    assert bool(anova.loc["stroke_kld_SA | target", "singular"])
    notes = ch3.singular_notes(models)
    assert any(n.startswith("stroke_kld_SA: singular fit: subject SD estimated as 0") for n in notes)
    assert "singular" in findings(flat, models).loc["a5_sa_kld", "flags"]


def test_ordinal_variants_and_their_flags(inputs):
    table, _, _ = inputs
    variants, failed = ch3.fit_ordinal_variants(table)
    models = ch3.Ch3Models(ordinal_variants=variants, failed=failed)
    # 8 subjects, 4 grades: one row per subject separates the grades, so that variant has no finite estimate
    assert set(models.ordinal_variants) == set(ch3.ORDINAL_VARIANTS) - {"per subject"}
    assert "no finite estimate" in models.failed["ordinal_mas (per subject)"]
    out = ch3.ordinal_table(models)
    assert out.loc["rows | kld_EE", "n_obs"] == 32
    assert out.loc["rows, cluster-robust | kld_EE", "n_clusters"] == 8
    assert out.loc["rows | kld_EE", "estimate"] == pytest.approx(out.loc["rows, cluster-robust | kld_EE", "estimate"])
    # MAS is constant within a subject: the random intercept absorbs it
    mixed = models.ordinal_variants["random intercept"]
    assert not mixed.estimable and not out.loc["random intercept | kld_EE", "trusted"]
    assert "not estimable" in out.loc["random intercept | kld_EE", "issue"]
    assert out.loc["rows | kld_EE", "trusted"] == (out.loc["rows | kld_EE", "issue"] == "")


def test_choice_validation():
    with pytest.raises(ValueError, match="mas must be"):
        ch3.AnalysisChoice(mas="ordinal")
    with pytest.raises(ValueError, match="ordinal must be one of"):
        ch3.AnalysisChoice(ordinal="probit")


# ---- sensitivity


def test_sensitivity_table_has_every_finding_under_every_choice(sensitivity):
    from stgmm_lib.stroke.sensitivity import analysis_choices
    from stgmm_lib.stroke.verdicts import FINDINGS

    wide = sensitivity.table()
    labels = [c.label for c in sensitivity.choices]
    assert labels[0] == "thesis reading" and "MAS numeric" in labels and "without S07" in labels
    assert [c.label for c in analysis_choices("S05")] == [
        "thesis reading", "MAS numeric", "uncentred covariates", "MAS numeric, uncentred",
        "pooled group x target models", "Kenward-Roger df", "without S05", "ordinal: cluster-robust SE",
        "ordinal: one row per subject", "ordinal: random intercept"]
    assert list(wide.index) == [f.key for f in FINDINGS]
    assert list(wide.columns) == ["section", "thesis", *labels, "changes under"]
    assert wide["thesis reading"].str.match(r"^(yes|no|n/a)[†‡]*: ").all()
    # a choice that does not enter a finding's models leaves it unchanged, marked "="
    assert (wide.loc["kld_EE_group", ["MAS numeric", "uncentred covariates", "ordinal: one row per subject"]]
            == "=").all()
    assert (wide.loc["mas_biceps", [c for c in labels if c.startswith("ordinal:")]] == "=").all()
    assert wide.loc["ordinal", "ordinal: random intercept"].startswith("n/a‡: random intercept not estimable")
    compact = sensitivity.table(compact=True)
    assert compact.loc["kld_EE_group", "thesis reading"] == "yes"


def test_sensitivity_verdicts_are_computed_from_the_data(inputs, sensitivity):
    """'changes under' lists exactly the choices whose verdict differs; flipping the data flips the verdict."""
    from stgmm_lib.stroke.sensitivity import analysis_choices, run_sensitivity

    table, _, _ = inputs
    v = sensitivity.verdicts
    for key in v["key"].unique():
        ref = v[(v.key == key) & (v.choice == "thesis reading")]["shown"].iloc[0]
        changed = {c for c, s in v[v.key == key][["choice", "shown"]].itertuples(index=False) if s != ref}
        assert set(sensitivity.changes(key)) == changed
    reversed_table = table.copy()
    stroke = reversed_table.group == "stroke"
    reversed_table.loc[stroke, "kld_EE"] = 1.0 + 0.01 * np.arange(stroke.sum())  # stroke now below control
    flipped = run_sensitivity(reversed_table, analysis_choices("S07")[:1], progress=False)
    assert flipped.survival().loc["kld_EE_group", "thesis reading"].startswith("no")
    lines = sensitivity.summary_lines()
    assert len(lines) == len(sensitivity.choices) - 1 and lines[0].startswith("MAS numeric: changes ")


# ---- figures


def test_figure_9_has_one_point_per_subject_and_figure_10_says_where_its_intervals_come_from(inputs, pooled):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stgmm_lib.stroke.figures import figure_10_caption, plot_mas_fma, plot_measures

    table, models, _ = inputs
    fig = plot_mas_fma(table)
    n_subjects = table.loc[table.group == "stroke", "subject"].nunique()
    for ax in fig.axes:
        assert sum(len(c.get_offsets()) for c in ax.collections) == n_subjects
    assert "n = 2" in fig.axes[0].get_xticklabels()[0].get_text()
    plt.close(fig)
    fig = plot_measures(models)
    emm = ch3.within_group_means(models, "Time", "control").set_index("target")
    line = fig.axes[0].containers[0].lines[0]  # the control group's means
    np.testing.assert_allclose(np.asarray(line.get_ydata(), float), emm.loc[list(ch3.TARGETS), "estimate"].to_numpy())
    plt.close(fig)
    assert "each group's own mixed model" in figure_10_caption(models)
    assert "pooled group x target" in figure_10_caption(pooled)


def test_fma_covariate_finding_reads_the_models_final_angle_terms(inputs):
    """The FMA models of SA and SE take the shoulder final angle in the thesis's form; the finding must test that
    term (a p-value for every joint), not the pipeline's column, which is no term of those models."""
    table, models, _ = inputs
    for j in ch3.KLD_JOINTS:
        assert ch3.MEASURES[f"{j} FA"] in models.anova(f"fma_{j}").set_index("term").index
    detail = findings(table, models).loc["fma_covariates", "regenerated"]
    assert detail.count("FA p = ") == 3 and "n/a" not in detail, detail


def test_readings_figure_shows_each_reading_with_the_models():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    from data_synth.toy_trials import reach_like_trials
    from stgmm_lib.stroke import READINGS
    from stgmm_lib.stroke.figures import plot_readings
    from stgmm_lib.stroke.subject_models import fit_subject_models

    frames = []
    for subject, group, duration in (("C01", "control", 0.7), ("S01", "stroke", 2.0)):
        points, trials = reach_like_trials(4, 30, random_state=len(frames), return_trials=True)
        frames.append(pd.DataFrame({"subject": subject, "group": group, "joint": "EE", "target": "FC",
                                    "trial": trials, "t": points[:, 0], "time": points[:, 0] * duration,
                                    "value": 2 * points[:, 1] - 1}))
    seconds_points = pd.concat(frames, ignore_index=True)
    readings = {"previous": seconds_points, "cohort-scale": seconds_points.assign(time=seconds_points["t"])}
    models = {name: fit_subject_models(table, reading=READINGS[name].replace(k_range=range(2, 3)), joints=("EE",),
                                       n_jobs=1, progress=False) for name, table in readings.items()}
    fig = plot_readings({READINGS[name]: table for name, table in readings.items()},
                        {"control": "C01", "stroke": "S01"}, joint="EE", target="FC", models=models)
    seconds, normalised = fig.axes
    assert "(s)" in seconds.get_xlabel() and "normalised" in normalised.get_xlabel()
    assert len(normalised.lines) == 8, "one line per trial of each subject"
    assert len(seconds.lines) == 9, "and a legend entry for the components"
    assert sum(isinstance(p, Ellipse) for p in normalised.patches) == 4, "2 components per subject"
    assert max(line.get_xdata().max() for line in seconds.lines if len(line.get_xdata())) == pytest.approx(2.0, abs=0.05)
    plt.close(fig)
