"""hfv-tune: the tuning space, the tuned gains' files, the run and its resumption."""

from __future__ import annotations

import json

import numpy as np
import pytest

import baselines
from baselines import tuning
from benchmarks import tune
from benchmarks.suite import HELDOUT_SEED_BASE, SUITES
from hfv_gym.vector_env import HFVVectorEnv


def design(scenario="train"):
    return HFVVectorEnv(num_envs=1, scenario=scenario).design_model()


@pytest.mark.parametrize("scenario", ["train", "train-actuated"])
@pytest.mark.parametrize("controller", tuning.tunable())
def test_the_as_designed_knobs_rebuild_the_as_designed_gains(controller, scenario):
    dm = design(scenario)
    values = tune.design_values(controller, dm)
    assert tuning.with_knobs(controller, dm, values) == tuning.as_designed(controller, dm)
    for name, (lo, hi, _) in tuning.search_space(controller, dm).items():
        assert lo <= values[name] <= hi, name


def test_a_knob_changes_its_gain_and_nothing_else():
    dm = design("train-actuated")
    values = tune.design_values("lqr-integral", dm) | {"integral_weight": 42.0}
    gains = tuning.with_knobs("lqr-integral", dm, values)
    base = tuning.as_designed("lqr-integral", dm)
    assert gains.Q == base.Q[:3] + (42.0,) and gains.R == base.R
    repair = tune.design_values("repaired-hybrid-ndi", dm) | {"omega": 20.0}
    assert tuning.with_knobs("repaired-hybrid-ndi", dm, repair).omega_hvs == 20.0 / dm.params.S


@pytest.mark.parametrize("values, named", [
    ({"R": 1.0}, "missing"), ({"R": 1.0, "integral_weight": 1.0, "setpoint_weight": 0.5,
                               "Kp": 2.0}, "Kp"),
    ({"R": float("nan"), "integral_weight": 1.0, "setpoint_weight": 0.5}, "nan"),
])  # fmt: skip
def test_bad_knobs_are_refused_by_name(values, named):
    with pytest.raises(ValueError, match=named):
        tuning.with_knobs("lqr-integral", design(), values)


def test_the_tuning_seeds_meet_no_suite_validation_or_training_seed():
    from agents.config import FINAL_EVAL_SEED, TRAIN_SEED_BASE, VALIDATION_SEEDS
    from benchmarks.validation import VALIDATION_SEEDS as DESIGN_SEEDS

    seeds = set(tune.tune_seeds(10_000))
    for suite in SUITES.values():
        for s in suite.scenarios:
            assert not seeds & set(s.seeds), s.key
    assert not seeds & set(VALIDATION_SEEDS) and not seeds & set(DESIGN_SEEDS)
    assert not seeds & set(range(FINAL_EVAL_SEED, FINAL_EVAL_SEED + 10_000))
    assert HELDOUT_SEED_BASE + 10_000 < min(seeds) and max(seeds) < TRAIN_SEED_BASE


def _run(tmp_path, name="run", **kw):
    args = dict(
        controller="pid-cascade",
        scenario="train",
        budget_episodes=8,
        episodes_per_trial=2,
        seed=3,
        run_dir=tmp_path / name,
        log=lambda *_: None,
    )
    args.update(kw)
    return tune.tune(**args)


def test_a_run_starts_from_the_design_spends_its_budget_and_records_it(tmp_path):
    result = _run(tmp_path)
    rows = (tmp_path / "run" / "curve.csv").read_text().splitlines()
    knob_columns = [tune.KNOB_PREFIX + k for k in result["knobs"]]
    assert rows[0] == ",".join(tune.CURVE_FIELDS + tuple(knob_columns)) and len(rows) == 1 + 4
    best_iae = len(tune.CURVE_FIELDS) - 1
    assert all(float(r.split(",")[best_iae]) > 0 for r in rows[1:])  # the best trial's theta IAE
    # The best trial's knobs, read back from its row of the curve, are the shipped ones.
    best_row = max(rows[1:], key=lambda r: float(r.split(",")[3])).split(",")
    assert dict(zip(result["knobs"], map(float, best_row[len(tune.CURVE_FIELDS):]))) == \
        pytest.approx(result["knobs"])  # fmt: skip
    first = rows[1].split(",")
    assert float(first[3]) == pytest.approx(result["as_designed_return"])
    steps = [int(r.split(",")[1]) for r in rows[1:]]
    assert steps == sorted(steps) and steps[0] <= 2 * 2000
    assert result["tuned_return"] >= result["as_designed_return"]
    prov = result["provenance"]
    assert prov["trials"] == 4 and prov["commit"] and prov["env_steps"] == steps[-1]
    assert prov["cpu_seconds"] > 0 and prov["tuning_seeds"] == [
        tune.TUNE_SEED_BASE,
        tune.TUNE_SEED_BASE + 1,
    ]


