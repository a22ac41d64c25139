"""Saved agents: loading by name or folder gives the trained actions; bad input fails clearly."""

import json
import shutil

import numpy as np
import pytest
from agents_support import small_config
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

import agents
from agents.envs import make_env
from agents.manifest import write_manifest
from agents.registry import load_agent
from agents.ship import ship
from agents.train import train

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("registry")
    run_dir = train(small_config(tmp, "ppo"))
    return run_dir, ship(run_dir, "tiny-ppo", which="final", dest=tmp / "trained")


def _observations(n=8, steps=50):
    from conftest import stabilising_action

    from hfv_gym.vector_env import HFVVectorEnv

    venv = HFVVectorEnv(num_envs=n, scenario="pitch-hybrid")
    obs, _ = venv.reset(seed=0)
    seen = [obs]
    for _ in range(steps):
        obs, *_ = venv.step(stabilising_action(obs))
        seen.append(obs)
    return np.concatenate(seen)


def test_saved_and_loaded_actions_are_identical(shipped):
    run_dir, folder = shipped
    obs = _observations()
    # The trained model with its normalization as stable-baselines3 itself restores them.
    model = PPO.load(run_dir / "final_model.zip", device="cpu")
    vn = VecNormalize.load(str(run_dir / "final_vecnormalize.pkl"), make_env(1, "train"))
    expected, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    loaded = load_agent(folder)
    actions, _ = loaded.predict(obs, deterministic=True)
    assert np.array_equal(actions, expected)
    again, _ = load_agent(folder).predict(obs, deterministic=True)
    assert np.array_equal(again, actions)
    # Normalization matters: without it the actions differ.
    raw, _ = model.predict(obs, deterministic=True)
    assert not np.array_equal(raw, actions)


def test_shipped_metadata_says_how_it_was_made(shipped):
    _, folder = shipped
    meta = json.loads((folder / "metadata.json").read_text())
    for key in (
        "command",
        "config",
        "seed",
        "commit",
        "timesteps",
        "wall_seconds",
        "heldout_evaluation",
    ):
        assert key in meta
    assert meta["heldout_evaluation"]["scenario"] == "pitch-hybrid"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["facts"]["normalize"] is True and manifest["facts"]["residual"] is None
    roles = {name: entry["role"] for name, entry in manifest["files"].items()}
    assert {"model.zip": "model", "vecnormalize.pkl": "normalizer"}.items() <= roles.items()
    assert set(roles) == {p.name for p in folder.iterdir()} - {"manifest.json"}


def test_shipping_again_replaces_the_whole_folder(shipped, tmp_path):
    run_dir, folder = shipped
    dest = tmp_path / "trained"
    ship(run_dir, "again", which="final", dest=dest)
    (dest / "again" / "stale.txt").write_text("left by an earlier agent of this name")
    ship(run_dir, "again", which="final", dest=dest)
    assert not (dest / "again" / "stale.txt").exists()
    assert sorted(p.name for p in dest.iterdir()) == ["again"]  # no staging folder left
    load_agent(dest / "again")


def test_unknown_name_lists_the_valid_names():
    with pytest.raises(ValueError, match=r"unknown agent 'no-such-agent'.*shipped agents: \["):
        agents.load_agent("no-such-agent")


def test_damaged_model_file_fails_clearly(shipped, tmp_path):
    _, folder = shipped
    broken = tmp_path / "broken"
    shutil.copytree(folder, broken)
    (broken / "model.zip").write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match=r"model\.zip \(model\) is not the file shipped"):
        load_agent(broken)
    # Even with a manifest written over the damaged file, it does not load as a model.
    write_manifest(broken)
    with pytest.raises(ValueError, match="not a readable stable-baselines3 ppo model"):
        load_agent(broken)
    truncated = tmp_path / "truncated"
    shutil.copytree(folder, truncated)
    data = (folder / "model.zip").read_bytes()
    (truncated / "model.zip").write_bytes(data[: len(data) // 2])
    write_manifest(truncated)
    with pytest.raises(ValueError, match="not a readable"):
        load_agent(truncated)


def test_agent_for_another_observation_space_is_refused(shipped, tmp_path):
    _, folder = shipped
    relabelled = tmp_path / "relabelled"
    shutil.copytree(folder, relabelled)
    meta = json.loads((relabelled / "metadata.json").read_text())
    meta["observation_labels"] = meta["observation_labels"][:-1]
    (relabelled / "metadata.json").write_text(json.dumps(meta))
    write_manifest(relabelled)  # a consistent unit, made for another observation space
    with pytest.raises(ValueError, match="another observation space"):
        load_agent(relabelled)
    # A model whose network takes another shape (Pendulum's 3 entries), whatever the metadata says.
    other = tmp_path / "pendulum"
    other.mkdir()
    PPO("MlpPolicy", "Pendulum-v1", n_steps=64, device="cpu").save(other / "model.zip")
    meta["observation_labels"] = json.loads((folder / "metadata.json").read_text())[
        "observation_labels"
    ]
    meta["normalize"] = None
    (other / "metadata.json").write_text(json.dumps(meta))
    write_manifest(other)
    with pytest.raises(ValueError, match=r"another observation space: shape \(3,\)"):
        load_agent(other)


def test_shipped_agents_load_and_reproduce_their_recorded_evaluation():
    """Every agent shipped in the repo loads by name and, on the first episodes of the held-out
    evaluation its metadata records (its own scenario and plant), loses none and scores the
    theta IAE recorded there: what the README and the report quote is what the files do. Not a
    quality bar: a weak agent is shipped as it trained, and the benchmark says how weak."""
    import json

    from agents.evaluate import evaluate

    for name in agents.list_agents():
        meta = json.loads((agents.registry.TRAINED_DIR / name / "metadata.json").read_text())
        recorded = meta["final_evaluation"].get("best", meta["final_evaluation"])
        first = recorded["seeds"][0]
        plant = agents.registry.agent_plant(name)
        result = evaluate(agents.load_agent(name), recorded["scenario"],
                          seeds=[first, first + 1], plant=plant)  # fmt: skip
        assert result["n_terminated"] == 0, name
        # 1 %: a batch of 2 sums its matrix products in another order than the recorded batch of
        # 16, and a recurrent policy compounds that over 2000 steps (0.2 % for ppo-lstm)
        np.testing.assert_allclose(result["theta_iae"], recorded["theta_iae"][:2], rtol=1e-2,
                                   err_msg=name)  # fmt: skip
