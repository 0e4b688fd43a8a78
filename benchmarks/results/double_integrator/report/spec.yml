# Every continuous learner on the double-integrator robot MDP against its exact optimum: the LQR policy
# (sb3_robust.envs.double_integrator:optimal_predictor) plays the same 200 initial states, and each run's discounted
# cost is divided by the LQR policy's (the column "nominal / lqr's"; the goal is <= 1.05). The training env is
# truncated once ||x|| > 3 (the exploration restarts in the initial box); the evaluation is not. The recipe and
# why: docs/guide/double_integrator.md (sb3_robust.recipes: integrator_*).
#   sb3-robust benchmark benchmarks/specs/double_integrator.yml --n-workers 2 --out benchmarks/results/double_integrator
name: double_integrator
description: DDPG, TD3, ActionRobustDDPG, GamidTD3 and AEAP against the LQR optimum on DoubleIntegrator-v0
envs:
  - {id: DoubleIntegrator-v0, env_kwargs: {action_limit: 6.0, truncate_state_norm: 3.0}}
seeds: [0, 1, 2]
budget: 30000
reference: lqr
contenders:
  - {name: lqr, policy: "sb3_robust.envs.double_integrator:optimal_predictor"}
  - {name: ddpg, algo: ddpg, recipe: integrator_ddpg}
  - {name: td3, algo: td3, recipe: integrator_td3}
  - {name: ar_ddpg, algo: ar_ddpg, recipe: integrator_ar_ddpg}
  - {name: ar_ddpg_nr, algo: ar_ddpg, recipe: integrator_ar_ddpg_nr}
  - {name: gamid_td3, algo: gamid_td3, recipe: integrator_gamid_td3}
  - {name: aeap, algo: aeap, recipe: integrator_aeap}
evaluation:
  episodes: 200
  discount: 0.99
  env_kwargs: {truncate_state_norm: null}
