"""
Adversarial worst-case search over a box of physical parameters.

A grid reports the worst of the points it evaluates; the worst case of a policy can lie between them (an interior
minimum, a resonance). :func:`search_worst_case` lets an optuna sampler (CMA-ES, Hansen & Ostermeier 2001, or TPE,
Bergstra et al. 2011) minimise the mean return over the box, as an adversary choosing the environment would (the
worst-case view of robust MDPs; EPOpt, Rajeswaran et al. 2017, trains on the worst fraction of such draws). It is a
function of :mod:`sb3_robust.evaluation.grid`'s evaluation: call it through
``evaluate_robustness(..., worst_case_search=True)``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_robust.evaluation.episodes import TRAILING_COLUMNS, Cell, Contender, EnvPlan, EpisodeSettings, Row, run_cell

#: where a row of the per-episode table holds its return, counted from the row's end (the axes lie before it)
RETURN_FROM_END = TRAILING_COLUMNS.index("return") - len(TRAILING_COLUMNS)


def make_sampler(sampler: str, n_searched: int, seed: int) -> Any:
    """
    The optuna sampler of a search.

    :param sampler: ``"auto"`` (CMA-ES with two or more searched axes, TPE with one: optuna's CMA-ES needs two
        dimensions), ``"cmaes"``, ``"tpe"`` or ``"random"``
    :param n_searched: number of axes with a range
    :param seed: the sampler's seed
    :return: an ``optuna.samplers.BaseSampler``
    :raises ValueError: for ``"cmaes"`` with a single searched axis
    """
    import optuna

    if sampler == "auto":
        sampler = "cmaes" if n_searched >= 2 else "tpe"
    if sampler == "cmaes":
        if n_searched < 2:
            raise ValueError(f"search_sampler='cmaes' needs two or more searched axes, got {n_searched}: use 'tpe'")
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    if sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed)
    return optuna.samplers.RandomSampler(seed=seed)


def search_worst_case(
    plan: EnvPlan,
    contender: Contender,
    settings: EpisodeSettings,
    box: Sequence[tuple[float, float]],
    n_trials: int,
    n_episodes: int,
    final_episodes: int,
    sampler: str = "auto",
    noise_mode: str = "pr",
    seed: int = 0,
    initial_points: Sequence[Sequence[float]] = (),
) -> list[Row]:
    """
    Minimise one run's mean return over a parameter box with optuna, then re-evaluate the worst point found.

    Every trial plays ``n_episodes`` episodes (the same initial states as the grid's first ``n_episodes``) at the
    point the sampler proposes; the trials in ``initial_points`` (e.g. the grid's worst point) are evaluated first, so
    the search starts where the grid ended. Axes whose range is a single value stay fixed. The point with the lowest
    trial mean is re-evaluated with ``final_episodes`` episodes.

    :param plan: the env plan (its axes, in order, are the box's)
    :param contender: the run
    :param settings: the episodes' settings
    :param box: ``(low, high)`` per axis
    :param n_trials: trials (including the initial points)
    :param n_episodes: episodes per trial
    :param final_episodes: episodes of the re-evaluation
    :param sampler: see :func:`make_sampler`
    :param noise_mode: the evaluation's action-perturbation mode, recorded in the rows (the search plays no noise)
    :param seed: the sampler's seed (the same for every run: the search is reproducible)
    :param initial_points: points evaluated first (one factor per axis, inside the box)
    :return: the rows of the trials (``source="search_trial"``, ``trial`` = optuna's number) and of the
        re-evaluation (``source="search"``)
    """
    import optuna

    names = [axis.name for axis in plan.axes]
    searched = [i for i, (low, high) in enumerate(box) if low < high]
    rows: list[Row] = []

    def point_of(trial: Any) -> tuple[float, ...]:
        return tuple(
            trial.suggest_float(names[i], low, high) if i in searched else float(low) for i, (low, high) in enumerate(box)
        )

    def objective(trial: Any) -> float:
        cell = Cell(point_of(trial), noise_mode, source="search_trial", trial=trial.number, n_episodes=n_episodes)
        trial_rows = run_cell(plan, [contender], cell, settings)
        rows.extend(trial_rows)
        return float(np.mean([row[RETURN_FROM_END] for row in trial_rows]))

    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(logging.WARNING)
    try:
        study = optuna.create_study(direction="minimize", sampler=make_sampler(sampler, len(searched), seed))
        for point in initial_points:
            study.enqueue_trial({names[i]: float(point[i]) for i in searched})
        study.optimize(objective, n_trials=n_trials)
    finally:
        optuna.logging.set_verbosity(verbosity)
    best = point_of(optuna.trial.FixedTrial(study.best_trial.params))
    rows += run_cell(plan, [contender], Cell(best, noise_mode, source="search", n_episodes=final_episodes), settings)
    return rows


__all__ = ["make_sampler", "search_worst_case"]
