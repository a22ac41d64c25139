# rl-zoo3 hyperparameters for SAC on HFV-v1. Off-policy training is gradient-bound on two cores:
# a small net and half a gradient step per environment step (train_freq 8, gradient_steps 4).
hfv_gym/HFV-v1: &hfv_v1
  n_envs: 1
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.01
  train_freq: 8
  gradient_steps: 4
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"
# The winged cone (hfv-train --plant winged-cone): HFV-v1's entry until tuned on it.
hfv_gym/HFVWingedCone-v0: *hfv_v1
