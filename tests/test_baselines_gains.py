"""Gains: recorded in one place, validated, and unstable designs rejected at construction."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from baselines_support import make_env

from baselines import (
    AdaptiveNDI,
    CascadedPID,
    HybridNDI,
    LQRIntegral,
    NominalNDI,
    RepairedHybridNDI,
    SlidingModeNDI,
)
from baselines.adaptive import reference_error_matrix
from baselines.gains import (
    REPAIR_ADAPTATION,
    S_REF,
    AdaptiveGains,
    LQRGains,
    NDIGains,
    ObserverGains,
    PIDGains,
    RepairGains,
)


@pytest.fixture(scope="module")
def design():
    return make_env("pitch-hybrid").unwrapped.design_model()


def test_gain_records_are_frozen():
    for record in (
        NDIGains(),
        ObserverGains(),
        AdaptiveGains(),
        RepairGains(),
        LQRGains(),
        PIDGains(),
    ):
        with pytest.raises(dataclasses.FrozenInstanceError):
            record.__setattr__(dataclasses.fields(record)[0].name, 0.0)


def test_printed_gains_and_the_harmonic_rule():
    """K = diag(40, 0.6, 40) (eq 32), R's of eq 48 as printed; harmonic gains = base / S."""
    ndi, obs, ad = NDIGains(), ObserverGains(), AdaptiveGains()
    assert ndi.w == (40.0, 0.6, 40.0)
    np.testing.assert_allclose(ndi.w_hvs, np.array(ndi.w) / S_REF)
    np.testing.assert_allclose(obs.k_hvs, np.array(obs.phi) / S_REF)
    assert (ad.R1, ad.R1_hvs, ad.R2, ad.R2_hvs) == ((0.5,) * 3, (15.0,) * 3, 20.0, 20.0)
    assert RepairGains().omega_hvs == pytest.approx(RepairGains().omega / S_REF)
    assert S_REF == make_env("pitch-hybrid").unwrapped.design_model().params.S


@pytest.mark.parametrize(
    "make",
    [
        lambda: NDIGains(w=(40.0, -0.6, 40.0)),
        lambda: NDIGains(w_hvs=(1.0, 1.0)),
        lambda: ObserverGains(phi=(100.0, 0.0, 100.0)),
        lambda: ObserverGains(k_hvs=(-1.0, 0.0, 0.0)),
        lambda: ObserverGains(switching="sat"),
        lambda: AdaptiveGains(R2=-20.0),
        lambda: AdaptiveGains(Q=(15.0, 2.0, 0.0)),
        lambda: AdaptiveGains(inertia_bound=1.0),
        lambda: AdaptiveGains(step_fraction=2.0),
        lambda: AdaptiveGains(sigma=float("nan")),
        lambda: RepairGains(omega=-35.0),
        lambda: RepairGains(observer_phi2=(400.0, 400.0, -1.0)),
        lambda: LQRGains(R=0.0),
        lambda: LQRGains(Q=(0.0, 0.0, -1.0, 300.0)),
        lambda: PIDGains(kp_q=-80.0),
        lambda: PIDGains(setpoint_weight=1.5),
    ],
)
def test_bad_numbers_are_rejected_naming_the_value(make):
    with pytest.raises(ValueError, match=r"Gains\.\w+"):
        make()


def test_printed_P_is_rejected(design):
    """Eq 48's P = diag(15, 2, 0) is not positive definite."""
    with pytest.raises(ValueError, match="P is not positive definite"):
        AdaptiveNDI(design, adaptation=AdaptiveGains(P=np.diag([15.0, 2.0, 0.0]).tolist()))


def test_reference_model_with_a_non_negative_eigenvalue_is_rejected(design):
    """Without the theta feedback the reference model keeps the NDI's eigenvalue at 0 (eq 49)."""
    for l_theta in (0.0, -1.0):
        with pytest.raises(ValueError, match="eigenvalue with real part >= 0"):
            HybridNDI(design, adaptation=AdaptiveGains(l_theta=l_theta))


def test_P_that_is_not_a_lyapunov_matrix_is_rejected(design):
    P = np.diag([1.0, 1.0, 1e-3]) + 0.9 * np.eye(3)[[1, 0, 2]] * np.array([1, 1, 0])
    with pytest.raises(ValueError, match="not negative definite"):
        AdaptiveNDI(design, adaptation=AdaptiveGains(P=P.tolist()))


