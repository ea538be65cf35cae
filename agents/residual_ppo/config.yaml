# Residual PPO operator on top of `planner` (avnsi-gym train --config configs/train/ppo.yaml).
# action = clip(planner_action + residual.scale * policy_action, -1, 1); the policy sees the flattened
# observation plus the planner's action. Reward: the env's own (configs/env/reach.yaml, track.yaml).
algo: PPO
policy: MlpPolicy
n_envs: 6
vec_env: dummy            # dummy | subproc
normalize: true           # VecNormalize on observations ...
norm_reward: true         # ... and rewards
clip_obs: 10.0
total_timesteps: 150000
seed: 0
env_id: avnsi_gym/NullSpaceReach-v0
max_episode_steps: 900    # train episodes: 30 s (covers the moving obstacles' 6-28 s)
checkpoint_freq: 50000
torch_threads: 1
residual:
  base: planner     # none | repulsive | planner
  scale: 0.3
  base_config: ""   # "" = the base's default config (configs/operators/planner.yaml); e.g. repulsive_static for that base
scenarios:                # cycled across the n_envs envs: half the envs are moving_human (every held-out collision is there)
  - {scenario: moving_human, scenario_split: train}
  - {scenario: clutter, scenario_split: train}
  - {scenario: moving_human, scenario_split: train}
  - {scenario: paper_task2_toolbox, env_id: avnsi_gym/NullSpaceTrack-v0}
  - {scenario: moving_human, scenario_split: train}
  - {scenario: paper_task1_coworker}
eval:
  scenarios:
    - {scenario: clutter, scenario_split: heldout}
    - {scenario: moving_human, scenario_split: heldout}
  eval_freq: 50000
  n_eval_episodes: 4
  max_episode_steps: 900
hyperparams:
  n_steps: 512
  batch_size: 256
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -1.0
env_kwargs: {}
