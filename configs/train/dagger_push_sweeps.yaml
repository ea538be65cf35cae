# configs/train/dagger_push.yaml with vertical sweeps in the training mix: the sweep_vertical scenario's two splits
# (a forearm sweeping down through the workspace, and up) beside the recipe's three, and 20 episodes per round
# instead of 12 (4 per scenario). moving_human's held-out sweeps (right to left) stay unseen: its train split sweeps
# left to right, and sweep_vertical is vertical. Not the default agent (agents/dagger_push/README.md, "What was
# tried"): on moving_human 16-25/50 over three seeds (the default recipe 24-34/50 over four), worse on the split,
# and for two of the seeds with more intent than the effort target allows.
# avnsi-gym train --config configs/train/dagger_push_sweeps.yaml --out train_out/dagger_push_sweeps
algo: dagger
policy: PushWeightPolicy
normalize: true           # statistics from round 0's expert episodes, fixed after; the push directions stay raw
norm_reward: false
clip_obs: 10.0
seed: 0
env_id: avnsi_gym/NullSpaceReach-v0
max_episode_steps: null   # the scenarios' own (40 s for the co-worker)
scenarios:                # cycled over each round's episodes: the co-worker suite's train split, moving_human, sweeps
  - {scenario: coworker_reach, scenario_split: train}
  - {scenario: coworker_pick_place, scenario_split: train}
  - {scenario: moving_human, scenario_split: train}
  - {scenario: sweep_vertical, scenario_split: train}     # down
  - {scenario: sweep_vertical, scenario_split: heldout}   # up: a training scenario, not a benchmark one
eval:                     # after every round: the learner alone on held-out episodes (the same ones each round)
  scenarios:
    - {scenario: coworker_reach, scenario_split: heldout}
    - {scenario: coworker_pick_place, scenario_split: heldout}
    - {scenario: moving_human, scenario_split: heldout}
imitation:
  expert: repulsive       # the live expert labelling every visited state
  rounds: 5
  episodes_per_round: 20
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
