# AEAP's pruning ablation (seed 001, on Ant-v5: none, +P, +R, +PR): the same AEAP (its conservative preset, N = 3,
# c = 1.0, pruning every κ = 10 000 steps; sb3_robust.recipes: ensemble_aeap_conservative) with the performance test
# alone (+P), the redundancy test alone (+R), both (+PR, the paper's AEAP) or neither (all N actors to the end), on
# Ant-v5, 100 000 steps (the paper trains 1 000 000), 5 seeds, learning curves every 20 000 steps on 5 episodes, each
# final policy evaluated on 10 episodes. The cells' train_seconds give each mode's compute beside its return.
#   sb3-robust benchmark benchmarks/specs/aeap_pruning.yml --n-workers 2 --out benchmarks/results/aeap_pruning
name: aeap_pruning
description: AEAP's pruning ablation (none, +P, +R, +PR) on Ant-v5, 100k steps
envs: [Ant-v5]
seeds: [0, 1, 2, 3, 4]
budget: 100000
checkpoint_freq: 50000
training: {eval_freq: 20000, eval_episodes: 5}
contenders:
  - {name: aeap_none, algo: aeap, recipe: ensemble_aeap_conservative, hyperparams: {pruning: none}}
  - {name: aeap_p, algo: aeap, recipe: ensemble_aeap_conservative, hyperparams: {pruning: performance}}
  - {name: aeap_r, algo: aeap, recipe: ensemble_aeap_conservative, hyperparams: {pruning: redundancy}}
  - {name: aeap_pr, algo: aeap, recipe: ensemble_aeap_conservative, hyperparams: {pruning: both}}
evaluation: {episodes: 10}
