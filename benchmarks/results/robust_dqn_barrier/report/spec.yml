# RobustDQN against DQN and DQN with domain randomisation in the Random Barrier world (wall probability 0.03; the
# randomised contenders x U[0.5, 4] per episode), evaluated as the wall turns up more often (x 1 .. 10: 0.03 .. 0.3).
#   sb3-robust benchmark benchmarks/specs/robust_dqn_barrier.yml --n-workers 2 --out benchmarks/results/robust_dqn_barrier
name: robust_dqn_barrier
description: RobustDQN, DQN and DQN + domain randomisation in the Random Barrier world
envs: [sb3_robust/RandomBarrier-v0]
seeds: [0, 1, 2, 3, 4]
budget: 50000
contenders:
  - {name: dqn, algo: dqn, recipe: ince_barrier_dqn}
  - name: dqn_dr
    algo: dqn
    recipe: ince_barrier_dqn
    wrappers: &walls [{sb3_robust.wrappers.ParameterRandomizationWrapper: {scale_ranges: {wall_prob: [0.5, 4.0]}}}]
  - {name: robust_dqn, algo: robust_dqn, recipe: ince_barrier_robust_dqn, wrappers: *walls}
evaluation:
  episodes: 50
  seed: 1000
  params: {wall_prob: [1.0, 2.0, 3.5, 5.0, 7.5, 10.0]}
