# ActionRobustDDPG (Tessler et al. 2019): PR-MDP (α = 0.1, N = 10) and NR-MDP (α = 0.1, N = 1) against DDPG (α = 0
# of the same class: DDPG's update exactly, on the same networks) on Hopper-v5 and Walker2d-v5, with the original
# ActionRobustRL code's whole recipe (sb3_robust.recipes: TESSLER_ORIGINAL, tessler_original_*: OU noise σ 0.2,
# normalised observations, cycles of 100 steps and 50 gradient steps of batch 64, LayerNorm critic with weight decay
# 1e-2, tanh networks of 64 x 64), 300 000 steps per run (the paper trains 2 000 000), the 5 seeds of each contender
# packed in one process (sb3_robust.MultiSeed). Each final policy is evaluated without the adversary with every body
# mass scaled over the paper's range 0.5-2.0 (7 of its 21 factors, 50 episodes each; the paper plays 100).
#   sb3-robust benchmark benchmarks/specs/ar_ddpg_hopper.yml --n-workers 2 --out benchmarks/results/ar_ddpg_hopper
name: ar_ddpg_hopper
description: ActionRobustDDPG (PR, NR) against DDPG on Hopper-v5 and Walker2d-v5, the original code's recipe, 300k steps
envs: [Hopper-v5, Walker2d-v5]
seeds: [0, 1, 2, 3, 4]
budget: 300000
pack_seeds: true
checkpoint_freq: 50000
contenders:
  - {name: ar_ddpg, algo: ar_ddpg, recipe: tessler_original_pr}
  - {name: ar_ddpg_nr, algo: ar_ddpg, recipe: tessler_original_nr}
  - {name: ddpg, algo: ar_ddpg, recipe: tessler_original_ddpg}
evaluation:
  episodes: 50
  batch_size: 25
  params: {body_mass: [0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0]}
