"""The winged-cone group of the suite: its records, the rollout on the nonlinear plant, which
policies run there, and the report's section "Linear model against its nonlinear truth"."""

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from benchmarks import report
from benchmarks.policies import make_policy, runs_on
from benchmarks.rollout import plant_design_model, rollout_batch
from benchmarks.runner import Cell, cells_by_design_model, make_units
from benchmarks.suite import SUITES, Suite, SuiteScenario, theta_step
from hfv_gym.scenarios import DEG, SCENARIOS

GROUP = ("pitch-nominal", "pitch-hybrid")


@pytest.mark.parametrize("suite, steps", [("quick", (1, 3, 6, 10)), ("full", tuple(range(1, 11)))])
def test_both_suites_fly_the_group_on_both_plants_with_the_same_records(suite, steps):
    suite = SUITES[suite]
    names = list(GROUP) + [f"pitch-nominal/theta_step={v}" for v in steps]
    for name in names:
        nonlinear, linear = suite.get(f"wc/{name}"), suite.get(f"wc-linear/{name}")
        assert (nonlinear.plant, linear.plant) == ("winged-cone", "linear")
        assert nonlinear.scenario.preset == linear.scenario.preset == "wc-m15"
        assert nonlinear.seeds == linear.seeds == suite.get("pitch-hybrid").seeds
        # the two sides differ by their names (and descriptions) alone
        strip = dict(name="x", description="x")
        assert (dataclasses.replace(nonlinear.scenario, **strip)
                == dataclasses.replace(linear.scenario, **strip))  # fmt: skip
    for v in steps:
        record = suite.get(f"wc/pitch-nominal/theta_step={v}")
        assert record.sweep == "theta_step" and record.value == v
        assert record.scenario.commands == ((0.0, (0.0, 0.0, v * DEG)),)
        assert record.same_as is None  # no step of the sweep is pitch-nominal's 3.27 deg
    base = suite.get("wc/pitch-hybrid").scenario
    assert base.inertia_spread == SCENARIOS["pitch-hybrid"].inertia_spread
    assert base.disturbance_amplitude == SCENARIOS["pitch-hybrid"].disturbance_amplitude


def test_a_plant_is_part_of_the_definition_and_bad_ones_are_refused():
    wc = dataclasses.replace(SCENARIOS["pitch-nominal"], preset="wc-m15")
    a = Suite("s", (SuiteScenario("x", wc, (0,)),), 1, 1)
    b = Suite("s", (SuiteScenario("x", wc, (0,), plant="winged-cone"),), 1, 1)
    assert a.config_hash() != b.config_hash()
    with pytest.raises(ValueError, match="unknown plant 'nonlinear'.*winged-cone"):
        SuiteScenario("x", wc, (0,), plant="nonlinear")
    with pytest.raises(ValueError, match="preset 'wc-m15'.*got preset 'table2'"):
        SuiteScenario("x", SCENARIOS["pitch-nominal"], (0,), plant="winged-cone")
    with pytest.raises(ValueError, match="one fixed theta command.*'train'"):
        theta_step(SCENARIOS["train"], 2.0)
    # a step equal to the base scenario's shares its results
    from benchmarks.suite import winged_cone_group

    same = [r for r in winged_cone_group((0,), (3.27,)) if r.sweep]
    assert {r.same_as for r in same} == {"wc/pitch-nominal", "wc-linear/pitch-nominal"}


SHORT = dataclasses.replace(SCENARIOS["pitch-hybrid"], name="wc-short", preset="wc-m15",
                            duration=1.0)  # fmt: skip


def test_a_rollout_on_the_winged_cone_meets_the_linear_twins_draws_with_one_policy():
    from hfv_gym.winged_cone.vector_env import WingedConeVectorEnv

    design = plant_design_model("winged-cone", SHORT)
    assert design == WingedConeVectorEnv(1, scenario=SHORT).design_model()
    assert design == plant_design_model("linear", SHORT)  # the linearization at trim
    cells = (Cell(SHORT, (3, 4), plant="winged-cone"), Cell(SHORT, (3, 4)),
             Cell(SCENARIOS["pitch-hybrid"], (3, 4)))  # fmt: skip
    assert list(cells_by_design_model(cells).values()) == [[0, 1], [2]]
    policy = make_policy("lqr-integral", design)
    nonlinear, linear = rollout_batch(policy, [(SHORT, [3, 4], "winged-cone"), (SHORT, [3, 4])])
    assert (nonlinear.plant, linear.plant) == ("winged-cone", "linear")
    for f in dataclasses.fields(linear.draws):
        np.testing.assert_array_equal(getattr(nonlinear.draws, f.name),
                                      getattr(linear.draws, f.name), err_msg=f.name)  # fmt: skip
    assert nonlinear.observation.shape == linear.observation.shape == (101, 2, 18)
    np.testing.assert_array_equal(nonlinear.reference, linear.reference)
    # the same design flies both; the plants differ, slightly, near trim: theta within 5 % of
    # the 3.27 deg step over the first second
    assert np.abs(nonlinear.state[..., 2] - linear.state[..., 2]).max() < 0.05 * 3.27 * DEG
    assert not np.array_equal(nonlinear.state, linear.state)
    assert not nonlinear.terminated.any()

    class V0:
        observation_version = 0

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            raise AssertionError("never reached")

    with pytest.raises(ValueError, match="winged cone has HFV-v1's observation only.*HFV-v0"):
        rollout_batch(V0(), [(SHORT, [0], "winged-cone")])
    with pytest.raises(ValueError, match="unknown plant 'truth'"):
        rollout_batch(policy, [(SHORT, [0], "truth")])


