# Risk-constrained against risk-neutral policy gradient in the Random Barrier world: the shape of Table 1 of the
# report behind it (risk-sensitive mean 79.98 / std 1.00 against risk-neutral 131.15 / 59.55). Every method has the
# settings of the zoo config's sb3_robust/RandomBarrier-v0 block of CVaRReinforce, changing only the constraint
# (sb3_robust.recipes: barrier_*). Each policy plays 10 000 episodes sampling its actions as it was trained, and
# 10 000 greedily.
#   sb3-robust benchmark benchmarks/specs/random_barrier_world.yml --n-workers 2 --out benchmarks/results/random_barrier_world
name: random_barrier_world
description: CVaRReinforce with a CVaR or VaR constraint against REINFORCE in the Random Barrier world
envs: [sb3_robust/RandomBarrier-v0]
seeds: [0, 1, 2]
budget: 200000
contenders:
  - {name: reinforce, algo: cvar_reinforce, recipe: barrier_reinforce}
  - {name: cvar, algo: cvar_reinforce, recipe: barrier_cvar}
  - {name: var, algo: cvar_reinforce, recipe: barrier_var}
evaluations:
  sampled: {episodes: 10000, deterministic: false}
  greedy: {episodes: 10000, deterministic: true}
