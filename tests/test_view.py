"""benchmarks.view: episodes logged to rerun, read back with rerun's own reader (rerun-sdk 0.41).

The trajectories come from the real evaluator (:func:`benchmarks.rollout.rollout`) driven by
tiny inline policies, so these tests do not depend on the baselines package.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from benchmarks import view  # noqa: E402
from benchmarks.rollout import rollout  # noqa: E402
from hfv_gym.params import PRESETS  # noqa: E402
from hfv_gym.plant import linear_model  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SCENARIO, SEED, STEPS = "pitch-hybrid", 3, 1200  # 12 s: past the morph at 8.5 s


class Proportional:
    """``delta_e = kp e_theta + kd q`` in observation degrees; optional fake diagnostics."""

    def __init__(self, kp: float, kd: float = 0.5, diagnostics: bool = False) -> None:
        self.kp, self.kd = kp, kd
        if diagnostics:
            self.diagnostics = self._diagnostics

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        action = np.clip(0.1 * (self.kp * obs[:, 8] + self.kd * obs[:, 1]), -1, 1)[:, None]
        count = np.zeros(len(obs)) if state is None else state + 1
        return action.astype(np.float32), count

    def _diagnostics(self, state):
        n = np.atleast_1d(state).astype(float)
        return {
            "disturbance_estimate": np.stack([1e-3 * n, 2e-3 * n, -1e-3 * n], axis=1),
            "theta1": np.stack([n, -n, 0.5 * n], axis=1),
            "theta2": n[:, None] ** 0.5,
        }


@pytest.fixture(scope="module")
def trajectories():
    return [
        rollout(
            Proportional(1.0, diagnostics=True),
            SCENARIO,
            [SEED],
            policy_name="p-soft",
            max_steps=STEPS,
        ),
        rollout(Proportional(3.0), SCENARIO, [SEED], policy_name="p-stiff", max_steps=STEPS),
    ]


def write_rrd(path: Path, trajectories, log=view.log_trajectories) -> Path:
    recording = rr.RecordingStream(view.APP_ID, recording_id="test")
    recording.save(str(path), default_blueprint=view.make_blueprint(trajectories))
    log(trajectories, recording)
    recording.flush()
    recording.disconnect()
    return path


def read_temporal(path: Path) -> dict[str, dict[str, tuple[np.ndarray, list]]]:
    """entity -> component -> (t in ns, values per row), merged over chunks and sorted by t."""
    parts: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.is_static or view.TIMELINE not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        t = batch.column(view.TIMELINE).cast("int64").to_numpy()
        for name in batch.schema.names:
            if name == "rerun.controls.RowId" or name in chunk.timeline_names:
                continue  # row ids, and log_time / log_tick, which rr.log adds
            parts.setdefault(chunk.entity_path, {}).setdefault(name, []).append(
                (t, batch.column(name).to_pylist())
            )
    out = {}
    for entity, components in parts.items():
        out[entity] = {}
        for name, pieces in components.items():
            t = np.concatenate([p[0] for p in pieces])
            values = [v for p in pieces for v in p[1]]
            order = np.argsort(t, kind="stable")
            out[entity][name] = (t[order], [values[i] for i in order])
    return out


def scalars(data, entity: str) -> tuple[np.ndarray, np.ndarray]:
    t, values = data[entity]["Scalars:scalars"]
    return t, np.array(values, dtype=float)


def nanos(t: np.ndarray) -> np.ndarray:
    return np.rint(t * 1e9).astype(np.int64)


@pytest.fixture(scope="module")
def rrd(tmp_path_factory, trajectories) -> Path:
    return write_rrd(tmp_path_factory.mktemp("view") / "episode.rrd", trajectories)


@pytest.fixture(scope="module")
def data(rrd):
    return read_temporal(rrd)


def test_entity_paths(data, trajectories):
    expected = {"/reference/theta", "/disturbance/alpha", "/disturbance/q", "/disturbance/theta"}
    for tr in trajectories:
        root = f"/policies/{tr.policy}"
        expected |= {
            f"{root}/{leaf}"
            for leaf in ("alpha", "q", "theta", "elevator", "dS", "reward", "Nys", "mu")
        }
        expected |= {
            f"{root}/vehicle/body",
            f"{root}/vehicle/velocity",
            f"{root}/vehicle/body/morph_left",
            f"{root}/vehicle/body/morph_right",
        }
    expected |= {
        "/policies/p-soft/disturbance_estimate/alpha",
        "/policies/p-soft/adaptive/theta1",
        "/policies/p-soft/adaptive/theta2",
    }
    assert expected <= set(data)
    assert "/reference/alpha" not in data  # alpha is not tracked in pitch-hybrid
    assert not any(p.startswith("/policies/p-stiff/adaptive") for p in data)


def test_states_equal_the_trajectory(data, trajectories):
    for tr in trajectories:
        for j, ch in enumerate(view.CHANNELS):
            t, v = scalars(data, f"/policies/{tr.policy}/{ch}")
            np.testing.assert_array_equal(t, nanos(tr.t))
            np.testing.assert_array_equal(v[:, 0], np.degrees(tr.state[:, 0, j]))
        t, v = scalars(data, f"/policies/{tr.policy}/elevator")
        np.testing.assert_array_equal(v[:, 0], np.degrees(tr.elevator[:, 0]))
        t, v = scalars(data, f"/policies/{tr.policy}/reward")
        np.testing.assert_array_equal(t, nanos(tr.t[1:]))  # reward of step k -> k+1 at t[k+1]
        np.testing.assert_array_equal(v[:, 0], tr.reward[:, 0])
    tr = trajectories[0]
    _, v = scalars(data, "/reference/theta")
    np.testing.assert_array_equal(v[:, 0], np.degrees(tr.reference[:, 0, 2]))
    _, v = scalars(data, "/disturbance/q")
    np.testing.assert_array_equal(v[:, 0], np.degrees(tr.disturbance[:, 0, 1]))
    assert np.abs(v).max() > 1.0  # the eq-82 disturbance is on (0.07 rad/s^2 = 4 deg/s^2)


def test_nys_and_mu_from_the_true_derivative(data, trajectories):
    """Nys (eq 78) by a plain per-row loop with the episode's own inertia, d_mu and dS."""
    params = PRESETS["table2"]
    tr = trajectories[1]
    inertia, d_mu = tr.draws.inertia[0], tr.draws.d_mu[0]
    assert inertia != params.Iy0  # the hybrid scenario draws a perturbed inertia
    expected = []
    for k in range(len(tr.t)):
        A, B = linear_model(params, tr.dS[k, 0], inertia, d_mu)
        u = tr.elevator[min(k + 1, tr.n_steps), 0]  # deflection held over the step from t_k
        x = tr.state[k, 0]
        xdot = A @ x + B[:, 0] * u + tr.disturbance[k, 0]
        expected.append(params.V / params.g * (x[1] - xdot[0]) + params.l_xs / params.g * xdot[1])
    _, nys = scalars(data, f"/policies/{tr.policy}/Nys")
    np.testing.assert_allclose(nys[:, 0], expected, rtol=1e-9, atol=1e-9)
    _, mu = scalars(data, f"/policies/{tr.policy}/mu")
    np.testing.assert_array_equal(mu[:, 0], np.degrees(tr.state[:, 0, 2] - tr.state[:, 0, 0]))