def test_runs_on_keeps_hfv_v0_agents_off_the_group_and_nonlinear_only_policies_on_it(monkeypatch):
    import baselines

    quick = SUITES["quick"]
    wc, twin = quick.get("wc/pitch-hybrid"), quick.get("wc-linear/pitch-hybrid")
    table2 = quick.get("pitch-hybrid")
    for name in ("lqr-integral", "ppo_actuated_s0"):  # classical, and an HFV-v1 agent
        assert all(runs_on(name, r.scenario, r.plant) for r in (wc, twin, table2))
    from agents_support import HFV_V0_AGENT

    assert runs_on(HFV_V0_AGENT, table2.scenario)  # the winged cone has v1's observation only
    assert not runs_on(HFV_V0_AGENT, wc.scenario, wc.plant)
    assert not runs_on(HFV_V0_AGENT, twin.scenario, twin.plant)  # nor its twin: both or none
    monkeypatch.setattr(baselines, "NONLINEAR_ONLY", ("pid-cascade",), raising=False)
    assert runs_on("pid-cascade", wc.scenario, wc.plant)
    assert runs_on("pid-cascade", twin.scenario, twin.plant)
    assert not runs_on("pid-cascade", table2.scenario)
    ran = {c.scenario.name for u in make_units(quick, ["pid-cascade"]) for c in u.cells}
    assert ran and all(k.startswith(("wc/", "wc-linear/")) for k in ran)
    assert not {c.scenario.name for u in make_units(quick, [HFV_V0_AGENT]) for c in u.cells
                if c.scenario.name.startswith("wc")}  # fmt: skip
    plants = {(c.scenario.name, c.plant) for u in make_units(quick, ["lqr-integral"])
              for c in u.cells}  # fmt: skip
    assert ("wc/pitch-hybrid", "winged-cone") in plants
    assert ("wc-linear/pitch-hybrid", "linear") in plants


# -- the report ------------------------------------------------------------------------------

#: policy -> name -> (linear IAEs, nonlinear IAEs) over three seeds; inf: lost control.
IAE = {
    "steady": {
        "pitch-nominal": ([1.0, 1.0, 1.0], [1.1, 1.1, 1.1]),
        "pitch-hybrid": ([2.0, 2.0, 2.0], [2.0, 2.0, 2.0]),
        "pitch-nominal/theta_step=1": ([0.3, 0.3, 0.3], [0.3, 0.3, 0.3]),
        "pitch-nominal/theta_step=6": ([1.8, 1.8, 1.8], [2.0, 2.0, 2.0]),
        "pitch-nominal/theta_step=10": ([3.0, 3.0, 3.0], [6.0, 6.0, 6.0]),  # > 25 % worse
    },
    "fragile": {
        "pitch-nominal": ([1.5, 1.5, 1.5], [1.5, 1.5, 1.5]),
        "pitch-hybrid": ([2.5, 2.5, 2.5], [math.inf, 3.0, 3.0]),
        "pitch-nominal/theta_step=1": ([0.4, 0.4, 0.4], [0.4, 0.4, 0.4]),
        "pitch-nominal/theta_step=6": ([2.4, 2.4, 2.4], [math.inf, math.inf, 2.4]),
        "pitch-nominal/theta_step=10": ([4.0, 4.0, 4.0], [math.inf] * 3),
    },
}


def tidy() -> pd.DataFrame:
    rows = []
    for policy, cells in IAE.items():
        for name, sides in cells.items():
            for prefix, values in zip(("wc-linear", "wc"), sides):
                for seed, v in enumerate(values):
                    key = f"{prefix}/{name}"
                    rows.append((key, policy, seed, "theta", "iae", v))
                    rows.append((key, policy, seed, "episode", "loss_of_control",
                                 float(math.isinf(v))))  # fmt: skip
    return pd.DataFrame(rows, columns=["scenario", "policy", "seed", "channel", "metric", "value"])


