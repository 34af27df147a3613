# PPO / SAC settings for OpenADGrasp-v0. Grasp-and-lift needs a longer horizon, staged dense
# rewards and, to stay learnable on 2 CPU cores, a grasp primitive.
# PPO uses the grasp primitive (envs/grasp.py): it learns where to put the open gripper, at
# which yaw, and when to grasp; closing, lifting and holding are scripted.
ppo:
  policy: MultiInputPolicy
  n_envs: 2
  vec_env: dummy
  n_timesteps: 1000000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {obs_mode: state, reward_mode: dense, control_mode: pd_ee_delta_pos_yaw_grasp}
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
  n_timesteps: 500000
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {obs_mode: state, reward_mode: dense}
  eval_freq: 20000
  eval_episodes: 50
  checkpoint_freq: 50000
  learning_rate: 3e-4
  buffer_size: 500000
  batch_size: 256
  gamma: 0.99
  tau: 0.02
  learning_starts: 5000
  policy_kwargs: {net_arch: [256, 256]}
