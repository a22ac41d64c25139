# rl-zoo3 hyperparameters for sb3-contrib's RecurrentPPO ("ppo_lstm" in rl-zoo3) on HFV-v1:
# the inertia and the disturbance are hidden, so memory may help.
hfv_gym/HFV-v1: &hfv_v1
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpLstmPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.99}"
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64], vf=[64]), lstm_hidden_size=32, log_std_init=-1.0, enable_critic_lstm=False, shared_lstm=True)"
# The winged cone (hfv-train --plant winged-cone): HFV-v1's entry until tuned on it.
hfv_gym/HFVWingedCone-v0: *hfv_v1
