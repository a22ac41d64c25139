"""Checkpoints as units: their cadence, intactness, and resuming a killed or damaged run."""

import json

import pytest
from agents_support import small_config

import agents.callbacks
from agents.checkpoints import MARKER, checkpoint_every, checkpoint_steps, newest_intact, problem
from agents.manifest import sha256
from agents.ship import _tensorboard_curve
from agents.train import train


@pytest.mark.parametrize(
    "configured, total, rollout, every",
    [
        (100_000, 20_000, 4096, 4096),  # the run: a checkpoint every rollout
        (200_000, 3_000_000, 4096, 49 * 4096),  # the configured cadence, in whole rollouts
        (100_000, 200_000, 8, 20_000),  # a tenth of the run
        (128, 256, 128, 128),  # at least one rollout
    ],
)
def test_checkpoint_cadence_scales_with_the_run(configured, total, rollout, every):
    assert checkpoint_every(configured, total, rollout) == every


def test_checkpoint_cadence_refuses_nonpositive_steps():
    with pytest.raises(ValueError, match="total=0"):
        checkpoint_every(100, 0, 8)


def _fake_checkpoint(folder, steps, finished=True):
    path = folder / f"steps_{steps:012d}"
    path.mkdir(parents=True)
    (path / "model.zip").write_bytes(b"model %d" % steps)
    if finished:
        files = {"model.zip": sha256(path / "model.zip")}
        (path / MARKER).write_text(json.dumps({"steps": steps, "files": files}))
    return path


def test_the_newest_intact_checkpoint_is_chosen_and_the_skipped_ones_named(tmp_path):
    intact = _fake_checkpoint(tmp_path, 128)
    damaged = _fake_checkpoint(tmp_path, 256)
    (damaged / "model.zip").write_bytes(b"truncat")
    unfinished = _fake_checkpoint(tmp_path, 384, finished=False)
    (tmp_path / ".partial-512-x").mkdir()  # a kill while assembling one: never read
    warnings = []
    assert newest_intact(tmp_path, warn=warnings.append) == intact
    assert warnings == [
        f"warning: skipping checkpoint {unfinished}: no {MARKER} (written last): "
        "the checkpoint was not finished",
        f"warning: skipping checkpoint {damaged}: model.zip differs from its checksum in "
        f"{MARKER} (damaged)",
    ]
    assert checkpoint_steps(tmp_path) == [128]
    (intact / "model.zip").unlink()
    assert problem(intact) == "model.zip is missing"
    assert newest_intact(tmp_path, warn=warnings.append) is None


def test_a_short_run_checkpoints_and_its_steps_are_in_the_checkpoint(tmp_path):
    # 512 steps with the default cadence of 100_000: a tenth of the run, one 128-step rollout.
    config = small_config(tmp_path, "ppo", timesteps=512, checkpoint_freq=100_000)
    run_dir = train(config)
    assert checkpoint_steps(run_dir / "checkpoints") == [384, 512]  # the last two are kept
    last = run_dir / "checkpoints" / "steps_000000000512"
    assert json.loads((last / "clock.json").read_text())["timesteps"] == 512
    assert sorted(json.loads((last / MARKER).read_text())["files"]) == [
        "clock.json",
        "model.zip",
        "vecnormalize.pkl",
    ]


class KilledError(Exception):
    """Stands in for the process being killed."""


@pytest.mark.slow
def test_a_killed_run_resumes_from_its_checkpoint_without_the_killed_attempts_work(
    tmp_path, monkeypatch, capsys
):
    # Validations at 128, 256, 384; checkpoints where rollouts start (128, 256, 384, ...).
    config = small_config(tmp_path, "ppo", timesteps=512, eval_freq=128)
    validate = agents.callbacks.ValidationEval._on_step

    def validate_then_die(self):
        keep_going = validate(self)
        if self.num_timesteps >= 384:  # validated at 384, the 384 checkpoint not yet written
            raise KilledError
        return keep_going

    monkeypatch.setattr(agents.callbacks.ValidationEval, "_on_step", validate_then_die)
    with pytest.raises(KilledError):
        train(config)
    run_dir = tmp_path / "runs" / config.name
    assert checkpoint_steps(run_dir / "checkpoints") == [128, 256]
    killed_rows = (run_dir / "eval_curve.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in killed_rows[1:]] == ["128", "256", "384"]
    monkeypatch.undo()
    capsys.readouterr()

    train(config)
    out = capsys.readouterr().out
    checkpoint = run_dir / "checkpoints" / "steps_000000000256"
    assert f"from the checkpoint at 256 steps: {checkpoint}" in out
    rows = (run_dir / "eval_curve.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["128", "256", "384", "512"]
    assert rows[:3] == killed_rows[:3]  # the kept part, untouched
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["timesteps"] == 512 and meta["invocations"] == 2
    # Each attempt has its TensorBoard folder; the second one's steps continue from 256.
    attempts = sorted(p.name for p in (run_dir / "tb").iterdir())
    assert attempts == ["attempt_01_from_0", "attempt_02_from_256"]
    assert min(_logged_steps(run_dir / "tb" / attempts[1], "time/fps")) > 256


def _logged_steps(folder, tag):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(folder), size_guidance={"scalars": 0})
    acc.Reload()
    return [e.step for e in acc.Scalars(tag)]


@pytest.mark.slow
def test_a_damaged_last_checkpoint_falls_back_to_the_intact_one(tmp_path, capsys):
    config = small_config(tmp_path, "ppo", timesteps=256)
    run_dir = train(config)
    last = run_dir / "checkpoints" / "steps_000000000256"
    data = (last / "model.zip").read_bytes()
    (last / "model.zip").write_bytes(data[: len(data) // 2])
    capsys.readouterr()
    config.timesteps = 384
    train(config)
    out = capsys.readouterr().out
    assert f"warning: skipping checkpoint {last}: model.zip differs from its checksum" in out
    assert "from the checkpoint at 128 steps" in out
    assert checkpoint_steps(run_dir / "checkpoints") == [256, 384]  # the damaged one replaced
    assert json.loads((run_dir / "metadata.json").read_text())["timesteps"] == 384


def test_the_shipped_training_curve_drops_a_killed_attempts_later_steps(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    # The first attempt was killed at 300 after its checkpoint at 200; the second resumed at 200.
    logged = {
        "attempt_01_from_0": {100: 1.0, 200: 2.0, 250: -2.5, 300: -3.0},
        "attempt_02_from_200": {300: 3.0, 400: 4.0},
    }
    for folder, values in logged.items():
        writer = SummaryWriter(str(tmp_path / folder))
        for step, value in values.items():
            writer.add_scalar("rollout/ep_rew_mean", value, step)
        writer.close()
    curve = _tensorboard_curve(tmp_path, "rollout/ep_rew_mean")
    assert curve == [(100, 1.0), (200, 2.0), (300, 3.0), (400, 4.0)]