def test_a_cpu_budget_ends_the_run_before_its_episodes_are_spent(tmp_path):
    said = []
    result = _run(tmp_path, budget_episodes=1000, cpu_budget=1e-9, log=said.append)
    assert result["provenance"]["trials"] == 1  # the as-designed trial, then the budget is spent
    assert result["provenance"]["config"]["cpu_budget"] == 1e-9
    assert any("CPU budget" in line for line in said)


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), float("inf")])
def test_a_bad_cpu_budget_is_refused_by_value(tmp_path, bad):
    with pytest.raises(ValueError, match=f"cpu budget .* got {bad}"):
        _run(tmp_path, cpu_budget=bad)


def test_a_killed_run_resumes_where_it_stopped(tmp_path, monkeypatch):
    whole = _run(tmp_path, "whole")
    calls = {"n": 0}
    real = tune.objective

    def dies_on_the_third(*args):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(tune, "objective", dies_on_the_third)
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path, "killed")
    monkeypatch.setattr(tune, "objective", real)
    said = []
    resumed = _run(tmp_path, "killed", log=said.append)
    assert said[0].endswith("resuming after 2 of 4 trials")
    assert resumed["provenance"]["trials"] == 4
    assert len((tmp_path / "killed" / "curve.csv").read_text().splitlines()) == 5
    assert resumed["as_designed_return"] == whole["as_designed_return"]


def test_a_run_refuses_another_configuration_in_its_folder(tmp_path):
    _run(tmp_path)
    with pytest.raises(ValueError, match="holds a tuning run"):
        _run(tmp_path, seed=4)


@pytest.mark.parametrize("kw, named", [
    ({"controller": "ndi-nonlinear"}, "ndi-nonlinear"),
    ({"scenario": "pitch-hybrid"}, "pitch-hybrid"),
    ({"budget_episodes": 1}, "1"), ({"episodes_per_trial": 0}, "0"),
])  # fmt: skip
def test_bad_arguments_are_refused_by_name(tmp_path, kw, named):
    with pytest.raises(ValueError, match=named):
        _run(tmp_path, **kw)


def test_shipped_gains_build_the_tuned_controller_and_damage_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(tuning, "TUNED_DIR", tmp_path / "tuned")
    dm = design()
    with pytest.raises(ValueError, match="no tuned gains"):
        baselines.make_controller("pid-cascade@tuned", dm)
    _run(tmp_path)
    target = tune.ship(tmp_path / "run")
    assert "pid-cascade@tuned" in tuning.tuned_names()
    table = tune.shipped_table().splitlines()
    assert len(table) == 3 and table[2].startswith("| pid-cascade | ideal | 4 x 2 |")
    record = json.loads(target.read_text())
    controller = baselines.make_controller("pid-cascade@tuned", dm)
    assert controller.label == "pid-cascade@tuned"
    assert controller.gains == tuning.with_knobs("pid-cascade", dm, record["knobs"])
    obs = np.zeros((1, 18), dtype=np.float32)
    assert np.isfinite(controller.predict(obs)[0]).all()
    with pytest.raises(ValueError, match="actuated"):  # only the ideal kind was shipped
        baselines.make_controller("pid-cascade@tuned", design("train-actuated"))
    target.write_text("{not json")
    with pytest.raises(ValueError, match=str(target)):
        baselines.make_controller("pid-cascade@tuned", dm)
    target.write_text(json.dumps(record | {"controller": "indi"}))
    with pytest.raises(ValueError, match="holds 'indi'"):
        baselines.make_controller("pid-cascade@tuned", dm)
