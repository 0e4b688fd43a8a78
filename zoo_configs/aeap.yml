# AEAP (Adaptive Ensemble of Actors with Pruning, on TD3) — rl-zoo format, one block per environment id.
# SB3-TD3-like settings (rl_zoo3's td3.yml) plus the ensemble's: the paper's conservative preset (N = 3, c = 1.0) for
# dense rewards and its aggressive preset (N = 7, c = 1.5) for the sparse-reward Fetch tasks, xi = 0.85, pruning every
# kappa = 10000 steps (AEAP's defaults).
# Plain YAML mappings only: nothing here is evaluated as Python (replay_buffer_class is a plain name that
# sb3-robust resolves itself). Every block has learning_starts < n_timesteps (tests/test_zoo.py checks it).

Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 10000
  noise_type: normal
  noise_std: 0.1
  gradient_steps: 1
  train_freq: 1
  learning_rate: !!float 1e-3
  policy_kwargs:
    net_arch: [400, 300]

InvertedPendulum-v5:
  n_timesteps: !!float 3e4
  policy: MlpPolicy
  learning_starts: 1000
  noise_type: normal
  noise_std: 0.1
  batch_size: 256
  learning_rate: !!float 1e-3
  policy_kwargs:
    net_arch: [64, 64]

HalfCheetah-v5: &mujoco-defaults
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  learning_starts: 10000
  noise_type: normal
  noise_std: 0.1
  train_freq: 1
  gradient_steps: 1
  learning_rate: !!float 1e-3
  batch_size: 256
  preset: conservative
  performance_threshold: 0.85
  prune_interval: 10000
  target_actor: random
  policy_kwargs:
    net_arch: [400, 300]

Hopper-v5:
  <<: *mujoco-defaults

Walker2d-v5:
  <<: *mujoco-defaults

Ant-v5:
  <<: *mujoco-defaults

Humanoid-v5:
  <<: *mujoco-defaults
  n_timesteps: !!float 2e6


# The double-integrator robot MDP (sb3_robust), with its exact LQR optimum as an oracle: the recipe of
# benchmarks/specs/double_integrator.yml (docs/guide/double_integrator.md): training episodes truncated once ||x|| > 3
# (the optimal paths never leave ||x|| <= sqrt(2)), a linear actor and twin [64, 64] critics, the learning rate
# decayed linearly from 1e-3 to 0, torque limit 6 (above the optimal policy's largest torque, 5.68).
DoubleIntegrator-v0:
  n_timesteps: !!float 3e4
  policy: MlpPolicy
  env_kwargs:
    action_limit: 6.0
    truncate_state_norm: 3.0
  preset: conservative
  target_actor: max
  target_policy_noise: 0.05
  gamma: 0.99
  learning_starts: 100
  noise_type: normal
  noise_std: 0.1
  batch_size: 256
  learning_rate: lin_1e-3
  policy_kwargs:
    net_arch:
      pi: []
      qf: [64, 64]
    n_critics: 2

# Fetch sparse-reward tasks (gymnasium-robotics, -v4: `pip install "sb3_robust[robotics]"`) with HER.
# rl-zoo's Fetch blocks are keyed Fetch*-v1 (mujoco-py); these are ours. is_success goes to the monitor files, and
# SB3 logs rollout/success_rate.
FetchReach-v4:
  n_timesteps: !!float 2e4
  policy: MultiInputPolicy
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.95
  learning_rate: !!float 1e-3
  learning_starts: 1000
  noise_type: normal
  noise_std: 0.1
  normalize: true
  preset: aggressive
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs:
    goal_selection_strategy: future
    n_sampled_goal: 4
  monitor_kwargs:
    info_keywords: [is_success]
  policy_kwargs:
    net_arch: [64, 64]

FetchPush-v4: &her-defaults
  n_timesteps: !!float 1e6
  policy: MultiInputPolicy
  buffer_size: 1000000
  batch_size: 2048
  gamma: 0.95
  learning_rate: !!float 1e-3
  tau: 0.05
  learning_starts: 1000
  noise_type: normal
  noise_std: 0.1
  preset: aggressive
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs:
    goal_selection_strategy: future
    n_sampled_goal: 4
  monitor_kwargs:
    info_keywords: [is_success]
  policy_kwargs:
    net_arch: [512, 512, 512]

FetchSlide-v4:
  <<: *her-defaults
  n_timesteps: !!float 3e6

FetchPickAndPlace-v4:
  <<: *her-defaults
