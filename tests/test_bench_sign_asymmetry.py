"""The mirrored tests: the suite's sign-flipped variants and the report's asymmetry section."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

import baselines
from benchmarks.report import fmt
from benchmarks.rollout import rollout
from benchmarks.sign_asymmetry import mirror_rows, sign_asymmetry_section
from benchmarks.suite import SIGN_SWEEPS, SUITES, command_sign, morph_sign
from hfv_gym.scenarios import SCENARIOS, Range
from hfv_gym.vector_env import HFVVectorEnv


@pytest.mark.parametrize("suite", ["quick", "full"])
def test_each_mirror_flips_one_sign_of_its_base_on_the_same_seeds(suite):
    s = SUITES[suite]
    for sweep, base in SIGN_SWEEPS.items():
        original = s.get(base)
        mirrored = s.get(f"{base}/{sweep}=-1")
        assert mirrored.seeds == original.seeds
        assert s.get(f"{base}/{sweep}=1").same_as == base
        a, b = original.scenario, mirrored.scenario
        if "morph" in sweep:
            assert b.morph_fraction == Range(-a.morph_fraction.high, -a.morph_fraction.low)
            assert dataclasses.replace(b, morph_fraction=a.morph_fraction, name=a.name,
                                       description=a.description) == a  # fmt: skip
        else:
            assert b.commands[0][1][2] == -a.commands[0][1][2] != 0
            assert dataclasses.replace(b, commands=a.commands, name=a.name,
                                       description=a.description) == a  # fmt: skip


def test_a_sign_other_than_plus_or_minus_one_is_refused_by_value():
    with pytest.raises(ValueError, match="0.5"):
        morph_sign(SCENARIOS["pitch-hybrid"], 0.5)
    with pytest.raises(ValueError, match="fixed commands.*'train'"):
        command_sign(SCENARIOS["train"], -1.0)


def test_a_linear_design_on_the_linear_plant_mirrors_exactly_without_other_inputs():
    """With no trim error, disturbance or noise, the flipped step is the only input: the LQR's
    closed loop is linear (its limits symmetric), so theta comes out exactly negated."""
    quiet = dataclasses.replace(SCENARIOS["pitch-hybrid"], name="quiet", d_mu_deg=Range.fixed(0.0),
                                disturbance_amplitude=Range.fixed(0.0))  # fmt: skip
    flipped = dataclasses.replace(command_sign(quiet, -1.0), name="quiet-flipped")
    design = HFVVectorEnv(num_envs=1, scenario=quiet).design_model()
    up = rollout(baselines.make_controller("lqr-integral", design), quiet, [0, 1], max_steps=300)
    down = rollout(baselines.make_controller("lqr-integral", design), flipped, [0, 1],
                   max_steps=300)  # fmt: skip
    np.testing.assert_allclose(down.state[..., 2], -up.state[..., 2], atol=1e-12)


def _summary(values):
    """A summary as benchmarks.report.summarize writes it, from (scenario, policy) -> (median
    theta IAE, loss rate), 8 episodes each."""
    rows = []
    for (scenario, policy), (iae, lost) in values.items():
        rows.append({"scenario": scenario, "policy": policy, "channel": "theta",
                     "metric": "iae", "n": 8, "mean": iae, "median": iae})  # fmt: skip
        rows.append({"scenario": scenario, "policy": policy, "channel": "episode",
                     "metric": "loss_of_control", "n": 8, "mean": lost, "median": 0.0})  # fmt: skip
    return pd.DataFrame(rows)


def test_the_report_names_every_asymmetry_and_no_symmetric_policy():
    m = "pitch-hybrid/command_sign=-1"
    summary = _summary({
        ("pitch-hybrid", "even"): (0.010, 0.0), (m, "even"): (0.011, 0.0),
        ("pitch-hybrid", "lopsided"): (0.010, 0.0), (m, "lopsided"): (0.040, 0.0),
        ("pitch-hybrid", "fragile"): (0.010, 0.0), (m, "fragile"): (0.010, 0.25),
    })  # fmt: skip
    flagged = {r["policy"]: r["asymmetric"] for r in mirror_rows(summary)}
    assert flagged == {"even": False, "lopsided": True, "fragile": True}
    text = "\n".join(sign_asymmetry_section(summary, fmt))
    found = text.split("Asymmetries found: ")[1]
    assert "`lopsided` on `pitch-hybrid/command_sign=-1` (0.01 -> 0.04 rad s)" in found
    assert "`fragile`" in found and "lost 0 -> 2 of 8" in found and "`even`" not in found
    assert sign_asymmetry_section(_summary({("pitch-hybrid", "even"): (0.01, 0.0)}), fmt) == []
