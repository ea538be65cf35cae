# Residual SAC operator on top of `repulsive` (avnsi-gym train --config configs/train/sac.yaml).
# Not the shipped agent (PPO is, configs/train/ppo.yaml); SAC's per-step updates are ~10x slower here.
algo: SAC
policy: MlpPolicy
n_envs: 2
vec_env: dummy
normalize: true
norm_reward: false
clip_obs: 10.0
total_timesteps: 60000
seed: 0
env_id: avnsi_gym/NullSpaceReach-v0
max_episode_steps: 900
checkpoint_freq: 20000
torch_threads: 1
residual:
  base: repulsive
  scale: 0.3
  base_config: ""                 # repulsive.yaml (with the look-ahead for moving obstacles)
scenarios:
  - {scenario: clutter, scenario_split: train}
  - {scenario: moving_human, scenario_split: train}
  - {scenario: paper_task2_toolbox, env_id: avnsi_gym/NullSpaceTrack-v0}
  - {scenario: paper_task1_coworker}
eval:
  scenarios:
    - {scenario: clutter, scenario_split: heldout}
    - {scenario: moving_human, scenario_split: heldout}
  eval_freq: 20000
  n_eval_episodes: 4
  max_episode_steps: 900
hyperparams:
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 4
  gradient_steps: 1
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
env_kwargs: {}
