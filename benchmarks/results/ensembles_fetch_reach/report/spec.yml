# The actor ensembles on a sparse-reward task: FetchReach-v4 with HER (4 future goals) and normalised observations
# (as rl-zoo's Fetch configs), 10 000 steps, learning curves every 1 000 steps on 20 episodes.
#   sb3-robust benchmark benchmarks/specs/ensembles_fetch_reach.yml --n-workers 2 --out benchmarks/results/ensembles_fetch_reach
name: ensembles_fetch_reach
description: GamidTD3 and AEAP against TD3 on FetchReach-v4 with HER
envs: [FetchReach-v4]
seeds: [0, 1, 2]
budget: 10000
training: {eval_freq: 1000, eval_episodes: 20}
contenders:
  - {name: td3, algo: td3, recipe: fetch_td3}
  - {name: gamid_td3, algo: gamid_td3, recipe: fetch_gamid_td3}
  - {name: aeap_conservative, algo: aeap, recipe: fetch_aeap_conservative}
  - {name: aeap_aggressive, algo: aeap, recipe: fetch_aeap_aggressive}
evaluation: {episodes: 20}
