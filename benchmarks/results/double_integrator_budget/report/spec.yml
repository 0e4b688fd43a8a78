# Why ActionRobustDDPG misses its own game's optimum on the double integrator (benchmarks/specs/double_integrator.yml:
# at 50 000 steps PR-MDP costs 1.21 x the PR game's optimum and NR-MDP 1.40 x the NR game's, while DDPG is within
# 1.02 x of the LQR optimum): the second explanation, the budget. The same recipes (sb3_robust.recipes:
# integrator_ar_ddpg, integrator_ar_ddpg_nr) at three times the steps, 150 000 per run, the 5 seeds of each contender
# trained in one process (sb3_robust.MultiSeed), each scored against its own game's optimal actor in the env that plays
# that game's saddle-point adversary (α = 0.1). The first explanation, N = 1: double_integrator_ar_ddpg.yml.
#   sb3-robust benchmark benchmarks/specs/double_integrator_budget.yml --n-workers 2 --out benchmarks/results/double_integrator_budget
name: double_integrator_budget
description: ActionRobustDDPG (PR-MDP, NR-MDP) on the double integrator at 150 000 steps, against its game's optimum
envs:
  - {id: DoubleIntegrator-v0, env_kwargs: {action_limit: 6.0, truncate_state_norm: 3.0}}
seeds: [0, 1, 2, 3, 4]
budget: 150000
pack_seeds: true
contenders:
  - name: pr_game
    policy: "sb3_robust.envs.double_integrator:game_predictor"
    policy_kwargs: {alpha: 0.1, mixture: probabilistic}
  - name: nr_game
    policy: "sb3_robust.envs.double_integrator:game_predictor"
    policy_kwargs: {alpha: 0.1, mixture: noisy}
  - {name: ar_ddpg, algo: ar_ddpg, recipe: integrator_ar_ddpg}
  - {name: ar_ddpg_nr, algo: ar_ddpg, recipe: integrator_ar_ddpg_nr}
evaluations:
  pr_game:
    episodes: 200
    discount: 0.99
    batch_size: 20
    env_kwargs: {truncate_state_norm: null, adversary: probabilistic, adversary_alpha: 0.1}
    reference: pr_game
  nr_game:
    episodes: 200
    discount: 0.99
    batch_size: 20
    env_kwargs: {truncate_state_norm: null, adversary: noisy, adversary_alpha: 0.1}
    reference: nr_game
