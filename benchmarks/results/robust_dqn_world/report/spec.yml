# RobustDQN (Ince et al.: "with ten intruders, 80 % success without collision against 60 % for plain RL") in the
# Random Barrier world, its red wall the intruder: in "step" mode it appears on the way at any step with probability
# wall_prob and is seen from then on, so a policy can react. RobustDQN (observation adversary, Barron's loss, EPOpt's
# worst fraction) against DQN and DQN + domain randomisation (wall_prob x U[0.5, 4] per episode, as RobustDQN
# trains), every one with the world's recipe that reaches the goal (sb3_robust.recipes: INCE_WORLD, ince_world_*:
# rewards scaled by 0.01 for training only). Each final policy is evaluated greedily as the wall turns up more often
# (wall_prob x 1 .. 10: 0.03 .. 0.3 per step), 100 episodes per point; success = reaching the goal (a return > 0).
#   sb3-robust benchmark benchmarks/specs/robust_dqn_world.yml --n-workers 2 --out benchmarks/results/robust_dqn_world
name: robust_dqn_world
description: RobustDQN, DQN and DQN + randomisation in the Random Barrier world, success against the wall's frequency
envs:
  - {id: sb3_robust/RandomBarrier-v0, env_kwargs: {wall_mode: step}}
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
budget: 150000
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
