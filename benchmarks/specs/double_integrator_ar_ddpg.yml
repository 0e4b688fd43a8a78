# Why ActionRobustDDPG misses its own game's optimum on the double integrator (benchmarks/specs/double_integrator.yml:
# PR-MDP 1.21 x the game's optimum at 50 000 steps, DDPG 1.05 x): the paper's other knob, the adversary's schedule.
# The same recipe (sb3_robust.recipes: integrator_ar_ddpg) with N = 1 actor step per adversary step instead of the
# PR default N = 10, scored against the PR game's optimal actor in the env that plays the game's saddle-point
# adversary (α = 0.1), 5 seeds, 50 000 steps.
#   sb3-robust benchmark benchmarks/specs/double_integrator_ar_ddpg.yml --n-workers 2 --out benchmarks/results/double_integrator_ar_ddpg
name: double_integrator_ar_ddpg
description: ActionRobustDDPG (PR-MDP) with N = 1 on the double integrator, against the PR game's optimum
envs:
  - {id: DoubleIntegrator-v0, env_kwargs: {action_limit: 6.0, truncate_state_norm: 3.0}}
seeds: [0, 1, 2, 3, 4]
budget: 50000
reference: pr_game
contenders:
  - name: pr_game
    policy: "sb3_robust.envs.double_integrator:game_predictor"
    policy_kwargs: {alpha: 0.1, mixture: probabilistic}
  - {name: ar_ddpg_n1, algo: ar_ddpg, recipe: integrator_ar_ddpg, hyperparams: {n_actor_steps: 1}}
evaluation:
  episodes: 200
  discount: 0.99
  batch_size: 20
  env_kwargs: {truncate_state_norm: null, adversary: probabilistic, adversary_alpha: 0.1}
