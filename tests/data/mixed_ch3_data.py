"""Generate mixed_ch3_data.csv: the stroke-group structure of thesis 3.6 (16 subjects x 4 targets, 7 rows missing).

Run from the repository root: python tests/data/mixed_ch3_data.py
"""
import numpy as np, pandas as pd
rng = np.random.default_rng(20170)
n = 16
biceps = np.array(["0"] + ["1"] * 6 + ["1+"] * 7 + ["2"] * 2)
triceps = np.array(["0", "1", "0", "1+", "0", "1", "0", "1", "1+", "0", "1", "0", "1+", "1", "0", "1"])
score = {"0": 0.0, "1": 1.0, "1+": 1.5, "2": 2.0}
fma = rng.integers(12, 50, n)
targets = ["NC", "FC", "FCL", "FIL"]
t_eff = {"NC": 0.0, "FC": 9.0, "FCL": 11.0, "FIL": 3.0}
rows = []
for i in range(n):
    b = score[biceps[i]]; u = rng.normal(0, 5); usa = rng.normal(0, 4)
    base_time = rng.uniform(1.2, 2.6)
    for t in targets:
        time = base_time + rng.normal(0, 0.25)
        fa_ee = 95 + (10 if t != "NC" else 0) - 8 * b + rng.normal(0, 7)
        fa_sa = 85 + {"NC": 0, "FC": -3, "FCL": -9, "FIL": 5}[t] + rng.normal(0, 15)
        kld_ee = 6 + 7 * b + t_eff[t] * (0.5 + 0.6 * b) + 4 * time - 0.15 * (fa_ee - 100) + u + rng.normal(0, 5)
        kld_sa = 10 + 0.1 * (50 - fma[i]) + 0.7 * t_eff[t] + 5 * time + 0.08 * (fa_sa - 85) * time + usa + rng.normal(0, 4)
        rows.append(dict(subject=f"P{i + 1:02d}", target=t, mas_biceps=biceps[i], mas_triceps=triceps[i],
                         fma=int(fma[i]), time=round(time, 4), fa_EE=round(fa_ee, 3), fa_SA=round(fa_sa, 3),
                         kld_EE=round(kld_ee, 4), kld_SA=round(kld_sa, 4)))
d = pd.DataFrame(rows)
drop = [5, 14, 22, 31, 41, 50, 59]  # unbalanced: seven subject x target rows missing
d = d.drop(index=drop).reset_index(drop=True)
assert d.loc[d.mas_biceps == "0"].shape[0] == 4
d.to_csv("tests/data/mixed_ch3_data.csv", index=False)
print(d.groupby("target").size(), d.subject.value_counts().value_counts())
