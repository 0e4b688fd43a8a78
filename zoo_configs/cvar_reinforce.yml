# CVaRReinforce (CVaR- / VaR-constrained episodic policy gradient) — rl-zoo format, one block per environment id.
# A cost is a negated reward unless cost_info_key names an info key: threshold (β) is a bound on the cost, so
# "threshold: -300" asks that the worst (1 - confidence) of the episodes still return at least 300 on average
# (constraint: cvar), or that at most 1 - confidence of them return less than 300 (constraint: var).
# constraint: null is risk-neutral REINFORCE. Plain YAML mappings only: nothing here is evaluated as Python.

# The Random Barrier world (sb3_robust): the direct route returns 470 but crosses the band where the red wall may
# appear (a crash returns about -65, ~6% of the time); the detour returns 415 and never crashes. The CVaR of the
# direct route's cost at 0.95 is a crash's; a threshold of -300 admits only the detour.
# The settings of benchmarks/specs/random_barrier_world.yml and random_barrier_route_choice.yml
# (docs/modules/cvar_reinforce.md).
sb3_robust/RandomBarrier-v0: &random-barrier
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_episodes_per_update: 100
  gamma: 1.0
  learning_rate: !!float 3e-3
  step_size_offset: 50
  baseline: true
  ent_coef: 0.01
  reward_scale: 0.01
  constraint: cvar
  confidence: 0.95
  threshold: -300.0
  lagrange_init: 0.0
  lagrange_max: 10.0
  lagrange_lr: 0.1
  # ν steps along the Rockafellar-Uryasev subgradient 1 - P(D >= ν)/(1 - α), at a speed independent of λ, with
  # ζ_3 = 0.2 (20 cost units): ν starts at the first batch's VaR (an untrained policy's, about +60) and must reach
  # the trained policy's VaR (about -470) while θ learns. With the paper's step (λ times it, λ from 0) and
  # var_lr 0.002 it ended at 54-58: the slowest timescale instead of the fastest, so λ followed a wrong CVaR.
  var_step: quantile
  var_lr: 0.2

# Continuous accelerations in the same world
sb3_robust/RandomBarrierContinuous-v0:
  <<: *random-barrier

# Risk-neutral REINFORCE on CartPole (episodes of up to 500 steps: N = 20 per update)
CartPole-v1:
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_episodes_per_update: 20
  gamma: 0.99
  learning_rate: !!float 1e-2
  step_size_offset: 50
  baseline: true
  reward_scale: 0.01
  constraint: null

# A continuous task with a chance constraint: at most 10% of the episodes may cost more than 1000 (Pendulum's
# rewards are costs already negated: a return below -1000 is a pendulum that never got up)
Pendulum-v1:
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_episodes_per_update: 20
  gamma: 0.99
  learning_rate: !!float 3e-3
  step_size_offset: 50
  baseline: true
  reward_scale: 0.001
  constraint: var
  confidence: 0.9
  threshold: 1000.0
  lagrange_lr: 0.1
