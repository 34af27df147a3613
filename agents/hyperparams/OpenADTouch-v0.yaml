# PPO / SAC settings for OpenADTouch-v0 (rl-baselines3-zoo style).
# Keys other than the run keys (policy, n_envs, n_timesteps, normalize, env_kwargs, eval_freq,
# eval_episodes, checkpoint_freq, vec_env) go to the SB3 algorithm as they are.
ppo:
  policy: MultiInputPolicy
  n_envs: 2
  vec_env: dummy            # the env is cheap: DummyVecEnv beats SubprocVecEnv on 2 cores
  n_timesteps: 1000000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {obs_mode: state, reward_mode: dense}
  eval_freq: 25000
  eval_episodes: 50
  checkpoint_freq: 50000
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3e-4
  gamma: 0.98
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: {net_arch: [256, 256]}

sac:
  policy: MultiInputPolicy
  n_envs: 1
  n_timesteps: 300000
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {obs_mode: state, reward_mode: dense}
  eval_freq: 20000
  eval_episodes: 50
  checkpoint_freq: 50000
  learning_rate: 3e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  learning_starts: 2000
  policy_kwargs: {net_arch: [256, 256]}
