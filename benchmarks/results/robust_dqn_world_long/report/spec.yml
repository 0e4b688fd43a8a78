# The other explanation of the Random Barrier world's result (benchmarks/specs/robust_dqn_world.yml): the budget.
# The study's contenders, recipes and evaluation with twice the steps (300 000 per run; RobustDQN's worst fraction
# still admits every episode in its first 50 000), 5 seeds.
#   sb3-robust benchmark benchmarks/specs/robust_dqn_world_long.yml --n-workers 2 --out benchmarks/results/robust_dqn_world_long
name: robust_dqn_world_long
description: The Random Barrier world's RobustDQN study at 300 000 steps per run
envs:
  - {id: sb3_robust/RandomBarrier-v0, env_kwargs: {wall_mode: step}}
seeds: [0, 1, 2, 3, 4]
budget: 300000
contenders:
  - {name: dqn, algo: dqn, recipe: ince_world_dqn}
  - name: dqn_dr
    algo: dqn
    recipe: ince_world_dqn
    wrappers: &walls [{sb3_robust.wrappers.ParameterRandomizationWrapper: {scale_ranges: {wall_prob: [0.5, 4.0]}}}]
  - {name: robust_dqn, algo: robust_dqn, recipe: ince_world_robust_dqn, wrappers: *walls}
evaluation:
  episodes: 100
  batch_size: 25
  success_threshold: 0
  params: {wall_prob: [1.0, 2.0, 3.5, 5.0, 7.5, 10.0]}
