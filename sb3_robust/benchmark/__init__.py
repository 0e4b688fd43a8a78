"""
Declarative benchmark studies (``sb3-robust benchmark SPEC.yml``): a YAML spec of contenders, envs, seeds, a budget
and an evaluation (:mod:`.spec`), run as one optuna trial per (contender, env, seed) cell on the tuner's storages
(:mod:`.study`, :mod:`.cells`), and one report format (:mod:`.report`). The command line is :mod:`.cli`.
"""

from sb3_robust.benchmark.spec import Cell, ContenderSpec, EnvSpec, EvaluationSpec, Spec, SpecError, load_spec, parse_spec

__all__ = ["Cell", "ContenderSpec", "EnvSpec", "EvaluationSpec", "Spec", "SpecError", "load_spec", "parse_spec"]
