# PPO for the fast "curve" env (issue 12: ~10^3 env steps/s warm on 2 cores), zoo format.
# 8 envs x 256 steps = 64 episodes of 32 trials per update.
shakenv/BeadColumn-v0:
  n_timesteps: !!float 5e5
  policy: "MlpPolicy"
  n_envs: 8
  normalize: true
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"
