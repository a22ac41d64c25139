"""hfv-tune on the paper's four literal controllers: their knobs address parts of PaperGains."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

import baselines
from baselines import CONTROLLERS, tuning
from baselines.gains import NDIGains, ObserverGains, PaperGains
from baselines.observer import MAX_GAIN_DT
from benchmarks import report, tune
from hfv_gym.vector_env import HFVVectorEnv

LITERAL = ("ndi-nominal", "ndi-adaptive", "ndi-smo", "ndi-hybrid")
KNOBS = {
    "ndi-nominal": ["w_alpha", "w_q", "w_theta"],
    "ndi-adaptive": ["w_alpha", "w_q", "w_theta", "R1", "R2"],
    "ndi-smo": ["w_alpha", "w_q", "w_theta", "phi"],
    "ndi-hybrid": ["w_alpha", "w_q", "w_theta", "phi", "R1", "R2"],
}


def design(scenario="train"):
    return HFVVectorEnv(num_envs=1, scenario=scenario).design_model()


@pytest.fixture(scope="module", params=["train", "train-actuated"])
def dm(request):
    return design(request.param)


def test_the_literal_four_are_tunable_and_ndi_nonlinear_is_not_and_says_why():
    assert set(LITERAL) <= set(tuning.tunable())
    assert "ndi-nonlinear" not in tuning.tunable()
    assert set(tuning.tunable()) | set(tuning.UNTUNED) == set(CONTROLLERS)
    with pytest.raises(ValueError, match="winged cone only"):
        tuning.knobs("ndi-nonlinear", design())


@pytest.mark.parametrize("controller", LITERAL)
def test_the_as_designed_knobs_give_the_controllers_own_gains(controller, dm):
    assert [k.name for k in tuning.knobs(controller, dm)] == KNOBS[controller]
    values = tune.design_values(controller, dm)
    assert values["w_alpha"] == 40.0 and values["w_q"] == 0.6 and values["w_theta"] == 40.0
    gains = tuning.with_knobs(controller, dm, values)
    assert gains == PaperGains.for_design(dm)
    built = CONTROLLERS[controller](dm, gains=gains)
    default = CONTROLLERS[controller](dm)
    assert built.gains == default.gains == gains
    obs = np.random.default_rng(0).normal(0.0, 0.05, (3, 18)).astype(np.float32)
    np.testing.assert_array_equal(built.predict(obs)[0], default.predict(obs)[0])


@pytest.mark.parametrize("controller", LITERAL)
def test_the_ranges_are_log_factors_around_the_design(controller, dm):
    values = tune.design_values(controller, dm)
    for name, (lo, hi, log) in tuning.search_space(controller, dm).items():
        assert log and 0 < lo < values[name] < hi, name
        assert hi / values[name] == pytest.approx(values[name] / lo), name


def test_every_corner_of_the_hybrids_box_builds(dm):
    """The eq-49 check (common Lyapunov P) and the observer's Euler bound accept the whole box,
    so no trial of hfv-tune meets a ValueError from a constructor."""
    space = tuning.search_space("ndi-hybrid", dm)
    phi_hi = space["phi"][1]
    assert phi_hi * (1 + dm.params.dS_max / dm.params.S) * dm.dt < MAX_GAIN_DT
    for corner in itertools.product(*[(lo, hi) for lo, hi, _ in space.values()]):
        gains = tuning.with_knobs("ndi-hybrid", dm, dict(zip(space, corner)))
        controller = CONTROLLERS["ndi-hybrid"](dm, gains=gains)
        assert controller.gains == gains


def test_a_knob_sets_its_part_and_the_gains_that_follow_it():
    dm = design()
    S = dm.params.S
    values = tune.design_values("ndi-hybrid", dm) | {"w_q": 2.0, "phi": 150.0, "R1": 1.0,
                                                      "R2": 40.0}  # fmt: skip
    g = tuning.with_knobs("ndi-hybrid", dm, values)
    base = tuning.as_designed("ndi-hybrid", dm)
    assert g.ndi.w == (40.0, 2.0, 40.0)
    assert g.ndi.w_hvs == pytest.approx((40.0 / S, 2.0 / S, 40.0 / S))
    assert g.observer.phi == (150.0,) * 3 and g.observer.k_hvs == pytest.approx((150.0 / S,) * 3)
    assert g.observer.boundary_layer == base.observer.boundary_layer
    assert g.adaptation.R1 == (1.0,) * 3 and g.adaptation.R1_hvs == pytest.approx((30.0,) * 3)
    assert g.adaptation.R2 == 40.0 and g.adaptation.R2_hvs == pytest.approx(40.0)
    assert g.adaptation.Q == base.adaptation.Q and g.adaptation.l_theta == base.adaptation.l_theta


@pytest.mark.parametrize("controller, change, named", [
    ("ndi-nominal", {"phi": 100.0}, "phi"),  # ndi-nominal has no observer
    ("ndi-smo", {"R1": 0.5}, "R1"),  # nor ndi-smo an adaptation
    ("ndi-hybrid", {"phi": None}, "phi"),  # missing
    ("ndi-adaptive", {"R2": float("inf")}, "R2"),
    ("ndi-hybrid", {"w_q": -1.0}, "w"),  # NDIGains refuses a negative bandwidth by name
])  # fmt: skip
def test_bad_knobs_are_refused_by_name(controller, change, named):
    dm = design()
    values = tune.design_values(controller, dm) | change
    values = {k: v for k, v in values.items() if v is not None}
    with pytest.raises(ValueError, match=named):
        tuning.with_knobs(controller, dm, values)


def test_a_knob_without_an_entry_refuses_a_tuple_with_unequal_entries():
    knob = tuning.Knob("phi", "phi", part="observer")
    gains = PaperGains(observer=ObserverGains(phi=(100.0, 50.0, 100.0)))
    with pytest.raises(ValueError, match="knob phi"):
        knob.value(gains)
    assert tuning.Knob("w_q", "w", index=1, part="ndi").value(gains) == NDIGains().w[1]


def test_gains_and_the_separate_parts_are_not_taken_together():
    dm = design()
    with pytest.raises(ValueError, match="not both"):
        CONTROLLERS["ndi-hybrid"](dm, ndi=NDIGains(), gains=PaperGains.for_design(dm))
    with pytest.raises(ValueError, match="PaperGains"):
        CONTROLLERS["ndi-smo"](dm, gains=NDIGains())
    with pytest.raises(ValueError, match="observer"):
        PaperGains(observer=NDIGains())


def test_w_theta_does_not_reach_the_elevator():
    """The literal structure kept: B+ has no theta entry, so the tuned w_theta is inert."""
    dm = design()
    obs = np.random.default_rng(1).normal(0.0, 0.05, (4, 18)).astype(np.float32)
    values = tune.design_values("ndi-nominal", dm)
    actions = [
        CONTROLLERS["ndi-nominal"](
            dm, gains=tuning.with_knobs("ndi-nominal", dm, values | {"w_theta": w})
        ).predict(obs)[0]
        for w in (4.0, 400.0)
    ]
    np.testing.assert_allclose(actions[0], actions[1], rtol=0, atol=1e-12)
    w_q = CONTROLLERS["ndi-nominal"](
        dm, gains=tuning.with_knobs("ndi-nominal", dm, values | {"w_q": 6.0})
    ).predict(obs)[0]
    assert not np.allclose(w_q, actions[0])


def test_a_shipped_literal_file_builds_the_tuned_controller(tmp_path, monkeypatch):
    monkeypatch.setattr(tuning, "TUNED_DIR", tmp_path)
    dm = design()
    knobs = tune.design_values("ndi-hybrid", dm) | {"w_alpha": 55.0, "phi": 120.0, "R2": 8.0}
    record = {"controller": "ndi-hybrid", "kind": "ideal", "knobs": knobs, "provenance": {}}
    tuning.tuned_path("ndi-hybrid", "ideal").write_text(json.dumps(record))
    assert "ndi-hybrid@tuned" in tuning.tuned_names()
    controller = baselines.make_controller("ndi-hybrid@tuned", dm)
    assert controller.label == "ndi-hybrid@tuned"
    assert controller.gains == tuning.with_knobs("ndi-hybrid", dm, knobs)
    assert controller.gains.observer.phi == (120.0,) * 3
    record["knobs"] = knobs | {"R1_hvs": 3.0}  # a follower is no knob
    tuning.tuned_path("ndi-hybrid", "ideal").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="R1_hvs"):
        baselines.make_controller("ndi-hybrid@tuned", dm)


def test_the_report_names_the_tuned_twins_and_why_ndi_nonlinear_has_none():
    import pandas as pd

    summary = pd.DataFrame({"policy": ["ndi-hybrid", "ndi-hybrid@tuned", "ndi-nonlinear"]})
    note = report.tuned_note(summary)
    assert "`ndi-hybrid@tuned`" in note and "`ndi-nonlinear` has no tuned twin" in note
    assert report.tuned_note(summary.iloc[:1]) == ""
