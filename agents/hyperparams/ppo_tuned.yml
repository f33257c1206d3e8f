# A second PPO configuration for shakenv/BeadColumn-v0 (rl-baselines3-zoo format), tried in
# the leaderboard run of docs/leaderboard.md after ppo.yml's run failed to beat random
# search: a larger learning rate, longer rollouts, a little entropy bonus and a narrower
# initial policy (log_std_init -0.5: std 0.6 instead of 1, fewer actions clipped at the
# box's edges). Not the default: its best validation return (0.97) was below ppo.yml's
# (1.16), so ppo.yml stays. Use it with
#   shakenv train --algo ppo --hyperparams agents/hyperparams/ppo_tuned.yml --out DIR
shakenv/BeadColumn-v0:
  n_timesteps: !!float 3e4
  policy: "MlpPolicy"
  n_envs: 4
  normalize: true
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 1e-3
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.001
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-0.5)"
