# RobustDQN (dueling double DQN with Barron's robust loss, a learned observation adversary and EPOpt's worst
# fraction; Ince, Shin & Tsourdos 2023) — rl-zoo format, one block per environment id, plus one anchor.
# Keys that the zoo does not know (loss_alpha, adversary_budget, worst_fraction, ...) go to the RobustDQN
# constructor; anything left out takes its default (adversary_budget 0 and worst_fraction 1 switch those parts off).
# Plain YAML mappings only: nothing here is evaluated as Python.
# Every block trains at its own n_timesteps: learning_starts < n_timesteps (tests/test_zoo.py checks it). A shorter
# run (-n, or a tuning trial) whose budget does not pass learning_starts gets the warm-up scaled to 10% of its budget,
# with a warning (sb3_robust/zoo/experiment.py); set learning_starts in -params to choose it yourself.

# The paper's DDQN hyperparameters (Ince, Shin & Tsourdos 2023, Table 4; its AirSim env is not available here).
# "paper-table-4" is not an env id: no run uses this block by itself. It is a YAML anchor for a block of your own;
# anchors only work within one file, so copy this file, add your env's block below and pass the copy with -conf:
#   MyEnv-v0:
#     <<: *paper-table-4
#     adversary_budget: 0.05
# target_update_interval: 1 with tau: 0.01 is a soft (Polyak) target update at every step.
paper-table-4: &paper-table-4
  n_timesteps: !!float 5e5
  policy: MlpPolicy
  batch_size: 32
  buffer_size: 100000
  tau: 0.01
  target_update_interval: 1
  learning_rate: !!float 2.5e-4
  gamma: 0.98

# rl_zoo3's tuned DQN settings for CartPole (rl_zoo3/hyperparams/dqn.yml) plus RobustDQN's: pseudo-Huber loss
# (alpha 1, c 1), an observation adversary with ||w||_inf <= 0.05 (H-infinity attenuation 1), 4 protagonist steps
# per adversary step.
CartPole-v1: &cartpole
  n_timesteps: !!float 5e4
  policy: MlpPolicy
  learning_rate: !!float 2.3e-3
  batch_size: 64
  buffer_size: 100000
  learning_starts: 1000
  gamma: 0.99
  target_update_interval: 10
  train_freq: 256
  gradient_steps: 128
  exploration_fraction: 0.16
  exploration_final_eps: 0.04
  policy_kwargs:
    net_arch: [256, 256]
  loss_alpha: 1.0
  loss_scale: 1.0
  adversary_budget: 0.05
  attenuation: 1.0
  protagonist_steps: 4
  adversary_steps: 1

# EPOpt on CartPole with the pole's mass and length scaled by U[0.5, 2] per episode (sb3_robust/wrappers/randomized.py):
# the CartPole block, and only the worst 20% of every 10 finished episodes enter the replay buffer after EPOpt's warm
# start (every episode in the first half of the budget).
sb3_robust/RandomizedCartPole-v1:
  <<: *cartpole
  worst_fraction: 0.2
  worst_fraction_episodes: 10
  worst_fraction_start: 25000

# The Random Barrier world (sb3_robust, discrete actions): pseudo-Huber loss and a small adversary, since the
# observations are in [0, 1] / [-1, 1].
sb3_robust/RandomBarrier-v0: &random-barrier
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  learning_rate: !!float 1e-3
  batch_size: 64
  buffer_size: 100000
  learning_starts: 1000
  gamma: 0.99
  target_update_interval: 10
  train_freq: 4
  gradient_steps: 1
  exploration_fraction: 0.2
  exploration_final_eps: 0.05
  policy_kwargs:
    net_arch: [64, 64]
  loss_alpha: 1.0
  adversary_budget: 0.02

# EPOpt in the Random Barrier world with the red wall's probability scaled by U[0.5, 4] per episode (0.015 .. 0.12):
# the Random Barrier block, and only the worst 20% of every 10 finished episodes enter the replay buffer after the
# warm start (every episode in the first half of the budget).
sb3_robust/RandomizedRandomBarrier-v0:
  <<: *random-barrier
  worst_fraction: 0.2
  worst_fraction_episodes: 10
  worst_fraction_start: 50000
