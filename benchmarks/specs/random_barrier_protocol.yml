# The Random Barrier report's own experiment (its Table 1: risk-sensitive return std 1.00 against risk-neutral
# 59.55, the risk-neutral policy hitting the wall more often), in the world itself: VaR- and CVaR-constrained
# policy gradient against REINFORCE, each from the same goal-biased linear softmax policy, 1 000 episodes per update
# and 10 updates, the report's step sizes, λ_0 = 100 and Θ = [-100, 100] (sb3_robust.recipes: CHOW_PROTOCOL,
# chow_*). The step budget is a cap: StopTrainingOnUpdates ends each run after its 10th update. Each final policy
# plays 10 000 episodes sampling its actions, as the report ran them; an episode that reaches the goal returns more
# than 0 (success_threshold), a crash less. The two explanations tested where the result does not hold:
# benchmarks/specs/random_barrier_protocol_variants.yml.
#   sb3-robust benchmark benchmarks/specs/random_barrier_protocol.yml --n-workers 2 --out benchmarks/results/random_barrier_protocol
name: random_barrier_protocol
description: The report's protocol in the Random Barrier world, VaR and CVaR against REINFORCE from one warm start
envs: [sb3_robust/RandomBarrier-v0]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
budget: 5000000
contenders:
  - {name: reinforce, algo: cvar_reinforce, recipe: chow_reinforce}
  - {name: var, algo: cvar_reinforce, recipe: chow_var}
  - {name: cvar, algo: cvar_reinforce, recipe: chow_cvar}
evaluation: {episodes: 10000, deterministic: false, success_threshold: 0}
