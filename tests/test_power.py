"""Power by simulation: the Monte Carlo SE, analytic power matched, the level held, cache and parallel runs.

The analytic cases: the two-sided two-sample t test (noncentral t, checked against statsmodels' power routine),
and the group test of a balanced random-intercept model, which is the two-sample t test of the subject means on
2n - 2 df (Satterthwaite and Kenward-Roger both give those df in a balanced design).
"""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from data_synth.effects import MEAN_PARAMETERS, planted_effect
from data_synth.movements import GeneratorParameters
from stgmm_lib.stats import (
    LmmDesign,
    TwoSampleDesign,
    analyse_lmm,
    compare_power,
    critical_slope,
    fit_lmm,
    level_check,
    lmm_design,
    mc_se,
    monotone_check,
    paired_t_power,
    replicate_power,
    reps_for_se,
    simulate_power,
    smallest_analytic_n,
    smallest_n,
    standardized_difference,
    two_sample_power,
)

TARGETS = ("NC", "FC", "FCL", "FIL")


def _within(estimate, expected, se, n_se=3.0):
    return abs(estimate - expected) <= n_se * se


def test_mc_se_is_the_binomial_standard_error():
    assert mc_se(0.3, 100) == pytest.approx(math.sqrt(0.3 * 0.7 / 100))
    np.testing.assert_allclose(mc_se([0.0, 0.5, 1.0], [10, 400, 10]), [0.0, 0.025, 0.0])
    assert reps_for_se(0.01) == 2500 and reps_for_se(0.01, 0.05) == 475
    # the spread of many independent power estimates is the formula's
    rng = np.random.default_rng(0)
    estimates = rng.binomial(200, 0.3, size=20_000) / 200
    assert estimates.std() == pytest.approx(mc_se(0.3, 200), rel=0.03)
    with pytest.raises(ValueError):
        mc_se(1.2, 10)
    with pytest.raises(ValueError):
        reps_for_se(0.0)


def test_two_sample_power_is_the_noncentral_t_power():
    from statsmodels.stats.power import TTestIndPower

    for d, n in [(1.0, 10), (0.5, 30), (0.2, 8), (1.5, 4)]:
        assert two_sample_power(d * 3.0, 3.0, n) == pytest.approx(
            TTestIndPower().power(effect_size=d, nobs1=n, alpha=0.05), rel=1e-6)
    assert two_sample_power(0.0, 1.0, 12) == pytest.approx(0.05)
    assert standardized_difference([1, 3], [1, 1], 10, [3, 5], [1, 1], 10) == pytest.approx(2.0)


def test_simulated_two_sample_power_matches_the_analytic_power():
    design = TwoSampleDesign(baseline=700.0, sds=(5.0, 5.0))
    result = simulate_power(design, [5, 10], [0.0, 5.0], n_reps=300, seed=3, block=100, progress=False)
    table = result.table.set_index(["effect", "n_per_group"])
    for n in (5, 10):
        row = table.loc[(5.0, n)]
        assert row["se"] == pytest.approx(mc_se(row["power"], 300))
        assert _within(row["power"], two_sample_power(5.0, 5.0, n), row["se"])
        assert row["den_df"] == 2 * n - 2
    assert level_check(result.table)["holds"].all()
    assert monotone_check(result.table).empty


def test_paired_runs_have_the_power_of_their_differences():
    design = TwoSampleDesign(baseline=0.0, sds=(1.0, 1.0), correlation=0.9)
    assert design.difference_sd == pytest.approx(math.sqrt(0.2))
    result = simulate_power(design, [6], [0.5], n_reps=300, seed=1, block=300, progress=False)
    row = result.table.iloc[0]
    from statsmodels.stats.power import TTestPower

    expected = TTestPower().power(effect_size=0.5 / design.difference_sd, nobs=6, alpha=0.05)
    assert paired_t_power(0.5, design.difference_sd, 6) == pytest.approx(expected, rel=1e-6)
    assert row["ddf"] == "paired t" and _within(row["power"], expected, row["se"])


def test_smallest_analytic_n_finds_the_first_size_that_reaches_the_target():
    power = lambda n: two_sample_power(0.5, 1.0, n)  # noqa: E731
    n = smallest_analytic_n(power, 0.8)
    assert power(n) >= 0.8 > power(n - 1) and n == 64  # the textbook 64 per group for d = 0.5
    assert smallest_analytic_n(lambda n: 0.01, n_max=1000) is None