def test_diagnostics(data, trajectories):
    tr = trajectories[0]
    _, v = scalars(data, "/policies/p-soft/disturbance_estimate/q")
    np.testing.assert_allclose(v[:, 0], np.degrees(tr.diagnostics["disturbance_estimate"][:, 0, 1]))
    _, v = scalars(data, "/policies/p-soft/adaptive/theta1")
    assert v.shape == (len(tr.t), 3)
    np.testing.assert_array_equal(v, tr.diagnostics["theta1"][:, 0])


def test_poses_and_morph(data, trajectories):
    """Body pitch alpha0 + theta, velocity at mu, tip panels adding exactly dS (float32)."""
    tr = trajectories[0]
    root = f"/policies/{tr.policy}/vehicle"
    alpha0 = np.radians(PRESETS["table2"].alpha0_deg)
    t, q = data[f"{root}/body"]["Transform3D:quaternion"]
    q = np.array([row[0] for row in q])
    np.testing.assert_array_equal(t, nanos(tr.t))
    np.testing.assert_allclose(
        2 * np.arctan2(-q[:, 1], q[:, 3]), alpha0 + tr.state[:, 0, 2], atol=1e-6
    )
    _, q = data[f"{root}/velocity"]["Transform3D:quaternion"]
    q = np.array([row[0] for row in q])
    mu = tr.state[:, 0, 2] - tr.state[:, 0, 0]
    np.testing.assert_allclose(2 * np.arctan2(-q[:, 1], q[:, 3]), mu, atol=1e-6)
    _, scale = data[f"{root}/body/morph_left"]["Transform3D:scale"]
    span = np.array([row[0][1] for row in scale])
    added = 2 * span * view._WING_TIP_CHORD  # two tip panels of the tip chord
    morphed = tr.dS[:, 0] > 1e-3
    assert morphed.any() and not morphed.all()
    np.testing.assert_allclose(added[morphed], tr.dS[morphed, 0], rtol=1e-6)


