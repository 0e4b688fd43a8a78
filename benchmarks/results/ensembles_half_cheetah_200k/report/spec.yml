# The actor ensembles against TD3 (seed deck: "Gamid >= TD3"; AEAP's return-versus-compute trade-off): GamidTD3
# (K = 3) and AEAP (its conservative preset, the one for dense rewards: N = 3, c = 1.0) side by side with TD3 on
# HalfCheetah-v5, 200 000 steps, 5 seeds, [64, 64] networks, learning curves every 20 000 steps on 5 episodes, each
# final policy evaluated on 10 episodes (evaluation seeds from 10 000; the training seeds are 0-4).
#   sb3-robust benchmark benchmarks/specs/ensembles_half_cheetah_200k.yml --n-workers 2 --out benchmarks/results/ensembles_half_cheetah_200k
name: ensembles_half_cheetah_200k
description: GamidTD3 and AEAP against TD3 on HalfCheetah-v5, 200k steps
envs: [HalfCheetah-v5]
seeds: [0, 1, 2, 3, 4]
budget: 200000
checkpoint_freq: 50000
training: {eval_freq: 20000, eval_episodes: 5}
contenders:
  - {name: td3, algo: td3, recipe: ensemble_td3}
  - {name: gamid_td3, algo: gamid_td3, recipe: ensemble_gamid_td3}
  - {name: aeap_conservative, algo: aeap, recipe: ensemble_aeap_conservative}
evaluation: {episodes: 10}
