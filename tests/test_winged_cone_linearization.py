"""One model, two views (issue 16.3): the nonlinear winged cone's Jacobian at trim, reduced to
[alpha, q, theta], is hfv_gym.linear_model of the wc-m15 preset."""

import dataclasses

import numpy as np
import pytest

import hfv_gym
from hfv_gym.winged_cone import linear_preset, pitch_jacobian, trim
from hfv_gym.winged_cone.units import AREA, DS_MAX

#: The stated tolerance: entries agree to 1e-8 of the largest (central differences of step
#: 1e-6 leave about 1e-10; the preset's literals are exact to the last digit).
TOLERANCE = 1e-8


def _close(X, Y):
    return np.abs(X - Y).max() <= TOLERANCE * np.abs(Y).max()


def test_the_preset_is_the_fits_at_the_trim():
    built = linear_preset(trim("wc-m15"))
    preset = hfv_gym.PRESETS["wc-m15"]
    for field in dataclasses.fields(preset):
        assert getattr(preset, field.name) == pytest.approx(
            getattr(built, field.name), rel=1e-12, abs=1e-300
        ), field.name


@pytest.mark.parametrize("area, inertia", [(0.0, 1.0), (1.0, 1.0), (-1.0, 1.2), (1.0, 0.8)])
def test_the_jacobian_at_trim_is_the_linear_model(area, inertia):
    t = trim("wc-m15")
    p = hfv_gym.PRESETS["wc-m15"]
    A_nl, B_nl = pitch_jacobian(t, dS_ratio=1 + area * DS_MAX / AREA, inertia_ratio=inertia)
    A, B = hfv_gym.linear_model(p, area * p.dS_max, inertia * p.Iy0)
    assert _close(A_nl, A), (A_nl, A)
    assert _close(B_nl, B), (B_nl, B)


def test_the_linear_model_of_the_winged_cone():
    """What the preset gives: the unstable short period of the fits, a nose-up elevator."""
    A, B = hfv_gym.linear_model(hfv_gym.PRESETS["wc-m15"])
    eig = np.sort(np.linalg.eigvals(A).real)
    assert eig == pytest.approx([-0.8272, 0.0, 0.7150], abs=1e-4)
    assert B[:, 0] == pytest.approx([0.0, 3.3168, 0.0], abs=1e-4)


def test_the_table2_trim_links_the_same_way():
    t = trim("table2")
    A_nl, B_nl = pitch_jacobian(t)
    A, B = hfv_gym.linear_model(linear_preset(t))
    assert _close(A_nl, A) and _close(B_nl, B)
