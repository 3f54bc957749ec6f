"""Chapter-3 statistics on a small made-up cohort with known effects; table labels match the thesis values file."""

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.stroke import analysis as ch3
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
    found = ch3.findings(table, models)
    for key in ("EE KLD: stroke above control (group effect; estimated difference)",
                "Time: stroke movement time above control", "Trunk: stroke trunk displacement above control",
                "EE KLD related to Biceps MAS (higher MAS, higher KLD)"):
        assert found.loc[key, "shown"], key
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
                         "t_s": points[:, 0], "value": points[:, 1]})
    fit = fit_gmm(points, k_range=range(2, 4), random_state=0)
    model = SubjectModel("S01", "stroke", "EE", "NC", fit.gmm, fit.k, pd.Series(dtype=float), 4, len(points))
    fig = plot_gmm_example(model, tidy)
    ellipses = [p for p in fig.axes[0].patches if isinstance(p, Ellipse)]
    assert len(ellipses) == fit.gmm.n_components
    widths = sorted(e.get_linewidth() for e in ellipses)
    assert widths[0] < widths[-1] or np.allclose(fit.gmm.weights, fit.gmm.weights[0])  # width grows with weight
    assert "angle" in fig.axes[0].get_ylabel() and "time" in fig.axes[0].get_xlabel()
    plt.close(fig)
