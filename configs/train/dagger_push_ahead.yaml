# configs/train/dagger_push.yaml with look-ahead push directions: per observed part, the push away from it as it
# will be 1, 2 and 3 s ahead at its present velocity (what the repulsive field's look-ahead sums), and that distance.
# Not the default agent (see agents/dagger_push/README.md, "What was tried"): better on moving_human, worse on
# clutter_circle, 1.2 ms per decision.
# avnsi-gym train --config configs/train/dagger_push_ahead.yaml --out train_out/dagger_push_ahead
algo: dagger
policy: PushWeightPolicy
normalize: true           # statistics from round 0's expert episodes, fixed after; the push directions stay raw
norm_reward: false
clip_obs: 10.0
seed: 0
env_id: avnsi_gym/NullSpaceReach-v0
max_episode_steps: null   # the scenarios' own (40 s for the co-worker)
scenarios:                # cycled over each round's episodes: the co-worker suite's train split and moving_human
  - {scenario: coworker_reach, scenario_split: train}
  - {scenario: coworker_pick_place, scenario_split: train}
  - {scenario: moving_human, scenario_split: train}
eval:                     # after every round: the learner alone on held-out episodes (the same ones each round)
  scenarios:
    - {scenario: coworker_reach, scenario_split: heldout}
    - {scenario: coworker_pick_place, scenario_split: heldout}
    - {scenario: moving_human, scenario_split: heldout}
imitation:
  expert: repulsive       # the live expert labelling every visited state
  rounds: 5
  episodes_per_round: 12
  beta_decay: 0.6         # round i executes the expert's action with probability 0.6 ** i, the learner's otherwise
  epochs: 15              # passes over the aggregate dataset per round
  batch_size: 512
  learning_rate: 1.0e-3
  eval_episodes: 6
  workers: 2
policy_kwargs:
  net_arch: [256, 256]
  activation_fn: tanh
  log_std_init: -1.0      # not fitted by imitation: the exploration PPO starts from when it continues (init_from)
env_kwargs:
  observe_parts: 8          # the 8 nearest body parts / moving objects within 1.5 m: what a policy anticipates with
push_ahead_s: [1.0, 2.0, 3.0]   # look-ahead times [s] of the part push directions
