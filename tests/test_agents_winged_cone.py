"""Learned agents on the nonlinear winged cone: ``hfv-train --plant winged-cone`` trains,
validates, checkpoints, resumes, evaluates, ships and loads, every step on the winged cone."""

import json

import pytest
from agents_support import small_config

import agents.envs
import agents.evaluate
from agents.cli import main as cli_main
from agents.config import TrainConfig
from agents.manifest import MANIFEST
from agents.registry import agent_plant, load_agent
from agents.ship import ship
from agents.train import _check_same_run, train
from hfv_gym import ENV_ID_WINGED_CONE
from hfv_gym.sb3 import HFVSB3VecEnv
from hfv_gym.winged_cone.vector_env import WingedConeVectorEnv

pytestmark = pytest.mark.slow


def test_a_small_sac_run_on_the_winged_cone_trains_resumes_ships_and_loads(
    tmp_path, monkeypatch, capsys
):
    made, evaluated = [], []

    class Recorded(HFVSB3VecEnv):  # the training and validation environments, as made
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self.venv)

    real_evaluate = agents.evaluate.evaluate

    def recorded_evaluate(policy, scenario, seeds, env_kwargs=None, plant="linear"):
        evaluated.append((scenario, plant))
        return real_evaluate(policy, scenario, seeds, env_kwargs, plant)

    monkeypatch.setattr(agents.envs, "HFVSB3VecEnv", Recorded)
    monkeypatch.setattr(agents.evaluate, "evaluate", recorded_evaluate)

    config = small_config(tmp_path, "sac", plant="winged-cone", n_envs=1, timesteps=256,
                          eval_freq=128)  # fmt: skip
    run_dir = train(config)
    assert run_dir.name == "sac_wc_train_s0"
    assert made and all(isinstance(v, WingedConeVectorEnv) for v in made)
    # Validation on the training scenario, the final evaluation on eval_scenario: both flown
    # on the winged cone.
    assert ("train", "winged-cone") in evaluated and ("pitch-hybrid", "winged-cone") in evaluated
    assert {plant for _, plant in evaluated} == {"winged-cone"}
    assert (run_dir / "checkpoints" / f"steps_{256:012d}" / "model.zip").is_file()

    capsys.readouterr()
    config.timesteps = 384
    train(config)
    assert "from the checkpoint at 256 steps" in capsys.readouterr().out
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["timesteps"] == 384 and meta["invocations"] == 2
    assert meta["plant"] == "winged-cone" and meta["env_id"] == ENV_ID_WINGED_CONE
    assert meta["config"]["plant"] == "winged-cone"
    assert meta["validation"]["plant"] == "winged-cone"
    best = meta["final_evaluation"]["best"]
    assert best["plant"] == "winged-cone" and best["seeds"] == [20_000, 20_001]

    out = ship(run_dir, "sac_wc", dest=tmp_path / "trained")
    assert json.loads((out / MANIFEST).read_text())["facts"]["plant"] == "winged-cone"
    assert agent_plant(out) == "winged-cone"
    policy = load_agent(out)
    shipped = json.loads((out / "metadata.json").read_text())
    assert shipped["env_id"] == ENV_ID_WINGED_CONE
    # The shipped policy on the winged cone gives the recorded held-out evaluation exactly; on
    # the linear plant it flies another vehicle.
    again = real_evaluate(policy, "pitch-hybrid", range(20_000, 20_002), plant="winged-cone")
    assert (again["theta_iae"], again["return_mean"]) == (best["theta_iae"], best["return_mean"])
    linear = real_evaluate(policy, "pitch-hybrid", range(20_000, 20_002))
    # (A policy this young may lose control on both, inf IAE each: the returns still differ.)
    assert (linear["theta_iae"], linear["return_mean"]) != (best["theta_iae"], best["return_mean"])

    # A manifest that says another plant than the metadata is refused, naming the fact.
    manifest = json.loads((out / MANIFEST).read_text())
    manifest["facts"]["plant"] = "linear"
    (out / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="plant: 'winged-cone' there, 'linear' in the manifest"):
        load_agent(out)


def test_the_plant_option_is_named_refused_by_name_and_checked_on_resume(tmp_path, capsys):
    with pytest.raises(SystemExit):
        cli_main(["--help"])
    assert "--plant {linear,winged-cone}" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        cli_main(["--plant", "mars"])
    assert "invalid choice: 'mars'" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"unknown plant 'mars'; valid plants: \['linear'"):
        TrainConfig(plant="mars")
    assert TrainConfig(algo="sac").name == "sac_train_s0"
    assert TrainConfig(algo="ppo", plant="winged-cone", seed=3).name == "ppo_wc_train_s3"

    # A run directory written before the plant was recorded is the linear plant's: it resumes
    # as such, and refuses the winged cone.
    path = tmp_path / "config.json"
    old = TrainConfig().to_dict()
    del old["plant"]
    path.write_text(json.dumps(old))
    _check_same_run(path, TrainConfig())
    with pytest.raises(ValueError, match="plant: 'linear' -> 'winged-cone'"):
        _check_same_run(path, TrainConfig(plant="winged-cone"))
