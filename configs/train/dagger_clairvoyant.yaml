# DAgger (Ross et al. 2011) from the privileged `clairvoyant` teacher (the planner's search against the true future)
# into an MLP that sees the k nearest body parts (observe_parts): the student sees only the present, as a person does;
# no field, planner or search at inference. Measured here, its learner did not learn to avoid (README, Training:
# 11 of 18 held-out episodes collide after round 5, 13 untrained); kept to reproduce that and to build on.
#   avnsi-gym train --config configs/train/dagger_clairvoyant.yaml --out train_out/dagger_clairvoyant
algo: dagger
policy: MlpPolicy
normalize: true           # observation statistics from round 0's expert episodes, fixed after (vecnormalize.pkl)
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
  expert: clairvoyant     # the live expert labelling every visited state (it plans again when the learner drifts off)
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
