"""The figures of notebook 07: trailing means from the first trial, both groupings on Figure 18."""

import matplotlib

matplotlib.use("Agg")

from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from stgmm_lib.rl import figure_learning_curves, figure_trials_beside_thesis, trailing_mean


def test_trailing_mean_starts_at_the_first_value():
    np.testing.assert_allclose(trailing_mean(np.array([1.0, 3.0, 5.0, 7.0]), 2), [1.0, 2.0, 4.0, 6.0])
    np.testing.assert_allclose(trailing_mean(np.arange(5.0), 10), [0.0, 0.5, 1.0, 1.5, 2.0])


def _result(goal, algorithm, returns, events=()):
    """What the figure reads of an AdaptationResult."""
    return SimpleNamespace(goal=goal, algorithm=algorithm, trials=len(returns),
                           returns=np.asarray(returns, dtype=float), events=list(events))


def test_learning_curves_draw_every_trial_and_the_time_out_level():
    results = {("B1", a): _result("B1", a, [-3000.0, -2000.0, -500.0]) for a in ("Dynamic_AS", "Static_AS")}
    results[("A2", "Dynamic_AS")] = _result("A2", "Dynamic_AS", [-10_000.0] * 30 + [-900.0], [(20, "J5 added")])
    results[("A2", "Static_AS")] = _result("A2", "Static_AS", [-10_000.0] * 40, [(30, "abort, J2 added")])
    fig = figure_learning_curves(results, ["B1", "A2"], timeout_return={"B1": -3250.0, "A2": -10_000.0}, window=25)
    dynamic = fig.axes[0]
    b1 = dynamic.lines[0]
    np.testing.assert_allclose(b1.get_xdata(), [1, 2, 3])
    np.testing.assert_allclose(b1.get_ydata(), [-3000.0, -2500.0, -5500.0 / 3])
    levels = [line.get_ydata()[0] for line in dynamic.lines if list(line.get_xdata()) == [0, 1]]
    events = [line.get_xdata()[0] for line in dynamic.lines if list(line.get_ydata()) == [0, 1]]
    assert levels == [-3250.0, -10_000.0] and events == [20]
    plt.close(fig)


def test_figure_18_labels_both_groupings():
    rows = {}
    for algorithm in ("Dynamic_AS", "Static_AS"):
        for goal in ("B1", "A2"):
            rows[f"{algorithm} | {goal}"] = {"trials mean (simulation)": 10.0, "trials sd (simulation)": np.nan,
                                             "trials mean (thesis)": 700.0, "trials sd (thesis)": 3.0}
    fig = figure_trials_beside_thesis(pd.DataFrame.from_dict(rows, orient="index"), ["B1", "A2"],
                                      needs_principal=["A2"], thesis_non_principal=["A2"])
    labels = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert labels == ["B1\nsim.: non-principal\nthesis: principal", "A2\nsim.: principal\nthesis: non-principal"]
    plt.close(fig)
