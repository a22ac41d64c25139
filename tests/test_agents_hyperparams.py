"""The zoo files reach the agents as rl-zoo3 reads them, and with the values they had before."""

import inspect

import pytest

from agents.hyperparams import ZOO_DIR, load_hyperparams, make_action_noise

PPO_COMMON = dict(gamma=0.99, gae_lambda=0.95, learning_rate=3e-4, clip_range=0.2, ent_coef=0.0,
                  max_grad_norm=0.5, n_steps=256)  # fmt: skip
OFF_POLICY = dict(learning_rate=1e-3, buffer_size=300000, batch_size=256, learning_starts=5000,
                  gamma=0.99, tau=0.01, train_freq=8, gradient_steps=4,
                  policy_kwargs={"net_arch": [64, 64]})  # fmt: skip
PPO_NET = {"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "log_std_init": -1.0}
NORM_PPO = {"norm_obs": True, "norm_reward": True, "gamma": 0.99}
NORM_OFF = {"norm_obs": True, "norm_reward": False}
#: What each file gave with the parser written here before rl-zoo3's was used:
#: (n_envs, n_timesteps, policy, VecNormalize kwargs, constructor kwargs).
BEFORE = {
    "ppo": (16, 3_000_000, "MlpPolicy", NORM_PPO,
            dict(PPO_COMMON, batch_size=512, n_epochs=10, policy_kwargs=PPO_NET)),
    "ppo_residual": (16, 2_000_000, "MlpPolicy", NORM_PPO,
                     dict(PPO_COMMON, batch_size=512, n_epochs=10, policy_kwargs=PPO_NET)),
    "ppo_lstm": (16, 1_000_000, "MlpLstmPolicy", NORM_PPO,
                 dict(PPO_COMMON, batch_size=1024, n_epochs=5,
                      policy_kwargs={"net_arch": {"pi": [64], "vf": [64]}, "lstm_hidden_size": 32,
                                     "log_std_init": -1.0, "enable_critic_lstm": False,
                                     "shared_lstm": True})),
    "sac": (1, 100_000, "MlpPolicy", NORM_OFF, dict(OFF_POLICY, ent_coef="auto")),
    "td3": (1, 100_000, "MlpPolicy", NORM_OFF, dict(OFF_POLICY, action_noise=("normal", 0.1))),
}  # fmt: skip


def effective(value):
    """What an agent sees of a hyperparameter: a schedule as its values over training."""
    if callable(value):
        return ("schedule", tuple(value(p) for p in (1.0, 0.5, 0.0)))
    if isinstance(value, float):
        return ("schedule", (value, value, value))
    return value


def vecnormalize_kwargs(normalize: dict) -> dict:
    """``normalize`` with VecNormalize's defaults filled in: what the wrapper is built with."""
    from stable_baselines3.common.vec_env import VecNormalize

    defaults = {
        name: p.default
        for name, p in inspect.signature(VecNormalize.__init__).parameters.items()
        if p.default is not inspect.Parameter.empty
    }
    return {**defaults, **normalize}


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_every_zoo_file_gives_the_agents_the_hyperparameters_it_gave_before(name):
    n_envs, n_timesteps, policy, normalize, kwargs = BEFORE[name]
    hp = load_hyperparams(ZOO_DIR / f"{name}.yml")
    assert (hp.n_envs, hp.n_timesteps, hp.policy) == (n_envs, n_timesteps, policy)
    assert vecnormalize_kwargs(hp.normalize) == vecnormalize_kwargs(normalize)
    schedules = ("learning_rate", "clip_range")
    got = {k: effective(v) if k in schedules else v for k, v in hp.algo_kwargs.items()}
    want = {k: effective(v) if k in schedules else v for k, v in kwargs.items()}
    assert got == want


def test_rl_zoo3_strings_are_understood_and_bad_ones_named(tmp_path):
    path = tmp_path / "zoo.yml"
    path.write_text(
        "hfv_gym/HFV-v1:\n  n_timesteps: 1000\n  learning_rate: lin_1e-3\n"
        "  train_freq: [4, step]\n  normalize: true\n"
    )
    hp = load_hyperparams(path)
    assert hp.algo_kwargs["learning_rate"](0.5) == pytest.approx(5e-4)
    assert hp.algo_kwargs["train_freq"] == (4, "step")
    assert vecnormalize_kwargs(hp.normalize)["norm_reward"] is True
    path.write_text("hfv_gym/HFV-v1:\n  n_timesteps: 1000\n  env_wrapper: gymnasium.Wrapper\n")
    with pytest.raises(ValueError, match="env_wrapper"):
        load_hyperparams(path)
    path.write_text("hfv_gym/HFV-v1:\n  n_envs: 2\n")
    with pytest.raises(ValueError, match="n_timesteps"):
        load_hyperparams(path)
    path.write_text("hfv_gym/HFV-v1:\n  n_timesteps: 1000\n  noise_type: pink\n")
    with pytest.raises(ValueError, match="noise_type must be 'normal' or 'ornstein-uhlenbeck'"):
        load_hyperparams(path)


def test_action_noise_is_rl_zoo3s():
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    normal = make_action_noise(("normal", 0.1), n_actions=2)
    assert isinstance(normal, NormalActionNoise) and list(normal._sigma) == [0.1, 0.1]
    assert isinstance(make_action_noise(("ornstein-uhlenbeck", 0.2)), OrnsteinUhlenbeckActionNoise)
    assert make_action_noise(None) is None
