"""Policy plugins: the entry-point group hfv_gym.policies, module:factory specs, refusals, and the
template package installed with pip and run through the quick suite."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from benchmarks import plugins, policies
from hfv_gym.core import design_model, make_config

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "examples" / "hfv-policy-template"


def fake_distribution(folder: Path, name: str, entries: dict[str, str], module: str = "") -> None:
    """An installed distribution as importlib.metadata sees it: a dist-info folder with its
    entry_points.txt (and a module beside it)."""
    info = folder / f"{name}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    lines = "\n".join(f"{k} = {v}" for k, v in entries.items())
    (info / "entry_points.txt").write_text(f"[{plugins.GROUP}]\n{lines}\n")
    if module:
        (folder / f"{name.replace('-', '_')}.py").write_text(textwrap.dedent(module))


MODULE = """
    import numpy as np

    class Zero:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            obs = np.atleast_2d(observation)
            return np.zeros((len(obs), 1), dtype=np.float32), None

    def good(design):
        return Zero()

    def raises(design):
        raise RuntimeError("no gains for this design")

    def no_predict(design):
        return 42
"""


@pytest.fixture
def design():
    return design_model(make_config("pitch-hybrid"))


@pytest.fixture
def installed(tmp_path, monkeypatch):
    fake_distribution(
        tmp_path, "fake-plugin",
        {"zero": "fake_plugin:good", "broken": "fake_plugin:raises",
         "no-predict": "fake_plugin:no_predict", "lqr-integral": "fake_plugin:good"},
        MODULE,
    )  # fmt: skip
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "fake_plugin", raising=False)  # another test's copy
    return tmp_path


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_registered_plugin_is_found_by_name(installed, design):
    assert "zero" in policies.valid_names()
    policy = policies.make_policy("zero", design)
    assert type(policy).__name__ == "Zero"
    assert policies.plugin_of("zero").distribution == "fake-plugin"


def test_a_plugin_with_a_built_in_name_is_refused_by_name(installed, design):
    with pytest.warns(UserWarning, match=r"plugin 'lqr-integral' .*fake-plugin.* built-in"):
        accepted, refused = policies.plugin_table()
    assert "lqr-integral" not in accepted and len(refused) == 1
    # the built-in keeps its name
    assert type(policies.make_policy("lqr-integral", design)).__name__ == "LQRIntegral"


@pytest.mark.filterwarnings("ignore:plugin .lqr-integral.")
def test_a_name_registered_twice_is_refused(installed, tmp_path, monkeypatch):
    other = tmp_path / "other"
    fake_distribution(other, "other-plugin", {"zero": "fake_plugin:good"})
    monkeypatch.syspath_prepend(str(other))
    with pytest.warns(UserWarning, match="'zero' refused: registered more than once"):
        accepted, _ = policies.plugin_table()
    assert "zero" not in accepted


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_factory_that_raises_is_refused_naming_the_plugin(installed, design):
    with pytest.raises(ValueError, match=r"plugin 'broken'.*fake-plugin.*raised RuntimeError: no"):
        policies.make_policy("broken", design)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_factory_without_predict_is_refused_naming_the_plugin(installed, design):
    with pytest.raises(ValueError, match=r"plugin 'no-predict'.*returned int 42.*no predict"):
        policies.make_policy("no-predict", design)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_module_factory_spec_runs_unregistered_code(installed, design):
    assert policies.check_names(["fake_plugin:good"]) == ["fake_plugin:good"]
    assert type(policies.make_policy("fake_plugin:good", design)).__name__ == "Zero"
    with pytest.raises(ValueError, match=r"'nowhere:make'.*cannot import 'nowhere'.*PYTHONPATH"):
        policies.make_policy("nowhere:make", design)
    with pytest.raises(ValueError, match="has no attribute 'missing'"):
        policies.make_policy("fake_plugin:missing", design)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_editing_a_plugin_changes_its_units(installed):
    from benchmarks.runner import policy_code

    before = policy_code("zero")
    path = installed / "fake_plugin.py"
    path.write_text(path.read_text() + "\n# edited\n")
    assert policy_code("zero") != before
    assert "+" not in policy_code("lqr-integral")  # a built-in: the project's sources alone


@pytest.mark.slow
def test_the_template_installs_with_pip_and_runs_through_the_quick_suite(tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--no-index", "--target", str(target), str(TEMPLATE)],
        check=True, cwd=tmp_path, capture_output=True,
    )  # fmt: skip
    assert list(target.glob("hfv_policy_template-*.dist-info/entry_points.txt"))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(target), str(ROOT)]))
    out = tmp_path / "results"
    run = subprocess.run(
        [sys.executable, "-m", "benchmarks.cli", "run", "--quick", "--policies",
         "template-lqr,lqr-integral", "--scenarios", "pitch-hybrid", "--seeds", "2",
         "--workers", "1", "--no-progress", "--out", str(out)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    df = pd.read_csv(out / "metrics.csv")
    mine = df[(df.policy == "template-lqr") & (df.metric == "loss_of_control")]
    assert sorted(mine.seed) == [0, 1] and (mine.value == 0).all()
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["plugins"]["template-lqr"]["distribution"] == "hfv-policy-template"
    assert "template-lqr" in (out / "report.md").read_text()


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_hfv_view_finds_a_registered_plugin_and_a_spec(installed):
    from benchmarks.view import record_episodes

    trajectories = record_episodes("pitch-hybrid", 0, ["zero", "fake_plugin:good"], max_steps=5)
    assert [t.policy for t in trajectories] == ["zero", "fake_plugin.good"]  # entity-path safe
