# The actor ensembles on a sparse-reward manipulation task (seed deck: "Gamid >= TD3" on FetchPush): GamidTD3 (K = 3)
# and AEAP (its aggressive preset, the one for sparse rewards: N = 7, c = 1.5) against TD3 on FetchPush-v4 with HER
# (4 future goals), γ = 0.95 and normalised observations as rl-zoo's Fetch configs (sb3_robust.recipes: fetch_*),
# 100 000 steps (2 000 episodes of 50 steps; the paper trains 1 000 000), 5 seeds, learning curves every 20 000 steps
# on 20 episodes. Each final policy plays 50 episodes; its success rate is the env's own info["is_success"] at
# each episode's end (the block on its target).
#   sb3-robust benchmark benchmarks/specs/ensembles_fetch_push.yml --n-workers 2 --out benchmarks/results/ensembles_fetch_push
name: ensembles_fetch_push
description: GamidTD3 and AEAP against TD3 on FetchPush-v4 with HER, 100k steps, success rates
envs: [FetchPush-v4]
seeds: [0, 1, 2, 3, 4]
budget: 100000
checkpoint_freq: 50000
training: {eval_freq: 20000, eval_episodes: 20}
contenders:
  - {name: td3, algo: td3, recipe: fetch_td3}
  - {name: gamid_td3, algo: gamid_td3, recipe: fetch_gamid_td3}
  - {name: aeap_aggressive, algo: aeap, recipe: fetch_aeap_aggressive}
evaluation: {episodes: 50}