def test_lmm_group_test_has_the_power_of_the_subject_means_t_test():
    design = LmmDesign(targets=TARGETS, baseline=(10.0, 12.0, 13.0, 11.0), profile=(1.0,) * 4,
                       sigma_subject=2.0, sigma_residual=1.0)
    result = simulate_power(design, [6], [0.0, 3.0], n_reps={0.0: 120, 3.0: 120}, seed=5, block=40, progress=False)
    table = result.table.set_index(["effect", "ddf"])
    sd_mean = math.sqrt(2.0**2 + 1.0**2 / 4)
    expected = two_sample_power(3.0, sd_mean, 6)
    for ddf in ("satterthwaite", "kenward-roger"):
        row = table.loc[(3.0, ddf)]
        assert _within(row["power"], expected, row["se"]), (ddf, row["power"], expected)
        assert row["den_df"] == pytest.approx(10.0)
    assert level_check(result.table)["holds"].all()


def test_results_do_not_depend_on_blocks_jobs_or_the_cache(tmp_path, monkeypatch):
    design = TwoSampleDesign(baseline=0.0, sds=(1.0, 2.0))
    first = simulate_power(design, [4, 8], [0.0, 1.0], n_reps=30, seed=2, block=7, cache_dir=tmp_path,
                           progress=False)
    other = simulate_power(design, [4, 8], [0.0, 1.0], n_reps=30, seed=2, block=30, n_jobs=2, progress=False)
    pd.testing.assert_frame_equal(first.replicates, other.replicates)
    # a grid with another size keeps the replicates of the shared cells
    larger = simulate_power(design, [4, 8, 16], [0.0, 1.0], n_reps=30, seed=2, block=30, progress=False)
    shared = larger.replicates[larger.replicates["n_per_group"] != 16].reset_index(drop=True)
    pd.testing.assert_frame_equal(shared, first.replicates)
    entries = sorted(tmp_path.glob("power_*.json"))
    assert len(entries) == 2 * 2 * 5
    # another design: other entries
    simulate_power(TwoSampleDesign(baseline=0.0, sds=(1.0, 3.0)), [4], [0.0], n_reps=7, seed=2, block=7,
                   cache_dir=tmp_path, progress=False)
    assert len(list(tmp_path.glob("power_*.json"))) == len(entries) + 1
    monkeypatch.setattr(TwoSampleDesign, "analyse", lambda self, frame: pytest.fail("recomputed a cached block"))
    again = simulate_power(design, [4, 8], [0.0, 1.0], n_reps=30, seed=2, block=7, cache_dir=tmp_path,
                           progress=False)
    pd.testing.assert_frame_equal(again.table, first.table)


def test_a_failed_analysis_is_counted_not_hidden():
    design = LmmDesign(targets=("a", "b"), baseline=(0.0, 0.0), profile=(1.0, 1.0), sigma_subject=1.0,
                       sigma_residual=1.0, missing=0.45)
    result = simulate_power(design, [2], [0.0], n_reps=40, seed=0, block=40, progress=False)
    assert result.table["n_failed"].gt(0).all()
    assert (result.table["n_reps"] + result.table["n_failed"] == 40).all()


def test_lmm_design_from_a_pilot_fit_reproduces_its_cells():
    rng = np.random.default_rng(4)
    rows = [(f"{g}{i}", g, t) for g in ("control", "stroke") for i in range(8) for t in TARGETS]
    pilot = pd.DataFrame(rows, columns=["subject", "group", "target"])
    shift = {"NC": 0.0, "FC": 2.0, "FCL": 3.0, "FIL": 1.0}
    pilot["kld"] = (pilot["target"].map(shift) + 4.0 * (pilot["group"] == "stroke")
                    + pilot["subject"].map(dict(zip(pilot["subject"].unique(), rng.normal(0, 1.5, 16))))
                    + rng.normal(0, 1.0, len(pilot)))
    fit = fit_lmm(pilot, "kld ~ group * target", "subject")
    design = lmm_design(fit)
    cells = fit.emmeans(["group", "target"]).set_index(["group", "target"])["estimate"]
    assert design.groups == ("control", "stroke")
    for j, t in enumerate(design.targets):
        assert design.baseline[j] == pytest.approx(cells[("control", t)])
        assert design.baseline[j] + design.profile[j] == pytest.approx(cells[("stroke", t)])
    assert design.sigma_subject == fit.sigma_subject and design.icc == pytest.approx(
        fit.sigma_subject**2 / (fit.sigma_subject**2 + fit.sigma_residual**2))
    frame = design.with_effect(design.sigma_total).simulate(5, 1.0, np.random.default_rng(0))
    assert len(frame) == 40 and set(frame["group"]) == {"control", "stroke"}
    assert set(analyse_lmm(frame, design.formula, design.term)["tests"]) == {"satterthwaite", "kenward-roger"}


