# CVaRActorCritic (A2C on the augmented state (s, x) of a CVaR constraint; Chow, Ghavamzadeh, Janson & Pavone,
# JMLR 2018, Algorithm 2) — rl-zoo format, one block per environment id. A cost is a negated reward unless
# cost_info_key names an info key: threshold (β) bounds CVaR_confidence of the episode cost, so "threshold: -300"
# asks that the worst (1 - confidence) of the episodes still return at least 300 on average.
# Plain YAML mappings only: nothing here is evaluated as Python. Budgets a CPU trains in minutes.

# The Random Barrier world (sb3_robust): the direct route returns 470 but may crash into the red wall (about -65,
# ~6% of the episodes); the detour returns 415 and never crashes. CVaR_0.95 of the direct route's cost is a
# crash's: a threshold of -300 admits only the detour.
# A starting point, not a tuned result: at 1e5 steps (seed 0) the policy had not learned the route yet (evaluation
# return -466) while λ grew to ~4600 under the untrained policy's violation.
sb3_robust/RandomBarrier-v0:
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  n_envs: 8
  n_steps: 16
  gamma: 1.0
  gae_lambda: 0.9
  learning_rate: !!float 1e-3
  ent_coef: 0.01
  reward_scale: 0.01
  confidence: 0.95
  threshold: -300.0
  lagrange_max: 10.0
  lagrange_lr: 0.05
  var_lr: 0.05

# CartPole with a CVaR bound on its episodes: the worst 10% must return at least 100 on average (a cost is a negated
# reward, +1 per step). The constraint and the objective agree here: it is the quick check that the algorithm runs.
# At 1e5 steps (seed 0): evaluation return 500 at 25k steps, then 134, 110 and 437 at 50k-100k while λ rose to ~95.
CartPole-v1:
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  n_envs: 8
  gamma: 0.99
  gae_lambda: 0.9
  learning_rate: !!float 7e-4
  reward_scale: 0.01
  confidence: 0.9
  threshold: -100.0
  lagrange_lr: 0.05
  var_lr: 0.05
