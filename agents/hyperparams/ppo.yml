# PPO hyperparameters for shakenv/BeadColumn-v0, in the rl-baselines3-zoo format: one
# block per env id; read with yaml.safe_load by agents.sb3_agents.load_hyperparams, which
# checks every key against stable-baselines3's PPO signature and its type (a typo raises).
#
# Sized for 2 CPU cores: the env answers ~10-20 steps/s (model="auto": the simulator only
# near threshold), so a run is ~1e4-5e4 timesteps. Short rollouts (4 envs x 128 steps =
# 16 episodes of 32 trials) give ~40-100 policy updates in such a run.
shakenv/BeadColumn-v0:
  n_timesteps: !!float 2e4
  policy: "MlpPolicy"
  n_envs: 4
  # VecNormalize: observations and rewards (the zoo's `normalize: true`)
  normalize: true
  n_steps: 128
  batch_size: 128
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"
