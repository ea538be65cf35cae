# RL after imitation for the push-weight agent: PPO continues agents/dagger_push (init_from: its weights and its
# observation statistics, kept fixed) on the env's own reward (task error, effort, clearance violations, 10 per step
# in contact), on the same observation (the 8 nearest parts and the push directions).
# avnsi-gym train --config configs/train/ppo_from_dagger_push.yaml --out train_out/ppo_from_dagger_push
algo: PPO
policy: PushWeightPolicy
init_from: agents/dagger_push   # weights and observation statistics (a path from the working folder)
n_envs: 4
vec_env: dummy
normalize: true           # init_from's statistics, fixed
norm_reward: false        # fixed statistics cannot scale rewards
clip_obs: 10.0
total_timesteps: 200000
seed: 0
env_id: avnsi_gym/NullSpaceReach-v0
max_episode_steps: null
checkpoint_freq: 50000
torch_threads: 1
scenarios:
  - {scenario: coworker_reach, scenario_split: train}
  - {scenario: coworker_pick_place, scenario_split: train}
  - {scenario: moving_human, scenario_split: train}
  - {scenario: coworker_reach, scenario_split: train}
eval:
  scenarios:
    - {scenario: coworker_reach, scenario_split: heldout}
    - {scenario: coworker_pick_place, scenario_split: heldout}
    - {scenario: moving_human, scenario_split: heldout}
  eval_freq: 50000
  n_eval_episodes: 3
hyperparams:
  n_steps: 1024
  batch_size: 512
  n_epochs: 5
  learning_rate: 5.0e-5     # small: the imitation policy is the starting point, not noise
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
policy_kwargs:              # agents/dagger_push's network (init_from copies its weights)
  net_arch: [256, 256]
  activation_fn: tanh
  log_std_init: -1.0
env_kwargs:
  observe_parts: 8
