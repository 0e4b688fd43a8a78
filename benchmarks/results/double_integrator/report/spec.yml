# Every continuous learner on the double-integrator robot MDP against its exact optimum (seed 003), 5 seeds:
# - nominal: the LQR policy (sb3_robust.envs.double_integrator:optimal_predictor) plays the same 200 initial states,
#   and each run's discounted cost is divided by the LQR policy's (the column "nominal / lqr's"; the goal is <= 1.05);
# - pr_game and nr_game: the env plays the PR-MDP (NR-MDP) game's saddle-point adversary with α = 0.1
#   (env_kwargs adversary, adversary_alpha), and each run's cost is divided by that of the game's own optimal actor
#   (game_predictor; sb3_robust.envs.action_robust_game solves the game by dynamic programming on a state grid). By
#   the saddle property every actor costs at least the game's value against that adversary, so the ratio is >= 1 up to
#   the episodes' noise: ActionRobustDDPG's yardstick is its own game's optimum, not the LQR policy.
# The training env is truncated once ||x|| > 3 (the exploration restarts in the initial box); the evaluation is not.
# The recipe and why: docs/guide/double_integrator.md (sb3_robust.recipes: integrator_*).
#   sb3-robust benchmark benchmarks/specs/double_integrator.yml --n-workers 2 --out benchmarks/results/double_integrator
name: double_integrator
description: DDPG, TD3, ActionRobustDDPG, GamidTD3 and AEAP against the exact optima of DoubleIntegrator-v0 and its PR/NR games
envs:
  - {id: DoubleIntegrator-v0, env_kwargs: {action_limit: 6.0, truncate_state_norm: 3.0}}
seeds: [0, 1, 2, 3, 4]
budget: 50000
reference: lqr
contenders:
  - {name: lqr, policy: "sb3_robust.envs.double_integrator:optimal_predictor"}
  - name: pr_game
    policy: "sb3_robust.envs.double_integrator:game_predictor"
    policy_kwargs: {alpha: 0.1, mixture: probabilistic}
  - name: nr_game
    policy: "sb3_robust.envs.double_integrator:game_predictor"
    policy_kwargs: {alpha: 0.1, mixture: noisy}
  - {name: ddpg, algo: ddpg, recipe: integrator_ddpg}
  - {name: td3, algo: td3, recipe: integrator_td3}
  - {name: ar_ddpg, algo: ar_ddpg, recipe: integrator_ar_ddpg}
  - {name: ar_ddpg_nr, algo: ar_ddpg, recipe: integrator_ar_ddpg_nr}
  - {name: gamid_td3, algo: gamid_td3, recipe: integrator_gamid_td3}
  - {name: aeap, algo: aeap, recipe: integrator_aeap}
evaluations:
  nominal:
    episodes: 200
    discount: 0.99
    batch_size: 20
    env_kwargs: {truncate_state_norm: null}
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
