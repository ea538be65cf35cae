# rl-zoo3 hyperparameters for SAC, keyed by env ID (rl-zoo3's own format):
#   python -m rl_zoo3.train --algo sac --env avnsi_gym/NullSpaceReach-v0 --gym-packages avnsi_gym \
#       --conf-file hyperparams/sac.yml
# The same agent as configs/train/sac.yaml (a residual on the potential field), on one scenario.
avnsi_gym/NullSpaceReach-v0: &reach
  env_wrapper:
    - gymnasium.wrappers.FlattenObservation
    - avnsi_gym.operators.policy.ResidualWrapper:
        base: repulsive
        scale: 0.3
  env_kwargs:
    scenario: moving_human
    scenario_split: train
    max_episode_steps: 900
  normalize: "{'norm_obs': True, 'norm_reward': False, 'clip_obs': 10.0}"
  n_envs: 2
  n_timesteps: !!float 6e4
  policy: MlpPolicy
  learning_rate: !!float 3e-4
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 4
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64])"

avnsi_gym/NullSpaceTrack-v0:
  <<: *reach
  env_kwargs:
    scenario: paper_task2_toolbox
    max_episode_steps: 900