def test_critical_slope_and_the_covariate_design():
    x = np.array([0, 1, 1, 1.5, 2, 1, 1, 1.5])
    sxx = np.sum((x - x.mean()) ** 2)
    assert critical_slope(x, icc=0.0, n_targets=1) == pytest.approx(stats.t.ppf(0.975, 6) / math.sqrt(sxx))
    assert critical_slope(x, icc=0.5, n_targets=4) == pytest.approx(
        stats.t.ppf(0.975, 6) * math.sqrt((0.5 + 0.5 / 4) / sxx))
    design = LmmDesign(targets=TARGETS, baseline=(1.0, 2.0, 3.0, 4.0), profile=(1.0,) * 4, sigma_subject=1.0,
                       sigma_residual=1.0, groups=None, covariate=tuple(x))
    frame = design.simulate(10, 0.5, np.random.default_rng(1))
    assert design.formula == "y ~ x + target" and frame["subject"].nunique() == 10
    assert frame.groupby("subject")["x"].nunique().eq(1).all()
    with pytest.raises(ValueError, match="vary"):
        LmmDesign(targets=TARGETS, baseline=(0.0,) * 4, profile=(1.0,) * 4, sigma_subject=1.0, sigma_residual=1.0,
                  groups=None, covariate=(1.0, 1.0))


def test_replicate_power_uses_disjoint_cohorts_of_the_pool():
    rng = np.random.default_rng(7)
    pool = pd.DataFrame({"subject": [f"s{i}" for i in range(60)], "arm": ["a"] * 30 + ["b"] * 30,
                         "y": rng.normal(size=60)})
    seen = []

    def analyse(rows):
        seen.append(sorted(rows["subject"]))
        a, b = rows.loc[rows["arm"] == "a", "y"], rows.loc[rows["arm"] == "b", "y"]
        return {"tests": {"t": (float(stats.ttest_ind(a, b).pvalue), float(len(rows) - 2))}}

    result = replicate_power(pool, analyse, [4, 10], arm="arm", arms=("a", "b"), effect=0.0, methods=("t",),
                             progress=False)
    counts = result.table.set_index("n_per_group")["n_reps"]
    assert counts[4] == 7 and counts[10] == 3
    for n, count in ((4, 7), (10, 3)):
        cohorts = [c for c in seen if len(c) == 2 * n]
        assert len(cohorts) == count
        members = [s for c in cohorts for s in c]
        assert len(members) == len(set(members)), "cohorts of one size share a subject"


def test_reading_a_power_table():
    table = pd.DataFrame({
        "effect": [0.0] * 3 + [1.0] * 3, "ddf": ["s"] * 6, "n_per_group": [8, 16, 32] * 2,
        "power": [0.05, 0.12, 0.04, 0.3, 0.85, 0.6], "n_reps": [100] * 6})
    table["se"] = mc_se(table["power"], table["n_reps"])
    level = level_check(table).set_index("n_per_group")
    assert list(level["holds"]) == [True, False, True]
    assert list(level["verdict"]) == ["keeps alpha", "liberal", "keeps alpha"]
    assert level_check(table.assign(power=0.0))["verdict"].eq("conservative").all()
    empty = level_check(table.assign(n_reps=0, power=np.nan))  # no replicates: no band, no verdict of a level
    assert not empty["holds"].any() and empty["verdict"].eq("no replicates").all()
    assert level.loc[8, "upper"] == pytest.approx(0.05 + 3 * math.sqrt(0.05 * 0.95 / 100))
    drops = monotone_check(table)
    assert list(zip(drops["effect"], drops["n_small"], drops["n_large"])) == [(0.0, 16, 32), (1.0, 16, 32)]
    found = smallest_n(table).set_index("effect")
    assert found.loc[1.0, "n_per_group"] == 16 and found.loc[1.0, "power"] == 0.85
    assert np.isnan(found.loc[0.0, "n_per_group"])