def sweeps_meta():
    steps = (1, 6, 10)
    return [{"name": "theta_step", "label": "theta step", "unit": "deg", "plant": plant,
             "scenarios": [{"key": f"{prefix}/pitch-nominal/theta_step={v}", "value": v,
                            "source": f"{prefix}/pitch-nominal/theta_step={v}"} for v in steps]}
            for plant, prefix in (("winged-cone", "wc"), ("linear", "wc-linear"))]  # fmt: skip


def test_the_section_puts_each_controller_on_both_plants_side_by_side():
    summary = report.summary_table(tidy())
    table = report.winged_cone_table(summary)
    assert "| steady | pitch-nominal | 1 | 1.1 | 1.1 | 0/3 | 0/3 |" in table
    assert "| fragile | pitch-hybrid | 2.5 | 3 | 1.2 | 0/3 | 1/3 |" in table
    assert "theta_step" not in table  # the envelope has its own table
    envelope = report.theta_step_table(summary)
    header = envelope.splitlines()[0]
    assert header.startswith("| policy | 1 deg: linear / nonlinear | 6 deg")
    assert header.endswith("| holds up to |")
    steady = next(line for line in envelope.splitlines() if line.startswith("| steady"))
    assert "| 3 / 6 |" in steady and steady.endswith("| 6 deg |")  # 10 deg: twice the linear IAE
    fragile = next(line for line in envelope.splitlines() if line.startswith("| fragile"))
    assert "(0/3, 2/3 lost)" in fragile and fragile.endswith("| 1 deg |")
    section = "\n".join(report.winged_cone_section(summary))
    assert section.startswith("## Linear model against its nonlinear truth")
    assert report.winged_cone_section(report.summary_table(
        tidy().assign(scenario=lambda d: d.scenario.str.replace("wc/", "other/")))) == []


def test_every_controller_as_designed_builds_on_the_winged_cone_design_model():
    # (gains tuned on the paper's vehicle may not: the suite reports those as not run)
    from baselines import CONTROLLERS
    from benchmarks.runner import winged_cone_not_buildable

    suite = SUITES["quick"].select(["wc/pitch-hybrid", "wc-linear/pitch-hybrid"])
    assert winged_cone_not_buildable(suite, list(CONTROLLERS)) == {}


def test_a_design_that_fails_on_the_winged_cone_is_reported_not_run(monkeypatch):
    import benchmarks.runner
    from benchmarks.runner import winged_cone_not_buildable

    real = benchmarks.runner.make_policy

    def refuses_the_winged_cone(policy, design):  # a designer's own refusal, as eq 49's was
        if policy == "ndi-adaptive" and design.flight_condition is not None:
            raise ValueError("AdaptiveGains: eq 49 fails (stand-in)")
        return real(policy, design)

    monkeypatch.setattr(benchmarks.runner, "make_policy", refuses_the_winged_cone)
    suite = SUITES["quick"].select(["wc/pitch-hybrid", "wc-linear/pitch-hybrid", "pitch-hybrid"])
    not_run = winged_cone_not_buildable(suite, ["ndi-adaptive", "lqr-integral"])
    assert list(not_run) == ["ndi-adaptive"]
    assert sorted(not_run["ndi-adaptive"]["scenarios"]) == ["wc-linear/pitch-hybrid",
                                                           "wc/pitch-hybrid"]  # fmt: skip
    assert "eq 49" in not_run["ndi-adaptive"]["reason"]
    skip = {p: set(e["scenarios"]) for p, e in not_run.items()}
    ran = {c.scenario.name for u in make_units(suite, ["ndi-adaptive"], skip) for c in u.cells}
    assert ran == {"pitch-hybrid"}
    section = "\n".join(report.winged_cone_section(report.summary_table(tidy()),
                                                    {"not_run": not_run}))  # fmt: skip
    assert "Not run on the group" in section and "`ndi-adaptive` (ValueError" in section


def test_the_report_and_the_results_page_carry_the_section_and_its_figure(tmp_path):
    tidy().to_csv(tmp_path / "metrics.csv", index=False)
    meta = {"command": "hfv-bench run (test)", "commit": "abc", "policies": list(IAE),
            "sweeps": sweeps_meta()}  # fmt: skip
    (tmp_path / "metadata.json").write_text(json.dumps(meta))
    report.render(tmp_path, log=lambda m: None)
    text = (tmp_path / "report.md").read_text()
    assert "## Linear model against its nonlinear truth" in text
    assert "figures/envelope_theta_step.png" in text
    assert (tmp_path / "figures" / "envelope_theta_step.png").stat().st_size > 10_000
    page = (tmp_path / "report.html").read_text()
    assert "Linear model against its nonlinear truth" in page and "| steady |" not in page
    assert "<td>fragile</td>" in page
