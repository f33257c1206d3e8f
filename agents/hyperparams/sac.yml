# SAC hyperparameters for shakenv/BeadColumn-v0, in the rl-baselines3-zoo format (see
# ppo.yml). Off-policy: every transition is reused, which matters when a transition costs
# a simulation (~0.1 s). gradient_steps = n_envs keeps one update per transition.
shakenv/BeadColumn-v0:
  n_timesteps: !!float 2e4
  policy: "MlpPolicy"
  n_envs: 4
  # observations only: SAC's entropy tuning wants the raw reward scale
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 7.3e-4
  buffer_size: 50000
  learning_starts: 500
  batch_size: 256
  tau: 0.01
  gamma: 0.98
  train_freq: 1
  gradient_steps: 4
  ent_coef: "auto"
  policy_kwargs: "dict(net_arch=[256, 256])"
