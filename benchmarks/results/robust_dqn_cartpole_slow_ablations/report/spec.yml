# RobustDQN's three ablations at the smaller learning rate of benchmarks/specs/robust_dqn_cartpole_slow.yml (2.3e-4,
# where DQN settles and RobustDQN's worst case over the pole box lies above DQN's): the adversary alone (squared
# loss, no worst fraction), Barron's loss alone and EPOpt's worst fraction alone (with the randomised pole, as
# RobustDQN), each as in benchmarks/specs/robust_dqn_cartpole.yml (sb3_robust.recipes: ince_cartpole_slow_*),
# 100 000 steps, 5 seeds, the same pole evaluation (grid and worst-case search), so the tables read together.
#   sb3-robust benchmark benchmarks/specs/robust_dqn_cartpole_slow_ablations.yml --n-workers 2 --out benchmarks/results/robust_dqn_cartpole_slow_ablations
name: robust_dqn_cartpole_slow_ablations
description: RobustDQN's ablations on CartPole-v1 with a learning rate ten times smaller
envs: [CartPole-v1]
seeds: [0, 1, 2, 3, 4]
budget: 100000
training: {eval_freq: 20000, eval_episodes: 5}
contenders:
  - {name: adversary_only, algo: robust_dqn, recipe: ince_cartpole_slow_adversary_only}
  - {name: barron_only, algo: robust_dqn, recipe: ince_cartpole_slow_barron_only}
  - name: worst_fraction_only
    algo: robust_dqn
    recipe: ince_cartpole_slow_worst_fraction_only
    wrappers: [{sb3_robust.wrappers.ParameterRandomizationWrapper: {scale_ranges: {masspole: [0.5, 2.0], length: [0.5, 2.0]}}}]
evaluations:
  pole:
    episodes: 5
    seed: 1000
    params: {length: [0.5, 1.0, 1.5, 2.0, 3.0], masspole: [0.5, 1.0, 2.0, 3.0]}
    search: {trials: 10, episodes: 3}