def test_drawn_wing_area_is_S():
    S = PRESETS["table2"].S
    v, tri = view._wing_mesh(S)
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    assert area == pytest.approx(S)


def test_blueprint_and_provenance_in_the_file(rrd):
    reader = RrdReader(rrd)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    texts = []
    for chunk in reader.stream().to_chunks():
        if chunk.entity_path == "/provenance":
            texts += chunk.to_record_batch().column("TextDocument:text").to_pylist()
    assert texts and "pitch-hybrid" in texts[0][0] and f"seed `{SEED}`" in texts[0][0]
    assert "commit: `" in texts[0][0]


def test_rerun_verifies_the_file(rrd):
    proc = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "verify", str(rrd)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_row_by_row_logs_the_same_data(tmp_path, trajectories):
    """The naive anchor of the logging figure logs exactly what send_columns logs."""
    short = [
        rollout(
            Proportional(2.0, diagnostics=True), SCENARIO, [SEED], policy_name="p", max_steps=30
        )
    ]
    columns = read_temporal(write_rrd(tmp_path / "columns.rrd", short))
    rows = read_temporal(write_rrd(tmp_path / "rows.rrd", short, log=view._log_rows))
    assert set(columns) == set(rows)
    for entity, components in columns.items():
        assert set(components) == set(rows[entity]), entity
        for name, (t, values) in components.items():
            np.testing.assert_array_equal(t, rows[entity][name][0])
            assert values == rows[entity][name][1], (entity, name)


def test_bad_input_raises_value_error(trajectories):
    recording = rr.RecordingStream(view.APP_ID)
    recording.memory_recording()
    with pytest.raises(ValueError, match="at least one"):
        view.log_trajectories([], recording)
    with pytest.raises(ValueError, match="distinct"):
        view.log_trajectories([trajectories[0], trajectories[0]], recording)
    other = rollout(Proportional(1.0), SCENARIO, [SEED + 1], policy_name="other", max_steps=5)
    with pytest.raises(ValueError, match="share scenario and seed"):
        view.log_trajectories([trajectories[0], other], recording)
    with pytest.raises(ValueError, match="episode 2"):
        view.log_trajectories(trajectories, recording, episode=2)
    bad = rollout(Proportional(1.0), SCENARIO, [SEED], policy_name="a/b", max_steps=5)
    with pytest.raises(ValueError, match="'a/b'"):
        view.log_trajectories([bad], recording)


