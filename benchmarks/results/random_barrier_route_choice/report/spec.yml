# The Random Barrier world reduced to its route decision (one step per episode: the straight route returns 470, or
# -65 with probability 0.03, against the detour's 415), which separates what the constraint prefers from how hard
# the detour is to find by exploring the world; the methods of random_barrier_world.yml, 30 000 steps each.
#   sb3-robust benchmark benchmarks/specs/random_barrier_route_choice.yml --n-workers 2 --out benchmarks/results/random_barrier_route_choice
name: random_barrier_route_choice
description: CVaRReinforce with a CVaR or VaR constraint against REINFORCE on the Random Barrier's route decision
envs: [sb3_robust/RouteChoice-v0]
seeds: [0, 1, 2]
budget: 30000
contenders:
  - {name: reinforce, algo: cvar_reinforce, recipe: barrier_reinforce}
  - {name: cvar, algo: cvar_reinforce, recipe: barrier_cvar}
  - {name: var, algo: cvar_reinforce, recipe: barrier_var}
evaluations:
  sampled: {episodes: 10000, deterministic: false}
  greedy: {episodes: 10000, deterministic: true}
