"""Largest relative difference between stgmm_lib.stats.mixed and the stored R outputs, per design and df method.

Compares the type III tables (F, denominator df, p) and the marginal means and Holm-adjusted pairs (estimate, SE,
df, adjusted p) of every model of ch3_models_reference.R with the values in ch3_models_reference_anova.csv and
ch3_models_reference_emmeans.csv. Run from the repository root: python tests/data/compare_with_r.py
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from test_mixed import CH3_MODELS, _ch3_data, _python_emmeans  # noqa: E402

from stgmm_lib.stats.mixed import fit_lmm  # noqa: E402

DATA = Path(__file__).parent


def _relative(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def main() -> None:
    anova = pd.read_csv(DATA / "ch3_models_reference_anova.csv")
    emm = pd.read_csv(DATA / "ch3_models_reference_emmeans.csv")
    rows = []
    for model_id in CH3_MODELS:
        formula, data = _ch3_data(model_id)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fit = fit_lmm(data, CH3_MODELS[model_id][0], "subject")
        for r_ddf, py_ddf in (("Satterthwaite", "satterthwaite"), ("Kenward-Roger", "kenward-roger")):
            ref = anova[(anova["model"] == model_id) & (anova["ddf"] == r_ddf)].set_index("term")
            table = fit.anova(ddf=py_ddf).set_index("term").loc[ref.index]
            err_anova = max(_relative(table[c], ref[c]) for c in ("den_df", "F", "p"))
            err_emm = 0.0
            for kind, expected in emm[(emm["model"] == model_id) & (emm["ddf"] == py_ddf)].groupby("kind"):
                got = _python_emmeans(fit, kind, py_ddf).loc[expected["label"]]
                cols = ["estimate", "se", "df"] + (["p_adj"] if kind == "pairs holm" else [])
                err_emm = max(err_emm, *(_relative(got[c], expected[c]) for c in cols))
            rows.append({"design": model_id, "formula": formula, "ddf": py_ddf, "type III table": err_anova,
                         "marginal means and pairs": err_emm})
    out = pd.DataFrame(rows)
    with pd.option_context("display.width", 200, "display.max_colwidth", 70, "display.float_format", "{:.1e}".format):
        print(out.to_string(index=False))


if __name__ == "__main__":
    main()
