"""Analytic layer: coefficients, matrices and eigenvalues against docs/model.md section 2.4."""

import numpy as np
import pytest

from hfv_gym import dynamic_coefficients, flight_path_angle, linear_model, make_params, outputs
from hfv_gym.plant import normal_overload

EXPECTED_TABLE2 = {  # docs/model.md section 2.4, table2 preset, dS = 0, nominal inertia
    "Y_alpha": 2.879,
    "Y_delta_e": 0.1397,
    "M_alpha": 48.78,
    "M_delta_e": -412.9,
    "M_alphadot": -1.085,
    "M_q": -6.339,
}


@pytest.mark.parametrize("name", sorted(EXPECTED_TABLE2))
def test_table2_coefficients(name):
    c = dynamic_coefficients(make_params("table2"))
    assert float(getattr(c, name)) == pytest.approx(EXPECTED_TABLE2[name], rel=1e-3)


def test_table2_open_loop_eigenvalues():
    A, _ = linear_model(make_params("table2"))
    eig = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(eig, [-12.71, 0.0, 2.40], atol=0.01)


def test_remark1_eigenvalues():
    A, _ = linear_model(make_params("remark1"))
    eig = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(eig, [-25.9, 0.0, 5.26], atol=0.05)


def test_morph_scales_every_aerodynamic_term():
    p = make_params()
    c0, c1 = dynamic_coefficients(p, 0.0), dynamic_coefficients(p, p.dS_max)
    for name in ("Y_delta_e", "M_alpha", "M_delta_e", "M_alphadot", "M_q"):
        assert float(getattr(c1, name) / getattr(c0, name)) == pytest.approx(1.119, abs=5e-4)


def test_inertia_scales_moments_only():
    p = make_params()
    c0, c1 = dynamic_coefficients(p), dynamic_coefficients(p, 0.0, 1.2 * p.Iy0)
    assert float(c1.Y_alpha) == float(c0.Y_alpha)
    assert float(c1.M_q / c0.M_q) == pytest.approx(1 / 1.2)


def test_matrices_have_the_structure_of_eqs_3_4():
    p = make_params()
    d_mu = np.deg2rad(3.0)
    A, B = linear_model(p, 1.0, 70000.0, d_mu)
    c = dynamic_coefficients(p, 1.0, 70000.0)
    gs = p.g / p.V * np.sin(d_mu)
    np.testing.assert_allclose(A[0], [-c.Y_alpha + gs, 1.0, -gs])
    np.testing.assert_allclose(
        A[1],
        [c.M_alpha - c.M_alphadot * (c.Y_alpha - gs), c.M_q + c.M_alphadot, -c.M_alphadot * gs],
    )
    np.testing.assert_allclose(A[2], [0.0, 1.0, 0.0])
    np.testing.assert_allclose(
        B[:, 0], [-c.Y_delta_e, c.M_delta_e - c.M_alphadot * c.Y_delta_e, 0.0]
    )


def test_linear_model_broadcasts_over_plants():
    p = make_params()
    dS = np.array([0.0, 1.0, 3.21])
    inertia = np.array([60000.0, 65073.8, 70000.0])
    A, B = linear_model(p, dS, inertia, 0.01)
    assert A.shape == (3, 3, 3) and B.shape == (3, 3, 1)
    for i in range(3):
        Ai, Bi = linear_model(p, dS[i], inertia[i], 0.01)
        np.testing.assert_allclose(A[i], Ai)
        np.testing.assert_allclose(B[i], Bi)


def test_outputs_overload_and_flight_path_angle():
    p = make_params()
    A, B = linear_model(p)
    x = np.array([0.02, 0.01, 0.05])
    y = outputs(A, B, x, 0.001)
    xdot = A @ x + B[:, 0] * 0.001
    np.testing.assert_allclose(y, [xdot[0], *x, xdot[1]])
    assert float(flight_path_angle(x)) == pytest.approx(0.03)
    nys = normal_overload(p, x[1], xdot[0], xdot[1])
    assert float(nys) == pytest.approx(p.V / p.g * (x[1] - xdot[0]))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"Iy0": 0.0}, "Iy0"),
        ({"Iy0": -1.0}, "Iy0"),
        ({"V": float("nan")}, "V"),
        ({"bogus": 1.0}, "bogus"),
    ],
)
def test_bad_parameters_fail_with_the_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_params("table2", **kwargs)


def test_unknown_preset_lists_the_valid_ones():
    with pytest.raises(ValueError, match="remark1"):
        make_params("mach99")
