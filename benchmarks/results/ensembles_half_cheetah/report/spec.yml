# The actor ensembles at a small budget: GamidTD3 (K = 3) and AEAP (conservative and aggressive presets) side by
# side with TD3 on HalfCheetah-v5 (no early termination, so progress shows early), 30 000 steps, [64, 64] networks,
# learning curves every 2 500 steps on 5 episodes, each final policy evaluated on 10 episodes.
#   sb3-robust benchmark benchmarks/specs/ensembles_half_cheetah.yml --n-workers 2 --out benchmarks/results/ensembles_half_cheetah
name: ensembles_half_cheetah
description: GamidTD3 and AEAP against TD3 on HalfCheetah-v5
envs: [HalfCheetah-v5]
seeds: [0, 1, 2]
budget: 30000
checkpoint_freq: 10000
training: {eval_freq: 2500, eval_episodes: 5}
contenders:
  - {name: td3, algo: td3, recipe: ensemble_td3}
  - {name: gamid_td3, algo: gamid_td3, recipe: ensemble_gamid_td3}
  - {name: aeap_conservative, algo: aeap, recipe: ensemble_aeap_conservative}
  - {name: aeap_aggressive, algo: aeap, recipe: ensemble_aeap_aggressive}
evaluation: {episodes: 10}
