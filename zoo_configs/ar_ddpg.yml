# ActionRobustDDPG (Tessler et al. 2019) — rl-zoo format, one block per environment id.
# SB3-DDPG-like settings (rl_zoo3's ddpg.yml) plus the action-robust ones: PR-MDP, alpha=0.1, N=10 (the paper's).
# Plain YAML mappings only: nothing here is evaluated as Python.
# Every block trains at its own n_timesteps: learning_starts < n_timesteps (tests/test_zoo.py checks it). A shorter
# run (-n, or a tuning trial) whose budget does not pass learning_starts gets the warm-up scaled to 10% of its budget,
# with a warning (sb3_robust/zoo/experiment.py); set learning_starts in -params to choose it yourself.

Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  mixture: probabilistic
  alpha: 0.1
  n_actor_steps: 10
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
  mixture: probabilistic
  alpha: 0.1
  n_actor_steps: 10
  learning_starts: 1000
  noise_type: normal
  noise_std: 0.1
  batch_size: 256
  learning_rate: !!float 1e-3
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: relu

HalfCheetah-v5: &mujoco-defaults
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  mixture: probabilistic
  alpha: 0.1
  n_actor_steps: 10
  learning_starts: 10000
  noise_type: normal
  noise_std: 0.1
  train_freq: 1
  gradient_steps: 1
  learning_rate: !!float 1e-3
  batch_size: 256
  policy_kwargs:
    net_arch: [400, 300]

Hopper-v5:
  <<: *mujoco-defaults

Walker2d-v5:
  <<: *mujoco-defaults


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
  mixture: probabilistic
  alpha: 0.1
  n_actor_steps: 10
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
