# RobustDQN (Ince et al.: dueling double DQN, an observation adversary, Barron's loss, EPOpt's worst fraction)
# against DQN and DQN with domain randomisation on CartPole-v1, with the three ablations, every one with rl_zoo3's
# tuned DQN settings and network (sb3_robust.recipes: INCE_CARTPOLE) for 100 000 steps (the zoo trains 50 000; its
# DQN had not settled there on every seed on this machine), EPOpt's warm start the first half. The randomised contenders
# train with the pole's mass and length x U[0.5, 2] per episode; every one is evaluated over a pole length x mass
# grid with a worst-case search over the same box, and under observation attacks at L-inf budgets 0.02, 0.05 (the
# adversary's training budget) and 0.1. Learning curves every 20 000 steps on 5 episodes show how far each run has
# settled (DQN's return on CartPole swings between 100 and 500 from one evaluation to the next).
#   sb3-robust benchmark benchmarks/specs/robust_dqn_cartpole.yml --n-workers 2 --out benchmarks/results/robust_dqn_cartpole
name: robust_dqn_cartpole
description: RobustDQN, its ablations, DQN and DQN + domain randomisation on CartPole-v1
envs: [CartPole-v1]
seeds: [0, 1, 2, 3, 4]
budget: 100000
training: {eval_freq: 20000, eval_episodes: 5}
contenders:
  - {name: dqn, algo: dqn, recipe: ince_cartpole_dqn}
  - name: dqn_dr
    algo: dqn
    recipe: ince_cartpole_dqn
    wrappers: &pole [{sb3_robust.wrappers.ParameterRandomizationWrapper: {scale_ranges: {masspole: [0.5, 2.0], length: [0.5, 2.0]}}}]
  - {name: robust_dqn, algo: robust_dqn, recipe: ince_cartpole_robust_dqn, wrappers: *pole}
  - {name: adversary_only, algo: robust_dqn, recipe: ince_cartpole_adversary_only}
  - {name: barron_only, algo: robust_dqn, recipe: ince_cartpole_barron_only}
  - {name: worst_fraction_only, algo: robust_dqn, recipe: ince_cartpole_worst_fraction_only, wrappers: *pole}
evaluations:
  pole:
    episodes: 5
    seed: 1000
    params: {length: [0.5, 1.0, 1.5, 2.0, 3.0], masspole: [0.5, 1.0, 2.0, 3.0]}
    search: {trials: 10, episodes: 3}
  attacks:
    episodes: 5
    seed: 1000
    attacks: {kinds: [uniform, fgsm, pgd], eps: [0.02, 0.05, 0.1], episodes: 5, steps: 5}