def test_unknown_policy_lists_valid_names():
    from hfv_gym.core import design_model, make_config

    with pytest.raises(ValueError, match=r"unknown policy 'no-such-policy'; valid policies"):
        view.make_policy("no-such-policy", design_model(make_config(SCENARIO)))


def test_cli_rejects_unknown_names(capsys):
    with pytest.raises(SystemExit) as exc:
        view.main(["--policies", "no-such-policy", "--out", "unused.rrd"])
    assert exc.value.code == 2
    assert "no-such-policy" in capsys.readouterr().err


def test_cli_writes_a_file_without_display(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(view, "make_policy", lambda name, design: Proportional(float(len(name))))
    assert (
        view.main(
            ["--scenario", SCENARIO, "--seed", "1", "--policies", "ab,abc", "--max-steps", "40"]
        )
        == 0
    )
    out = tmp_path / f"hfv-{SCENARIO}-seed1.rrd"
    assert out.exists()
    data = read_temporal(out)
    assert {"/policies/ab/theta", "/policies/abc/theta"} <= set(data)
    assert len(scalars(data, "/policies/ab/theta")[0]) == 41


def test_hfv_gym_never_imports_rerun():
    code = "import hfv_gym, hfv_gym.env, hfv_gym.vector_env, sys; assert 'rerun' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_only_view_imports_rerun_and_nobody_imports_view_at_top_level():
    for path in sorted((REPO / "hfv_gym").glob("*.py")) + sorted(
        (REPO / "benchmarks").glob("*.py")
    ):
        if path.name == "view.py":
            continue
        for node in ast.parse(path.read_text()).body:  # top-level statements only
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [f"{node.module}.{a.name}" for a in node.names] + [node.module or ""]
            else:
                continue
            for name in names:
                assert not name.startswith("rerun"), f"{path.name} imports {name}"
                assert name not in ("benchmarks.view", "None.view"), f"{path.name} imports {name}"


@pytest.mark.slow
def test_logging_figures():
    records = view.logging_figures(repeats=1)
    assert [r["anchor_name"] for r in records] == ["target", "send_columns (figure above)"]
    columns, naive = records
    assert columns["anchor"] == 1.0 and columns["goal"] == "<= 1.0" and columns["unit"] == "s"
    assert naive["anchor"] == columns["ours"]
    for r in records:
        assert r["ratio"] == pytest.approx(r["ours"] / r["anchor"])
        assert r["ours"] > 0


def test_cli_runs_a_scenario_file(tmp_path, monkeypatch):
    path = tmp_path / "remark.yaml"
    path.write_text("name: fast-morph\nbase: pitch-hybrid\nduration: 0.5\nmorph_time: 0.2\n")
    monkeypatch.setattr(view, "make_policy", lambda name, design: Proportional(2.0))
    out = tmp_path / "episode.rrd"
    argv = ["--scenario-file", str(path), "--seed", "2", "--policies", "p", "--out", str(out)]
    assert view.main(argv) == 0
    data = read_temporal(out)
    assert len(scalars(data, "/policies/p/theta")[0]) == 51  # the file's 0.5 s, not 20 s


@pytest.mark.parametrize(
    "args, message",
    [
        (["--scenario-file", "{path}"], "field 'duration' must be a number, got 'soon'"),
        (["--scenario-file", "{path}", "--scenario", SCENARIO], "not both"),
    ],
)
def test_cli_refuses_a_bad_scenario_file_by_field(tmp_path, capsys, args, message):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\nbase: pitch-hybrid\nduration: soon\n")
    with pytest.raises(SystemExit) as exc:
        view.main([a.format(path=path) for a in args] + ["--out", str(tmp_path / "x.rrd")])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
