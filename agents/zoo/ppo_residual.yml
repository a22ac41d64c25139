# PPO hyperparameters for the residual agent (added to the repaired hybrid NDI's action):
# `hfv-train --algo ppo --residual repaired-hybrid-ndi --residual-scale 0.5`. Same format as ppo.yml.
# The same PPO settings; tried: scale 0.2 and 0.5 with log_std_init -2 stayed at the NDI's IAE
# (too little exploration to find a better transient), hence -1 here (docs/agents.md).
hfv_gym/HFV-v1: &hfv_v1
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.99}"
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
# The winged cone (hfv-train --plant winged-cone): HFV-v1's entry until tuned on it.
hfv_gym/HFVWingedCone-v0: *hfv_v1
