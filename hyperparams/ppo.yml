# rl-zoo3 hyperparameters for PPO, keyed by env ID (rl-zoo3's own format):
#   python -m rl_zoo3.train --algo ppo --env avnsi_gym/NullSpaceReach-v0 --gym-packages avnsi_gym \
#       --conf-file hyperparams/ppo.yml
#   python -m rl_zoo3.enjoy --algo ppo --env avnsi_gym/NullSpaceReach-v0 --gym-packages avnsi_gym -f logs
# The same agent as configs/train/ppo.yaml (a residual on the planner, flattened Dict observation), on one
# scenario: rl-zoo3 gives every env the same env_kwargs, so the mix of scenarios and the held-out evaluation
# that `avnsi-gym train` runs cannot be expressed here.
avnsi_gym/NullSpaceReach-v0: &reach
  env_wrapper:
    - gymnasium.wrappers.FlattenObservation
    - avnsi_gym.operators.policy.ResidualWrapper:
        base: planner
        scale: 0.3
  env_kwargs:
    scenario: moving_human
    scenario_split: train
    max_episode_steps: 900
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  n_envs: 6
  n_timesteps: !!float 1.5e5
  policy: MlpPolicy
  n_steps: 512
  batch_size: 256
  n_epochs: 5
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"

avnsi_gym/NullSpaceTrack-v0:
  <<: *reach
  env_wrapper:
    - gymnasium.wrappers.FlattenObservation
    - avnsi_gym.operators.policy.ResidualWrapper:
        base: repulsive
        scale: 0.3
  env_kwargs:
    scenario: paper_task2_toolbox
    max_episode_steps: 900
