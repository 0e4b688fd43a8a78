# One explanation of the CartPole result (benchmarks/specs/robust_dqn_cartpole.yml: RobustDQN's worst case over the
# pole box overlaps DQN's, and every variant's runs swing between 100 and 500 from one evaluation to the next, so a
# run's final model is a draw): the recipe's learning rate. DQN, DQN + domain randomisation and RobustDQN as in the
# study, with a learning rate ten times smaller (2.3e-4; sb3_robust.recipes: INCE_CARTPOLE_SLOW,
# ince_cartpole_slow_*), 100 000 steps, 5 seeds, the study's pole evaluation.
#   sb3-robust benchmark benchmarks/specs/robust_dqn_cartpole_slow.yml --n-workers 2 --out benchmarks/results/robust_dqn_cartpole_slow
name: robust_dqn_cartpole_slow
description: RobustDQN's CartPole study with a learning rate ten times smaller
envs: [CartPole-v1]
seeds: [0, 1, 2, 3, 4]
budget: 100000
training: {eval_freq: 20000, eval_episodes: 5}
contenders:
  - {name: dqn, algo: dqn, recipe: ince_cartpole_slow_dqn}
  - name: dqn_dr
    algo: dqn
    recipe: ince_cartpole_slow_dqn
    wrappers: &pole [{sb3_robust.wrappers.ParameterRandomizationWrapper: {scale_ranges: {masspole: [0.5, 2.0], length: [0.5, 2.0]}}}]
  - {name: robust_dqn, algo: robust_dqn, recipe: ince_cartpole_slow_robust_dqn, wrappers: *pole}
evaluations:
  pole:
    episodes: 5
    seed: 1000
    params: {length: [0.5, 1.0, 1.5, 2.0, 3.0], masspole: [0.5, 1.0, 2.0, 3.0]}
    search: {trials: 10, episodes: 3}
