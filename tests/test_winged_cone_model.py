"""The winged cone's fits, units and trim (issue 16.1-16.2): the Mach 15 reduction of the shared
note, the atmosphere at the cruise, the published trim, the Table 2 condition."""

import math

import numpy as np
import pytest

from hfv_gym.winged_cone import aero, units
from hfv_gym.winged_cone.dynamics import local_gravity, vehicle_rates
from hfv_gym.winged_cone.trim import CONDITIONS, FlightCondition, trim

ALPHAS = np.linspace(-0.05, 0.15, 9)


def test_si_factors():
    assert units.SLUG == pytest.approx(14.593903, rel=1e-7)
    assert units.SLUG_PER_FT3 == pytest.approx(515.378818, rel=1e-7)
    assert units.SLUG_FT2 == pytest.approx(1.3558179, rel=1e-7)
    assert units.DS_MAX == pytest.approx(427.89, rel=1e-4)  # 3.21 / 27.03 of 3603 ft^2


def test_atmosphere_at_the_mach_15_cruise():
    h, V = 110000.0, 15060.0
    assert aero.speed_of_sound(h) == pytest.approx(1004.0, abs=0.05)
    assert V / aero.speed_of_sound(h) == pytest.approx(15.00, abs=0.005)
    assert aero.density(h) == pytest.approx(2.4325e-5, rel=1e-4)
    assert 0.5 * aero.density(h) * V**2 == pytest.approx(2758.5, rel=1e-4)
    assert aero.altitude_of_density(aero.density(h)) == pytest.approx(h, rel=1e-12)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_the_fits_reduce_at_mach_15_to_the_constant_coefficient_model(alpha):
    """The shared note's check, which catches the sign error of a public copy."""
    M = 15.0
    assert aero.lift_coefficient(alpha, M) == pytest.approx(0.6203 * alpha, rel=1e-4)
    assert aero.drag_coefficient(alpha, M) == pytest.approx(
        0.645 * alpha**2 + 0.0043378 * alpha + 0.003772, rel=1e-4
    )
    assert aero.moment_alpha_coefficient(alpha, M) == pytest.approx(
        -0.034967 * alpha**2 + 0.036618 * alpha + 5.3262e-6, rel=1e-4, abs=1e-9
    )
    assert aero.moment_elevator_coefficient(alpha, 0.01) == pytest.approx(0.0292 * (0.01 - alpha))


def test_thrust_law_a10_at_mach_15_and_its_branches():
    assert aero.thrust_coefficient(0.5, 15.0) == pytest.approx(0.02576 * 0.5, rel=1e-12)
    assert aero.thrust_coefficient(1.5, 15.0) == pytest.approx(0.0224 + 0.00336 * 1.5, rel=1e-12)
    below, above = aero.thrust_coefficient(1 - 1e-12, 15.0), aero.thrust_coefficient(1.0, 15.0)
    assert below == pytest.approx(above, rel=1e-9)  # continuous at beta = 1
    # below beta = 1 the Mach form is 1.15 * 0.0105 (1 + 17 / M) beta
    assert aero.thrust_coefficient(0.3, 7.0) == pytest.approx(
        1.15 * 0.0105 * (1 + 17 / 7) * 0.3, rel=2e-4
    )


def test_the_mach_15_trim_is_near_the_published_one():
    t = trim("wc-m15")
    assert t.residual < 1e-10
    assert abs(t.alpha - 0.0315) < 5e-4 and abs(t.beta - 0.183) < 0.01
    assert abs(t.delta_e - (-0.0066)) < 5e-4
    # the solved values, pinned
    assert t.alpha == pytest.approx(0.0312249, abs=1e-6)
    assert t.beta == pytest.approx(0.176186, abs=1e-5)
    assert t.delta_e == pytest.approx(-0.00694646, abs=1e-7)
    V_dot, gamma_dot, h_dot, alpha_dot, q_dot = vehicle_rates(
        t.V, 0.0, t.h, t.alpha, 0.0, t.beta, t.delta_e, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0
    )
    assert max(abs(V_dot), abs(gamma_dot), abs(h_dot), abs(alpha_dot), abs(q_dot)) < 1e-10


def test_the_table2_condition_is_below_sea_level_and_trims():
    c = CONDITIONS["table2"]
    assert c.h == pytest.approx(-1615.3, abs=0.1)  # rho = 1.312 kg/m^3 in A7's atmosphere
    assert aero.density(c.h) * units.SLUG_PER_FT3 == pytest.approx(1.312, rel=1e-12)
    assert c.V / aero.speed_of_sound(c.h) == pytest.approx(7.0, rel=1e-12)
    t = trim("table2")
    assert t.alpha == pytest.approx(0.0016024, abs=1e-6)
    assert t.beta == pytest.approx(0.13515, abs=1e-4)
    assert t.delta_e == pytest.approx(0.0031218, abs=1e-6)
    assert t.dynamic_pressure / trim("wc-m15").dynamic_pressure == pytest.approx(22.5, abs=0.1)


def test_no_trim_is_refused_by_name():
    with pytest.raises(ValueError, match="'slow'"):
        trim(FlightCondition("slow", V=2000.0, h=150000.0))
    with pytest.raises(ValueError, match="'nope'"):
        trim("nope")


def test_the_morph_scales_lift_drag_and_moment_but_not_thrust():
    t = trim("wc-m15")
    args = (t.V, 0.0, t.h, t.alpha + 0.01, 0.0, t.beta, t.delta_e)
    base = vehicle_rates(*args, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    morphed = vehicle_rates(*args, 1.1, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert morphed[4] == pytest.approx(1.1 * base[4], rel=1e-12)  # the moment
    # the lift: gamma_dot's aerodynamic part scales, the thrust and gravity parts do not
    r = units.R_EARTH + t.h
    gravity = -(units.MU - t.V**2 * r) / (t.V * r * r)
    T = t.thrust
    lift = base[1] - gravity - T * math.sin(t.alpha + 0.01) / (units.MASS * t.V)
    assert morphed[1] - gravity - T * math.sin(t.alpha + 0.01) / (
        units.MASS * t.V
    ) == pytest.approx(1.1 * lift, rel=1e-9)
    heavier = vehicle_rates(*args, 1.0, 1.25, 0.0, 0.0, 0.0, 0.0)
    assert heavier[4] == pytest.approx(base[4] / 1.25, rel=1e-12)  # eq 81's inertia


def test_the_disturbance_acts_on_alpha_dot_q_dot_and_theta_dot():
    t = trim("wc-m15")
    args = (t.V, 0.0, t.h, t.alpha, 0.0, t.beta, t.delta_e, 1.0, 1.0, 0.0)
    quiet = vehicle_rates(*args, 0.0, 0.0, 0.0)
    pushed = vehicle_rates(*args, 0.01, 0.02, 0.03)
    assert pushed[3] - quiet[3] == pytest.approx(0.01, abs=1e-12)  # alpha_dot
    assert pushed[4] - quiet[4] == pytest.approx(0.02, abs=1e-12)  # q_dot
    theta_dot = (pushed[1] + pushed[3]) - (quiet[1] + quiet[3])
    assert theta_dot == pytest.approx(0.03, abs=1e-12)


def test_local_gravity_at_the_cruise():
    assert local_gravity(110000.0, 15060.0) == pytest.approx(20.69, abs=0.01)