def test_lyapunov_P_is_positive_definite_and_solves_eq_49(design):
    c = AdaptiveNDI(design)
    A_e = reference_error_matrix(c.model, c.ndi, c.mrac.gains.l_theta, 0.0)
    P = c.mrac.P
    assert np.all(np.linalg.eigvalsh(P) > 0)
    np.testing.assert_allclose(A_e.T @ P + P @ A_e, -np.diag(AdaptiveGains().Q), atol=1e-9)
    for dS in (-design.params.dS_max, design.params.dS_max):
        A_e = reference_error_matrix(c.model, c.ndi, c.mrac.gains.l_theta, dS)
        assert np.all(np.linalg.eigvalsh(A_e.T @ P + P @ A_e) < 0)


def test_where_the_lyapunov_matrix_at_zero_fails_eq_49_one_from_another_morph_is_taken():
    """On the winged cone's Mach 15 linearization the solution at dS = 0 is not common to the
    grid; the one at the grid point nearest 0 that is (here -dS_max) satisfies eq 49 at every
    dS, and it solves the Lyapunov equation there."""
    c = AdaptiveNDI(make_env("pitch-hybrid", preset="wc-m15").unwrapped.design_model())
    Q = -np.diag(AdaptiveGains().Q)
    at = {dS: reference_error_matrix(c.model, c.ndi, c.mrac.gains.l_theta, dS)
          for dS in np.linspace(-c.model.dS_max, c.model.dS_max, 9)}  # fmt: skip
    assert not np.allclose(at[0.0].T @ c.mrac.P + c.mrac.P @ at[0.0], Q, atol=1e-6)
    low = at[-c.model.dS_max]
    np.testing.assert_allclose(low.T @ c.mrac.P + c.mrac.P @ low, Q, atol=1e-6)
    for A_e in at.values():
        assert np.all(np.linalg.eigvalsh(A_e.T @ c.mrac.P + c.mrac.P @ A_e) < 0)


@pytest.mark.parametrize("phi", [200.0, 250.0, 1000.0])
def test_observer_switching_gain_times_dt_must_stay_below_two(design, phi):
    with pytest.raises(ValueError, match="dt must be < 2"):
        SlidingModeNDI(design, observer=ObserverGains(phi=(100.0, phi, 100.0)))


def test_observer_just_below_the_bound_is_accepted(design):
    gains = ObserverGains(phi=(150.0,) * 3, k_hvs=(0.0,) * 3)  # phi dt = 1.5
    SlidingModeNDI(design, observer=gains)
    SlidingModeNDI(design, observer=dataclasses.replace(gains, switching="sign"))
    with pytest.raises(ValueError, match="dt must be < 2"):
        SlidingModeNDI(
            design, observer=dataclasses.replace(gains, switching="sign", phi=(200.0,) * 3)
        )


def test_repair_observer_must_be_stable_at_the_step(design):
    with pytest.raises(ValueError, match="observer channel q is unstable"):
        RepairedHybridNDI(design, RepairGains(observer_phi1=(40.0, 250.0, 20.0)))


def test_harmonic_gain_that_turns_a_gain_negative_is_rejected(design):
    with pytest.raises(ValueError, match="K \\+ K_hvs dS"):
        NominalNDI(design, NDIGains(w=(40.0, 0.6, 40.0), w_hvs=(0.0, 0.5, 0.0)))
    with pytest.raises(ValueError, match="phi - k_hvs dS_max"):
        SlidingModeNDI(design, observer=ObserverGains(k_hvs=(50.0, 0.0, 0.0)))


def test_lqr_poles_sit_where_the_gains_record_says(design):
    """Fast pair near -46 +- 45j rad/s at every design point (docs/model.md section 6)."""
    c = LQRIntegral(design)
    for poles in c.continuous_poles():
        fast = poles[np.argmax(np.abs(poles.imag))]
        assert abs(fast.real + 45) < 5 and abs(abs(fast.imag) - 46) < 5
        assert np.all(poles.real < 0)
    # scheduled: the gains differ across dS and interpolate through the design points
    np.testing.assert_allclose(c.gain(np.array([design.params.dS_max]))[2], c.K[2, 2])
    assert not np.allclose(c.K[0], c.K[2])


def test_repair_adaptation_is_the_printed_laws_made_slow():
    assert REPAIR_ADAPTATION.R1 == AdaptiveGains().R1 and REPAIR_ADAPTATION.R2 == AdaptiveGains().R2
    assert REPAIR_ADAPTATION.step_fraction < AdaptiveGains().step_fraction


def test_pid_has_explicit_gains(design):
    c = CascadedPID(design, PIDGains(kp_theta=20.0))
    assert c.gains.kp_theta == 20.0 and c.state_labels == ("int_theta", "int_q")
