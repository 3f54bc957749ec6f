import numpy as np
import pytest

from stgmm_lib.thesis.errata import gaussian_integral_on_grid, gmr_printed_forms
from data_synth.toy_trials import reach_like_trials
from stgmm_lib.gmr import regress
from stgmm_lib.mixture import GMM, fit_gmm


@pytest.mark.parametrize("n_space", [1, 2])
def test_printed_normaliser_integrates_to_two_pi_to_minus_n_over_2(n_space):
    assert gaussian_integral_on_grid(n_space, printed=False) == pytest.approx(1.0, abs=1e-6)
    assert gaussian_integral_on_grid(n_space, printed=True) == pytest.approx((2 * np.pi) ** (-n_space / 2), rel=1e-6)
    with pytest.raises(ValueError, match="n_space"):
        gaussian_integral_on_grid(3, printed=True)


@pytest.fixture(scope="module")
def reach_gmm():
    return fit_gmm(reach_like_trials(8, 60, random_state=1), k_range=range(3, 9), random_state=0).gmm


def test_corrected_forms_equal_regress(reach_gmm):
    t = np.linspace(0.0, 1.0, 57)
    for mixing, covariance in (("total", "total"), ("calinon", "calinon")):
        mean, var = gmr_printed_forms(reach_gmm, t, mixing=mixing)
        ref_mean, ref_cov = regress(reach_gmm, t, covariance=covariance)
        np.testing.assert_allclose(mean, ref_mean[:, 0], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(var, ref_cov[:, 0, 0], rtol=1e-10, atol=1e-14)


def test_printed_forms_change_what_the_errata_say():
    # one tilted Gaussian: printed mean has slope 1, printed variance adds the explained part
    g = GMM([1.0], [[0.5, 2.0]], [[[0.04, 0.02], [0.02, 0.09]]])
    t = np.array([0.3, 0.7])
    mean, var = gmr_printed_forms(g, t, printed_mean=True, printed_var=True)
    np.testing.assert_allclose(mean, 2.0 + (t - 0.5))
    np.testing.assert_allclose(var, 0.09 + 0.02**2 / 0.04)
    # without weights, two components at the same time get equal responsibilities
    g2 = GMM([0.9, 0.1], [[0.5, 0.0], [0.5, 1.0]], [np.eye(2) * 0.01, np.eye(2) * 0.01])
    assert gmr_printed_forms(g2, [0.5], weights=False)[0][0] == pytest.approx(0.5)
    assert gmr_printed_forms(g2, [0.5])[0][0] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="mixing"):
        gmr_printed_forms(g2, [0.5], mixing="sum")
    with pytest.raises(ValueError, match="2-D"):
        gmr_printed_forms(GMM([1.0], [[0.0]], [[[1.0]]]), [0.5])


def test_printed_eq_a3_4_equals_the_corrected_form_only_for_unturned_sensors():
    from scipy.spatial.transform import Rotation

    from stgmm_lib.stroke import JointCentreResult, centre_positions
    from stgmm_lib.thesis import centre_error_printed

    c, l = np.array([15.0, 0.0, -4.0]), np.array([-1.0, 0.0, 4.5])
    p_parent, p_child = np.array([[0.0, 20.0, -30.0]]), np.array([[1.0, 20.0, -45.0]])
    result = JointCentreResult(c, l, np.zeros(1), np.ones(6), False)
    identity = np.eye(3)[None]
    from_c, from_l = centre_positions(result, identity, p_parent, identity, p_child)
    np.testing.assert_allclose(centre_error_printed(c, l, p_parent, p_child), np.linalg.norm(from_c - from_l, axis=1))
    turned = Rotation.from_euler("ZYX", [40.0, 20.0, -70.0], degrees=True).as_matrix()[None]
    from_c, from_l = centre_positions(result, identity, p_parent, turned, p_child)
    corrected = np.linalg.norm(from_c - from_l, axis=1)
    assert abs(centre_error_printed(c, l, p_parent, p_child)[0] - corrected[0]) > 1.0
    with pytest.raises(ValueError, match="shape"):
        centre_error_printed(c[:2], l, p_parent, p_child)


def test_the_printed_table_a3_1_has_totals_below_coordinates_and_a_table_of_means_never():
    import pandas as pd

    from stgmm_lib.thesis import load_reference, totals_below_coordinates

    printed = load_reference().query("table_id == 'table_a3_1'").pivot(index="row", columns="column", values="value")
    check = totals_below_coordinates(printed)
    assert check["total below a coordinate"].all()
    assert check.loc["Elbow center", "coordinate"] == "X error [cm]" and check.loc["Elbow center", "total"] == 2.57
    rng = np.random.default_rng(3)
    diffs = rng.normal(size=(36, 3, 2))  # 36 postures, 3 coordinates, 2 joints
    means = pd.DataFrame(np.vstack([np.abs(diffs).mean(axis=0), np.linalg.norm(diffs, axis=1).mean(axis=0)]),
                         index=["X error [cm]", "Y error [cm]", "Z error [cm]", "Total error [cm]"], columns=["a", "b"])
    assert not totals_below_coordinates(means)["total below a coordinate"].any()
    with pytest.raises(ValueError, match="Total error"):
        totals_below_coordinates(means.drop(index="Total error [cm]"))
