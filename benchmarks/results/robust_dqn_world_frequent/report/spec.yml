# One explanation of the Random Barrier world's result (benchmarks/specs/robust_dqn_world.yml: every policy drives
# the straight route blindly, its success the chance that no wall appears on the way): at the world's 0.03 per step
# the wall turns up in about one training episode in seven, too seldom to learn to react to it. Here every contender
# trains with the wall five times as frequent (0.15 per step: a wall in most episodes), DQN at that probability, DQN
# + domain randomisation and RobustDQN with it x U[0.5, 4] around it (x 2.5 .. 20: 0.075 .. 0.6), the rest as the
# study (its recipes, 150 000 steps, 5 seeds, the same evaluation).
#   sb3-robust benchmark benchmarks/specs/robust_dqn_world_frequent.yml --n-workers 2 --out benchmarks/results/robust_dqn_world_frequent
name: robust_dqn_world_frequent
description: The Random Barrier world's RobustDQN study, trained with the wall five times as frequent
envs:
  - {id: sb3_robust/RandomBarrier-v0, env_kwargs: {wall_mode: step}}
seeds: [0, 1, 2, 3, 4]
budget: 150000
contenders:
  - name: dqn
    algo: dqn
    recipe: ince_world_dqn
    wrappers: [{sb3_robust.wrappers.ParameterRandomizationWrapper: {scales: {wall_prob: 5.0}}}]
  - name: dqn_dr
    algo: dqn
    recipe: ince_world_dqn
    wrappers: &walls [{sb3_robust.wrappers.ParameterRandomizationWrapper: {scale_ranges: {wall_prob: [2.5, 20.0]}}}]
  - {name: robust_dqn, algo: robust_dqn, recipe: ince_world_robust_dqn, wrappers: *walls}
evaluation:
  episodes: 100
  batch_size: 25
  success_threshold: 0
  params: {wall_prob: [1.0, 2.0, 3.5, 5.0, 7.5, 10.0]}
