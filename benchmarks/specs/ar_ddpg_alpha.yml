# The shape of Tessler et al.'s Figure 1 (Hopper): performance as a function of α for PR-MDP (N = 10) and NR-MDP
# (N = 1), at the nominal mass and at shifted masses, without the adversary. The original code's whole recipe
# (sb3_robust.recipes: tessler_original_*; α = 0 is DDPG), 200 000 steps per run, 5 seeds packed per contender.
#   sb3-robust benchmark benchmarks/specs/ar_ddpg_alpha.yml --n-workers 2 --out benchmarks/results/ar_ddpg_alpha
name: ar_ddpg_alpha
description: ActionRobustDDPG's α on Hopper-v5 (PR and NR, α in 0, 0.05, 0.1, 0.2, 0.3), the original code's recipe
envs: [Hopper-v5]
seeds: [0, 1, 2, 3, 4]
budget: 200000
pack_seeds: true
checkpoint_freq: 50000
contenders:
  - {name: alpha_0, algo: ar_ddpg, recipe: tessler_original_ddpg}
  - {name: pr_0.05, algo: ar_ddpg, recipe: tessler_original_pr, hyperparams: {alpha: 0.05}}
  - {name: pr_0.1, algo: ar_ddpg, recipe: tessler_original_pr}
  - {name: pr_0.2, algo: ar_ddpg, recipe: tessler_original_pr, hyperparams: {alpha: 0.2}}
  - {name: pr_0.3, algo: ar_ddpg, recipe: tessler_original_pr, hyperparams: {alpha: 0.3}}
  - {name: nr_0.05, algo: ar_ddpg, recipe: tessler_original_nr, hyperparams: {alpha: 0.05}}
  - {name: nr_0.1, algo: ar_ddpg, recipe: tessler_original_nr}
  - {name: nr_0.2, algo: ar_ddpg, recipe: tessler_original_nr, hyperparams: {alpha: 0.2}}
  - {name: nr_0.3, algo: ar_ddpg, recipe: tessler_original_nr, hyperparams: {alpha: 0.3}}
evaluation:
  episodes: 30
  batch_size: 30
  params: {body_mass: [0.5, 1.0, 1.5]}
