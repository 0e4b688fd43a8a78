# Two explanations of the Random Barrier protocol's result (benchmarks/specs/random_barrier_protocol.yml), each
# changing one thing of the report's protocol for REINFORCE, VaR and CVaR alike (sb3_robust.recipes: CHOW_VARIANTS):
# _scaled, the rewards scaled by 0.01 (the report's own suggestion: λ's step is a probability, too small beside
# returns of hundreds, and λ_0 = 100 weighs little against them); _long, 30 updates instead of 10. The step budget
# is a cap: StopTrainingOnUpdates ends each run. Each final policy plays 10 000 episodes sampling its actions, 50 at once.
#   sb3-robust benchmark benchmarks/specs/random_barrier_protocol_variants.yml --n-workers 2 --out benchmarks/results/random_barrier_protocol_variants
name: random_barrier_protocol_variants
description: The report's protocol with rewards scaled by 0.01, and with 30 updates
envs: [sb3_robust/RandomBarrier-v0]
seeds: [0, 1, 2, 3, 4]
budget: 20000000
contenders:
  - {name: reinforce_scaled, algo: cvar_reinforce, recipe: chow_reinforce_scaled}
  - {name: var_scaled, algo: cvar_reinforce, recipe: chow_var_scaled}
  - {name: cvar_scaled, algo: cvar_reinforce, recipe: chow_cvar_scaled}
  - {name: reinforce_long, algo: cvar_reinforce, recipe: chow_reinforce_long}
  - {name: var_long, algo: cvar_reinforce, recipe: chow_var_long}
  - {name: cvar_long, algo: cvar_reinforce, recipe: chow_cvar_long}
evaluation: {episodes: 10000, deterministic: false, success_threshold: 0, batch_size: 50}
