"""Hyperparameter files, the run config and the command line's routing."""

import pytest

import agents.cli
from agents.config import ALGOS, TrainConfig
from agents.hyperparams import ZOO_DIR, load_hyperparams


@pytest.mark.parametrize("name", ["ppo", "ppo_residual", "sac", "td3", "ppo_lstm"])
def test_zoo_files_are_keyed_by_env_id_and_parse(name):
    hp = load_hyperparams(ZOO_DIR / f"{name}.yml")
    assert hp.n_envs >= 1 and hp.n_timesteps > 0
    assert isinstance(hp.algo_kwargs["policy_kwargs"], dict)
    assert hp.normalize is not None and hp.normalize["norm_obs"] is True
    assert not set(hp.algo_kwargs) & {"n_envs", "n_timesteps", "policy", "normalize"}


def test_every_algo_has_a_zoo_file():
    for algo in ALGOS:
        assert (ZOO_DIR / f"{algo}.yml").is_file()


def test_bad_hyperparameter_files(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_hyperparams(tmp_path / "missing.yml")
    other = tmp_path / "other.yml"
    other.write_text("Pendulum-v1:\n  n_envs: 1\n")
    with pytest.raises(
        ValueError, match=r"no entry for 'hfv_gym/HFV-v1'; its keys: \['Pendulum-v1'\]"
    ):
        load_hyperparams(other)
    bad = tmp_path / "bad.yml"
    bad.write_text("hfv_gym/HFV-v1:\n  n_timesteps: 1000\n  learning_rate: cosine_3e-4\n")
    with pytest.raises(ValueError, match="cosine_3e-4"):
        load_hyperparams(bad)


def test_lin_schedule_decays_to_zero(tmp_path):
    path = tmp_path / "lin.yml"
    path.write_text("hfv_gym/HFV-v1:\n  n_timesteps: 1000\n  learning_rate: lin_1e-3\n")
    lr = load_hyperparams(path).algo_kwargs["learning_rate"]
    assert lr(1.0) == pytest.approx(1e-3) and lr(0.0) == 0.0


def test_config_validates_and_names_runs():
    assert TrainConfig(algo="sac", seed=3).name == "sac_train_s3"
    assert (
        TrainConfig(residual="repaired-hybrid-ndi").name
        == "ppo-residual-repaired-hybrid-ndi_train_s0"
    )
    with pytest.raises(ValueError, match="unknown algo 'a2c'"):
        TrainConfig(algo="a2c")
    with pytest.raises(ValueError, match="timesteps must be >= 1"):
        TrainConfig(timesteps=0)


def test_every_config_field_has_a_docstring_and_an_option():
    helps = TrainConfig.fields_help()
    parser = agents.cli.train_parser()
    dests = {a.dest for a in parser._actions}
    for field in TrainConfig.__dataclass_fields__:
        assert helps.get(field), field
        assert field in dests, field


def test_cli_parses_into_the_config(monkeypatch):
    seen = {}
    monkeypatch.setattr(
        "agents.train.train", lambda config, command: seen.setdefault("c", config) and "run"
    )
    assert agents.cli.main(["--algo", "sac", "--seed", "3", "--timesteps", "200000"]) == 0
    config = seen["c"]
    assert (config.algo, config.seed, config.timesteps, config.scenario) == (
        "sac",
        3,
        200000,
        "train",
    )


def test_cli_routes_a_first_word_to_its_subcommand(monkeypatch):
    calls = []
    monkeypatch.setitem(agents.cli.SUBCOMMANDS, "sweep", lambda argv: calls.append(argv) or 0)
    assert agents.cli.main(["sweep", "--algo", "ppo"]) == 0
    assert calls == [["--algo", "ppo"]]


def test_cli_rejects_a_bad_value(capsys):
    assert agents.cli.main(["--timesteps", "0"]) == 2
    assert "timesteps must be >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        agents.cli.main(["--algo", "a2c"])


def test_validation_never_meets_a_benchmark_episode():
    from agents.config import (
        FINAL_EVAL_SEED,
        TRAIN_SEED_BASE,
        VALIDATION_SCENARIO,
        VALIDATION_SEEDS,
        validation_seeds,
    )
    from benchmarks.suite import SUITES

    validation = set(VALIDATION_SEEDS)
    for suite in SUITES.values():
        for record in suite.scenarios:
            assert record.key != VALIDATION_SCENARIO, (suite.name, record.key)
            assert record.scenario.name != VALIDATION_SCENARIO, (suite.name, record.key)
            assert not validation & set(record.seeds), (suite.name, record.key)
    # Nor the final held-out evaluation's seeds, nor the training environments' first seeds.
    n_max = len(VALIDATION_SEEDS)
    assert not validation & set(range(FINAL_EVAL_SEED, FINAL_EVAL_SEED + n_max))
    assert max(validation) < TRAIN_SEED_BASE
    assert list(validation_seeds(3)) == [
        VALIDATION_SEEDS[0],
        VALIDATION_SEEDS[1],
        VALIDATION_SEEDS[2],
    ]
    with pytest.raises(ValueError, match=f"1 to {n_max} episodes, got {n_max + 1}"):
        validation_seeds(n_max + 1)
    with pytest.raises(ValueError, match="eval_episodes must be in"):
        TrainConfig(eval_episodes=0)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_a_cpu_budget_must_be_positive_and_finite(bad):
    with pytest.raises(ValueError, match=f"cpu_budget .* got {bad}"):
        TrainConfig(cpu_budget=bad)
