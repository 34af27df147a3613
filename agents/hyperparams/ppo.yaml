# PPO settings for the openad-gym envs: an RL Zoo (rl-baselines3-zoo) hyperparameter file, one
# section per env id. The same file drives both trainers (docs/zoo.md):
#   openad-gym train --env OpenADTouch-v0 --algo ppo
#   python -m rl_zoo3.train --algo ppo --env OpenADTouch-v0 --gym-packages openad_gym \
#       -conf agents/hyperparams/ppo.yaml --eval-freq -1
# Zoo keys: policy, n_envs, n_timesteps, normalize (VecNormalize keywords; gamma is the algo's),
# env_kwargs (gymnasium.make keywords), env_wrapper, callback. Every other key goes to SB3's PPO.
# Our run settings are the keywords of OpenADRunCallback (per-goal success evaluation every
# eval_freq env steps over eval_episodes episodes, best/ and final/ policy folders, checkpoints
# every checkpoint_freq env steps). n_timesteps is each task's step budget for PPO from scratch
# (issue 24: Touch 2M, Grasp 3M), so `openad-gym train --env <id>` with no flags runs the recipe
# scripts/train_seeds.sh trains over seeds. DummyVecEnv is the default of both tools (--vec-env): the env
# is cheap, and on 2 cores it beats SubprocVecEnv.

OpenADTouch-v0:
  policy: MultiInputPolicy
  n_envs: 2
  n_timesteps: 2000000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {obs_mode: state, reward_mode: dense}
  env_wrapper: openad_gym.agents.wrappers.RecoverEnvErrors
  callback:
    - openad_gym.agents.zoo.OpenADRunCallback: {eval_freq: 100000, eval_episodes: 50, checkpoint_freq: 50000}
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3e-4
  gamma: 0.98
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: {net_arch: [256, 256]}

# Grasp-and-lift needs a longer horizon, staged dense rewards and, to stay learnable on 2 CPU
# cores, the grasp primitive (envs/grasp.py): PPO learns where to put the open gripper, at which
# yaw, and when to grasp; closing, lifting and holding are scripted. The observation carries the
# grasp planned on the perceived cloud (grasp_proposal, envs/grasp_proposal.py) and the
# controller's commanded target (command_obs: the action moves it, envs/control.py) and the gap
# from that target to the proposal on a centimetre scale (proposal_near). An action entry turns
# the tool top-down or horizontal (grasp_approach: auto), so bodies (wrap_grasp) are goals. The shipped
# policy is behaviour-cloned from the scripted planner (scripts/train_grasp.sh); these settings
# are its policy's and what a PPO fine-tune (train --resume) or a run from scratch uses.
OpenADGrasp-v0:
  policy: MultiInputPolicy
  n_envs: 2
  n_timesteps: 3000000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {obs_mode: state, reward_mode: dense, control_mode: pd_ee_delta_pos_yaw_grasp, grasp_proposal: true,
               command_obs: true, proposal_near: true, grasp_approach: auto}
  env_wrapper: openad_gym.agents.wrappers.RecoverEnvErrors
  callback:
    - openad_gym.agents.zoo.OpenADRunCallback: {eval_freq: 100000, eval_episodes: 50, checkpoint_freq: 50000}
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3e-4
  gamma: 0.98
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: {net_arch: [256, 256]}
