"""rl-zoo3 as a client: our hyperparameter file trains through ``python -m rl_zoo3.train``."""

import subprocess
import sys

import pytest

from agents.hyperparams import ZOO_DIR

pytestmark = pytest.mark.slow


def test_rl_zoo3_trains_with_our_conf_file(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        "hfv_gym/HFV-v1",
        "--gym-packages",
        "hfv_gym",
        "--conf-file",
        str(ZOO_DIR / "ppo.yml"),
        "-n",
        "300",
        "-f",
        str(tmp_path),
        "--env-kwargs",
        "scenario:'train'",
        "--eval-freq",
        "-1",
        "--num-threads",
        "1",
        "--device",
        "cpu",
        "--hyperparams",
        "n_envs:2",
        "n_steps:64",
        "batch_size:64",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    run = tmp_path / "ppo" / "hfv_gym-HFV-v1_1"
    assert (run / "hfv_gym-HFV-v1.zip").is_file()
    assert (run / "hfv_gym-HFV-v1" / "vecnormalize.pkl").is_file()
