"""A shipped agent is one checked unit: each broken copy of a shipped agent is refused by name."""

import json
import shutil

import numpy as np
import pytest

import agents
from agents.manifest import MANIFEST, check_agent, write_manifest
from agents.registry import TRAINED_DIR, load_agent


def _copy(name, tmp_path):
    folder = tmp_path / name
    shutil.copytree(TRAINED_DIR / name, folder)
    return folder


def _edit_metadata(folder, **changes):
    meta = json.loads((folder / "metadata.json").read_text())
    meta.update(changes)
    (folder / "metadata.json").write_text(json.dumps(meta))


def test_every_shipped_agent_matches_its_manifest():
    names = agents.list_agents()
    assert {"ppo_train_s0", "ppo_train_s1", "ppo-residual", "sac", "td3"} <= set(names)
    for name in names:
        metadata = check_agent(TRAINED_DIR / name)
        manifest = json.loads((TRAINED_DIR / name / MANIFEST).read_text())
        assert manifest["facts"]["algo"] == metadata["algo"], name
        assert manifest["files"]["model.zip"]["role"] == "model", name


def test_an_intact_copy_loads_and_acts(tmp_path):
    folder = _copy("ppo_train_s0", tmp_path)
    width = len(json.loads((folder / "metadata.json").read_text())["observation_labels"])
    action, _ = load_agent(folder).predict(np.zeros((2, width), np.float32))
    assert action.shape == (2, 1)


def test_a_deleted_normalizer_is_refused(tmp_path):
    folder = _copy("ppo_train_s0", tmp_path)
    (folder / "vecnormalize.pkl").unlink()
    with pytest.raises(FileNotFoundError, match=r"vecnormalize\.pkl \(normalizer\) is missing"):
        load_agent(folder)


def test_another_agents_normalizer_is_refused(tmp_path):
    folder = _copy("ppo_train_s0", tmp_path)
    shutil.copyfile(TRAINED_DIR / "sac" / "vecnormalize.pkl", folder / "vecnormalize.pkl")
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl \(normalizer\) is not the file"):
        load_agent(folder)


def test_another_seeds_model_is_refused(tmp_path):
    folder = _copy("ppo_train_s0", tmp_path)
    shutil.copyfile(TRAINED_DIR / "ppo_train_s1" / "model.zip", folder / "model.zip")
    with pytest.raises(ValueError, match=r"model\.zip \(model\) is not the file shipped"):
        load_agent(folder)


def test_metadata_that_contradicts_the_manifest_is_refused(tmp_path):
    folder = _copy("ppo-residual", tmp_path)
    _edit_metadata(folder, residual=None)
    with pytest.raises(
        ValueError,
        match=r"metadata\.json disagrees with .*manifest\.json: "
        r"residual: None there, 'repaired-hybrid-ndi' in the manifest",
    ):
        load_agent(folder)
    folder = _copy("ppo_train_s1", tmp_path)
    _edit_metadata(folder, seed=0)
    with pytest.raises(ValueError, match=r"metadata\.json disagrees.*seed: 0 there, 1 in"):
        load_agent(folder)


def test_metadata_that_is_not_an_object_is_refused(tmp_path):
    folder = _copy("ppo_train_s0", tmp_path)
    (folder / "metadata.json").write_text("[]")
    with pytest.raises(ValueError, match=r"metadata\.json holds a JSON list, not an object"):
        load_agent(folder)
    (folder / "metadata.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"metadata\.json is not valid JSON"):
        load_agent(folder)


def test_metadata_evaluation_numbers_may_change_without_reshipping(tmp_path):
    folder = _copy("ppo_train_s0", tmp_path)
    _edit_metadata(folder, heldout_evaluation={"theta_iae_median": 1.0})
    assert load_agent(folder) is not None


def test_a_missing_model_or_manifest_is_refused(tmp_path):
    folder = _copy("td3", tmp_path)
    (folder / "model.zip").unlink()
    with pytest.raises(FileNotFoundError, match=r"td3/model\.zip \(model\) is missing"):
        load_agent(folder)
    folder = _copy("sac", tmp_path)
    (folder / MANIFEST).unlink()
    with pytest.raises(FileNotFoundError, match=r"sac/manifest\.json is missing.*--manifest-only"):
        load_agent(folder)


def test_a_file_the_manifest_does_not_list_is_refused(tmp_path):
    folder = _copy("ppo_train_s0", tmp_path)
    manifest = json.loads((folder / MANIFEST).read_text())
    del manifest["files"]["eval_curve.csv"]
    (folder / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"eval_curve\.csv \(curves\) is not part of this agent"):
        load_agent(folder)


def test_a_manifest_is_not_written_over_inconsistent_files(tmp_path):
    folder = _copy("ppo_train_s0", tmp_path)
    (folder / "vecnormalize.pkl").unlink()
    with pytest.raises(
        ValueError, match=r"says the agent normalizes.*vecnormalize\.pkl is missing"
    ):
        write_manifest(folder)
    _edit_metadata(folder, normalize=None)
    write_manifest(folder)  # now consistent: an agent without normalization
    shutil.copyfile(TRAINED_DIR / "sac" / "vecnormalize.pkl", folder / "vecnormalize.pkl")
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl \(normalizer\) is not part of"):
        load_agent(folder)


def test_a_shipped_agent_name_with_a_missing_part_names_the_part(tmp_path, monkeypatch):
    trained = tmp_path / "trained"
    _copy("td3", trained)
    (trained / "td3" / "model.zip").unlink()
    shutil.copytree(TRAINED_DIR / "sac", trained / ".sac.shipping.1")  # being assembled
    monkeypatch.setattr("agents.registry.TRAINED_DIR", trained)
    assert agents.list_agents() == ["td3"]
    with pytest.raises(FileNotFoundError, match=r"model\.zip \(model\) is missing"):
        agents.load_agent("td3")


def test_the_manifest_only_command_writes_a_checkable_manifest(tmp_path, capsys):
    from agents.ship import main

    folder = _copy("ppo_train_s2", tmp_path)
    (folder / MANIFEST).unlink()
    assert main(["--manifest-only", str(folder)]) == 0
    assert capsys.readouterr().out.strip() == str(folder / MANIFEST)
    assert check_agent(folder)["seed"] == 2
