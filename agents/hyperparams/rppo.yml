# RecurrentPPO (sb3-contrib) hyperparameters for shakenv/BeadColumn-v0, rl-baselines3-zoo
# format (read by agents.sb3.hyperparams.load_hyperparams; every key checked). An LSTM
# policy: it keeps its own memory of the episode's trials on top of the observation's
# bracket. Sized for 2 CPU cores and the "curve" env (~10^3 steps/s warm).
shakenv/BeadColumn-v0:
  n_timesteps: !!float 5e5
  policy: "MlpLstmPolicy"
  n_envs: 8
  normalize: true
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]))"
