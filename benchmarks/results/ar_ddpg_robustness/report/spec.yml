# ActionRobustDDPG (PR-MDP and NR-MDP) against DDPG and DDPG trained under mass randomisation, the original
# ActionRobustRL code's settings (sb3_robust.recipes: tessler_*), evaluated without the adversary over the bodies'
# masses (what mass randomisation trains for), the joints' damping (what none of them trains for) and a worst-case
# search over a mass x actuator-gear box. InvertedDoublePendulum-v5 has no contacts, so friction changes nothing.
#   sb3-robust benchmark benchmarks/specs/ar_ddpg_robustness.yml --n-workers 2 --out benchmarks/results/ar_ddpg_robustness
name: ar_ddpg_robustness
description: ActionRobustDDPG (PR, NR) against DDPG and DDPG + mass randomisation on InvertedDoublePendulum-v5
envs: [InvertedDoublePendulum-v5]
seeds: [0, 1, 2, 3, 4]
budget: 30000
checkpoint_freq: 10000
contenders:
  - {name: ar_ddpg, algo: ar_ddpg, recipe: tessler_pr}
  - {name: ar_ddpg_nr, algo: ar_ddpg, recipe: tessler_nr}
  - {name: ddpg, algo: ddpg, recipe: tessler_ddpg}
  - name: ddpg_mass_rand
    algo: ddpg
    recipe: tessler_ddpg
    wrappers: [{sb3_robust.wrappers.MassShiftWrapper: {scale_range: [0.5, 2.0]}}]
evaluations:
  mass:
    episodes: 5
    seed: 1000
    params: {body_mass: [0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0]}
  damping:
    episodes: 5
    seed: 1000
    params: {dof_damping: [0.5, 1.0, 2.0, 4.0, 8.0]}
  search:
    episodes: 2
    seed: 1000
    params: {body_mass: [0.5, 1.0, 2.0], actuator_gear: [0.5, 1.0, 1.5]}
    search: {trials: 8, episodes: 2}