def test_planted_effect_moves_only_the_stroke_means():
    shipped = GeneratorParameters.load()
    before = shipped.table.copy()
    assert planted_effect(shipped, 0.0).table.equals(shipped.table)
    full = planted_effect(shipped, 1.0).table
    pd.testing.assert_frame_equal(full.loc["stroke", list(MEAN_PARAMETERS)], shipped.table.loc["control",
                                  list(MEAN_PARAMETERS)])
    others = [c for c in shipped.table.columns if c not in MEAN_PARAMETERS]
    pd.testing.assert_frame_equal(full[others], shipped.table[others])
    pd.testing.assert_frame_equal(full.loc["control"], shipped.table.loc["control"])
    half = planted_effect(shipped, 0.5).table.loc[("stroke", "FC"), "time_s"]
    assert half == pytest.approx(0.5 * (shipped.table.loc[("stroke", "FC"), "time_s"]
                                        + shipped.table.loc[("control", "FC"), "time_s"]))
    pd.testing.assert_frame_equal(shipped.table, before)
    for bad in ({"fraction": 1.5}, {"fraction": 0.5, "names": ["elbow"]}, {"fraction": 0.5, "toward": "stroke"}):
        with pytest.raises(ValueError):
            planted_effect(shipped, **bad)


def test_pipeline_pool_writes_disjoint_arms_through_the_batch(tmp_path, monkeypatch):
    from stgmm_lib import workflow
    from stgmm_lib.workflow import REFERENCE_ARM, pipeline_pool
    from stgmm_lib.stroke import prepare_points

    shipped = GeneratorParameters.load()
    arms = {"calibrated": None, "recovered": planted_effect(shipped, 1.0)}
    kwargs = dict(arms=arms, n_per_arm=2, n_reference=2, seed=3, trials_per_target=2, chunk_size=2, progress=False)
    pool = pipeline_pool(tmp_path, **kwargs)
    by_arm = pool.subjects.groupby("arm")["subject"].apply(set)
    assert set(by_arm.index) == {REFERENCE_ARM, "calibrated", "recovered"}
    assert by_arm[REFERENCE_ARM] == {"C01", "C02"} and not by_arm["calibrated"] & by_arm["recovered"]
    assert (pool.subjects.loc[pool.subjects["arm"] != REFERENCE_ARM, "group"] == "stroke").all()
    assert pool.n_written == 6 * 4 * 2 and 0 < pool.n_analysed <= pool.n_written
    assert set(pool.segments["joint"]) == {"EE", "SA", "SE"} and set(pool.segments["arm"]) <= set(by_arm.index)
    points = prepare_points(pool.segments)  # the segments are what a reading turns into the models' points
    assert points.groupby(["subject", "target", "trial"]).ngroups == pool.n_analysed
    # the recovered arm moves as fast as the controls' parameters say (0.63-0.68 s), the calibrated one slower
    speed = pool.measures.groupby("arm")["movement_time_s"].median()
    assert speed["recovered"] < 0.9 < speed["calibrated"]
    assert len(list(tmp_path.glob("pool_*.npz"))) == 3
    monkeypatch.setattr(workflow, "_write_and_process", lambda *args: pytest.fail("rewrote a cached chunk"))
    again = pipeline_pool(tmp_path, **kwargs)
    pd.testing.assert_frame_equal(again.segments, pool.segments)
    with pytest.raises(ValueError, match="reference"):
        pipeline_pool(tmp_path, **{**kwargs, "arms": {REFERENCE_ARM: None}})


def test_compare_power_pools_the_two_rates():
    first = pd.DataFrame({"effect": [1.0, 1.0], "n_per_group": [4, 8], "ddf": ["s", "s"], "power": [0.3, 1.0],
                          "n_reps": [20, 20], "rejections": [6, 20]})
    second = first.assign(power=[0.5, 1.0], n_reps=[100, 100], rejections=[50, 100])
    for table in (first, second):
        table["se"] = mc_se(table["power"], table["n_reps"])
    out = compare_power(first, second, names=("pipeline", "model")).set_index("n_per_group")
    pooled = 56 / 120
    assert out.loc[4, "se_difference"] == pytest.approx(math.sqrt(pooled * (1 - pooled) * (1 / 20 + 1 / 100)))
    assert out.loc[4, "z"] == pytest.approx(-0.2 / out.loc[4, "se_difference"])
    assert out.loc[8, "z"] == 0.0 and out["agree"].all() and "power_pipeline" in out
