"""rl-zoo hyperparameter files of sb3_robust (one ``<algo>.yml`` per algorithm), shipped in the wheel."""
