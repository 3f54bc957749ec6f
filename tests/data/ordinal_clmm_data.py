"""Generate ordinal_clmm_data.csv: 20 subjects x 4 rows, a 4-grade response with a subject effect.

Run from the repository root: python tests/data/ordinal_clmm_data.py
"""
import numpy as np
import pandas as pd

rng = np.random.default_rng(2017)
rows = []
for s in range(20):
    u = rng.normal(0.0, 1.2)
    for t in range(4):
        fa = rng.normal(100.0, 15.0)
        time = rng.uniform(0.6, 2.6)
        kld = rng.gamma(2.0, 12.0)
        eta = -0.02 * (fa - 100.0) + 0.6 * time + 0.05 * kld + u
        cut = np.array([0.5, 2.0, 3.5])
        grade = ["0", "1", "1+", "2"][int(np.sum(eta + rng.logistic() > cut))]
        rows.append(dict(subject=f"S{s + 1:02d}", mas=grade, fa=round(fa, 3), time=round(time, 4), kld=round(kld, 3)))
pd.DataFrame(rows).to_csv("tests/data/ordinal_clmm_data.csv", index=False)
