"""The vectorised variational KL between two sets of mixtures equals the pairwise function bit for bit, and the KL
pairs of the chapter-3 scores are cached per model row: a changed model recomputes only its own pairs."""

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.divergence import (
    MixtureStack,
    component_kl,
    inverse_cholesky,
    kl,
    symmetric_kl,
    symmetric_kl_matrix,
    variational_kl_matrix,
)
from stgmm_lib.mixture import GMM
from stgmm_lib.stroke.kl_pairs import CellModels, pair_matrices


def mixture(rng, k, d=2):
    a = rng.normal(size=(k, d, d)) * 0.3
    cov = a @ np.swapaxes(a, 1, 2) + 0.01 * np.eye(d)
    return GMM(rng.dirichlet(np.full(k, 2.0)), rng.normal(size=(k, d)), cov)


@pytest.fixture(scope="module")
def sets():
    rng = np.random.default_rng(3)
    rows = [mixture(rng, int(k)) for k in rng.integers(1, 31, 23)]
    cols = [mixture(rng, int(k)) for k in rng.integers(1, 31, 11)]
    return rows, cols


def test_matrix_equals_the_pairwise_function_exactly(sets):
    rows, cols = sets
    forward = variational_kl_matrix(rows, cols)
    sym = symmetric_kl_matrix(rows, cols)
    assert forward.shape == (23, 11)
    assert np.array_equal(forward, [[kl(p, q) for q in cols] for p in rows])
    assert np.array_equal(sym, [[symmetric_kl(p, q) for q in cols] for p in rows])


def test_a_block_does_not_depend_on_what_else_is_stacked(sets):
    rows, cols = sets
    full = symmetric_kl_matrix(MixtureStack(rows), MixtureStack(cols))
    part = symmetric_kl_matrix(rows[5:9] + rows[:1], cols[3:4] + cols[7:])
    assert np.array_equal(part, full[np.ix_([5, 6, 7, 8, 0], [3, 7, 8, 9, 10])])


def test_small_blocks_give_the_same_numbers(sets, monkeypatch):
    import stgmm_lib.divergence as divergence

    rows, cols = sets
    full = symmetric_kl_matrix(rows, cols)
    monkeypatch.setattr(divergence, "_BLOCK_ENTRIES", 50)  # one or two mixtures per block
    assert np.array_equal(symmetric_kl_matrix(rows, cols), full)


@pytest.mark.parametrize("d", [1, 2])
def test_written_out_component_formula_equals_einsum(d):
    rng = np.random.default_rng(d)
    p, q = mixture(rng, 40, d), mixture(rng, 30, d)
    inv_q = inverse_cholesky(q.cholesky)
    prod = np.einsum("bij,ajk->abik", inv_q, p.cholesky)
    diff = q.means[None] - p.means[:, None]
    z = np.einsum("bij,abj->abi", inv_q, diff)
    ref = np.maximum(0.5 * (np.einsum("abik,abik->ab", prod, prod) + np.einsum("abi,abi->ab", z, z) - d
                            + q.log_det[None] - p.log_det[:, None]), 0.0)
    assert np.array_equal(component_kl(p.means, p.cholesky, p.log_det, q.means, inv_q, q.log_det), ref)


def test_three_dimensional_mixtures_and_identity():
    rng = np.random.default_rng(7)
    ps = [mixture(rng, k, 3) for k in (1, 4, 4)]
    sym = symmetric_kl_matrix(ps, ps)
    assert np.array_equal(sym, [[symmetric_kl(p, q) for q in ps] for p in ps])
    assert np.allclose(np.diag(sym), 0.0, atol=1e-12)


def test_stack_validates():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="at least one"):
        MixtureStack([])
    with pytest.raises(ValueError, match="different dimensions"):
        MixtureStack([mixture(rng, 2, 2), mixture(rng, 2, 3)])
    with pytest.raises(ValueError, match="not stgmm_lib"):
        MixtureStack(["model"])


def _cell(gmms, controls):
    names = sorted(gmms)
    keys = {s: f"key-{s}-{id(g)}" for s, g in gmms.items()}
    return CellModels("EE", "NC", tuple(names), tuple(controls), gmms, keys)


def test_pairs_are_cached_per_row_and_only_changed_pairs_recomputed(tmp_path):
    rng = np.random.default_rng(11)
    names = [f"c{i}" for i in range(4)] + [f"s{i}" for i in range(5)]
    gmms = {s: mixture(rng, int(rng.integers(1, 8))) for s in names}
    controls = names[:4]
    cold, n_cold = pair_matrices([_cell(gmms, controls)], cache_dir=tmp_path, progress=False)
    mat = cold[("EE", "NC")]
    assert n_cold == 9 * 4 - 4  # every subject against every control, a control not with itself
    assert np.isnan(mat.loc["c1", "c1"]) and mat.loc["s2", "c1"] == symmetric_kl(gmms["s2"], gmms["c1"])
    assert len(list(tmp_path.glob("klrow_*.json"))) == 9

    warm, n_warm = pair_matrices([_cell(gmms, controls)], cache_dir=tmp_path, progress=False)
    assert n_warm == 0
    pd.testing.assert_frame_equal(warm[("EE", "NC")], mat)

    changed = dict(gmms, c2=mixture(rng, 3))  # a new model of one control: a new key
    again, n_again = pair_matrices([_cell(changed, controls)], cache_dir=tmp_path, progress=False)
    assert n_again == (4 - 1) + (9 - 1)  # its own row against the other controls, its column in every other row
    expected = pd.DataFrame([[np.nan if s == c else symmetric_kl(changed[s], changed[c]) for c in controls]
                             for s in names], index=mat.index, columns=mat.columns)
    pd.testing.assert_frame_equal(again[("EE", "NC")], expected, check_exact=True)


def test_other_methods_go_pair_by_pair():
    rng = np.random.default_rng(2)
    gmms = {s: mixture(rng, 2) for s in ("c0", "c1", "s0")}
    mats, _ = pair_matrices([_cell(gmms, ["c0", "c1"])], method="matched_bound", progress=False)
    assert mats[("EE", "NC")].loc["s0", "c1"] == symmetric_kl(gmms["s0"], gmms["c1"], method="matched_bound")
