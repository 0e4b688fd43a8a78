# One explanation of the CartPole result (benchmarks/specs/robust_dqn_cartpole.yml: RobustDQN's worst case over the
# pole box overlaps DQN's): the evaluation range. The study's grid reaches x 3 in pole length and mass, past the
# x U[0.5, 2] the randomised contenders train on, where every policy may fail alike. Here the same runs (the same
# contenders, recipes, budget and seeds) are evaluated inside the training box only, x 0.5 .. 2 in length and mass,
# 10 episodes per point from new evaluation seeds, with a worst-case search over the same box. Copying the study's
# cells/ folder into this one's first reuses its trained models (the cells' folders are named by what their training
# depends on); without it the runs are trained again.
#   mkdir -p benchmarks/results/robust_dqn_cartpole_range && cp -r benchmarks/results/robust_dqn_cartpole/cells benchmarks/results/robust_dqn_cartpole_range/
#   sb3-robust benchmark benchmarks/specs/robust_dqn_cartpole_range.yml --n-workers 2 --out benchmarks/results/robust_dqn_cartpole_range
name: robust_dqn_cartpole_range
description: RobustDQN's CartPole study evaluated inside the training box only
envs: [CartPole-v1]
seeds: [0, 1, 2, 3, 4]
budget: 100000
training: {eval_freq: 20000, eval_episodes: 5}
contenders:
  - {name: dqn, algo: dqn, recipe: ince_cartpole_dqn}
  - name: dqn_dr
    algo: dqn
    recipe: ince_cartpole_dqn
    wrappers: &pole [{sb3_robust.wrappers.ParameterRandomizationWrapper: {scale_ranges: {masspole: [0.5, 2.0], length: [0.5, 2.0]}}}]
  - {name: robust_dqn, algo: robust_dqn, recipe: ince_cartpole_robust_dqn, wrappers: *pole}
  - {name: adversary_only, algo: robust_dqn, recipe: ince_cartpole_adversary_only}
  - {name: barron_only, algo: robust_dqn, recipe: ince_cartpole_barron_only}
  - {name: worst_fraction_only, algo: robust_dqn, recipe: ince_cartpole_worst_fraction_only, wrappers: *pole}
evaluations:
  pole:
    episodes: 10
    seed: 2000
    params: {length: [0.5, 1.0, 1.5, 2.0], masspole: [0.5, 1.0, 1.5, 2.0]}
    search: {trials: 10, episodes: 5}
