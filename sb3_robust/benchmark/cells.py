"""
One cell of a benchmark study: train a contender on an env with its seed (or its packed seeds) through
``sb3-robust train``, then evaluate each trained model with :func:`~sb3_robust.evaluation.evaluate_robustness`.

A cell's folder, ``<out>/cells/<contender>/<env>/seed_<s>-<key>`` (``seeds_<a>-<b>-...`` when packed), holds its
config (``config.yml``), the zoo's run folders (``train/<algo>/<env>_<n>/``: the model, saved atomically, and the
``--save-freq`` checkpoints) and the log of its training (``train.log``). ``<key>`` is a hash of what the training
depends on (algorithm, hyperparameters, wrappers, budget, env, seeds, checkpoints): a spec whose evaluation changes
keeps its trained models; one whose training changes trains into new folders.

What a retried cell does (its worker was killed): a final model that exists is complete (the zoo saves it through
a temporary file), so it is evaluated without training; a run with checkpoints and no final model resumes from the
newest (``sb3-robust train --resume``); anything else trains again from the start. A resumed run is not bitwise the
run that was killed (the env's and torch's random states are not in a checkpoint); a run started again from
scratch is (one torch thread, the same seed).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import re
import time
import zipfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_robust.benchmark.spec import Cell, Spec
from sb3_robust.common.files import atomic_path


class TrainingFailed(RuntimeError):
    """
    ``sb3-robust train`` stopped with an error (a usage error, a diverged run): the cell fails, not its worker.

    :param line: the last line it printed
    :param log: the cell's training log
    """

    def __init__(self, line: str, log: Path) -> None:
        # "sb3-robust train: error: the hyperparameters of ALGO for ENV (from CONFIG): REASON (see ...)" -> REASON
        reason = re.sub(r"^sb3-robust train: (error: )?", "", line)
        reason = re.sub(r"^the hyperparameters of \S+ for \S+ \(from [^)]*\): ", "", reason)
        self.reason = re.sub(r" \(see '[^']*'\)$", "", reason)
        super().__init__(f"sb3-robust train: {self.reason} (see {log})")


@dataclass
class TrainedModel:
    """
    A trained model of a cell.

    :param seed: its training seed
    :param model: its file
    :param vec_normalize: its ``VecNormalize`` statistics, if the env was normalised
    """

    seed: int
    model: Path
    vec_normalize: Path | None


def _num_timesteps(path: Path) -> int:
    """The ``num_timesteps`` an SB3 model file was saved at (read from its ``data`` entry, not loading the model)."""
    with zipfile.ZipFile(path) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])


def hyperparameters(cell: Cell) -> dict[str, Any]:
    """
    The zoo config block a cell trains with: its recipe's hyperparameters (over the zoo config's block of the
    recipe's ``zoo_block`` env, if it names one) or, without a recipe, the zoo config's block for the env (when
    ``zoo_configs/<algo>.yml`` has one, as ``sb3-robust train`` uses it); then the contender's own, the wrappers
    (after the recipe's ``env_wrapper``, if it has one), the env's keyword arguments and the budget.

    :param cell: the cell
    :return: the block (rl_zoo3 syntax: ``policy_kwargs`` may be a string it evaluates)
    """
    from sb3_robust.recipes import RECIPES

    recipe = RECIPES[cell.contender.recipe] if cell.contender.recipe is not None else None
    if recipe is None:
        block = zoo_block(cell.contender.algo, cell.env.id)
    else:
        block = zoo_block(cell.contender.algo, recipe["zoo_block"]) if "zoo_block" in recipe else {}
        block.update(recipe["hyperparams"])
    block.update(cell.contender.hyperparams)
    if cell.contender.wrappers:  # after the recipe's own (e.g. its reward scale): rl-zoo wraps in list order
        own = block.get("env_wrapper") or []
        block["env_wrapper"] = [*(own if isinstance(own, list) else [own]), *cell.contender.wrappers]
    if cell.env.env_kwargs:
        block["env_kwargs"] = cell.env.env_kwargs
    block.setdefault("policy", "MlpPolicy")
    block["n_timesteps"] = cell.env.budget
    return block


def zoo_block(algo: str, env_id: str) -> dict[str, Any]:
    """
    The block of ``zoo_configs/<algo>.yml`` for an env (empty where there is none: SB3's algorithms, whose
    rl_zoo3 configs a benchmark does not use, or an env the config does not name).

    :param algo: the zoo key
    :param env_id: the env
    :return: the block, a copy
    """
    from sb3_robust.zoo import config_path

    try:
        with open(config_path(algo)) as file:
            return dict((yaml.safe_load(file) or {}).get(env_id, {}))
    except (FileNotFoundError, ValueError):
        return {}


def training_key(cell: Cell, spec: Spec) -> str:
    """
    A short hash of everything a cell's training depends on.

    :param cell: the cell
    :param spec: its spec (for the checkpoint frequency)
    :return: 8 hexadecimal digits
    """
    if cell.contender.policy is not None:
        kwargs = cell.contender.policy_kwargs
        factory = cell.contender.policy + (json.dumps(kwargs, sort_keys=True, default=str) if kwargs else "")
        return hashlib.sha256(factory.encode()).hexdigest()[:8]
    what = {
        "algo": cell.contender.algo,
        "class": algorithm_class(cell).__qualname__,
        "hyperparams": hyperparameters(cell),
        "env": cell.env.id,
        "seeds": list(cell.seeds),
        "checkpoint_freq": spec.checkpoint_freq,
        "eval_freq": spec.eval_freq,
        "eval_episodes": spec.eval_episodes,
    }
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[:8]


def cell_folder(out: Path, cell: Cell, spec: Spec) -> Path:
    """
    The folder of a cell's training.

    :param out: the study's output folder
    :param cell: the cell
    :param spec: its spec
    :return: ``<out>/cells/<contender>/<env>/seed_<s>-<key>``
    """
    if not cell.seeds:
        seeds = "policy"
    else:
        seeds = f"seed_{cell.seeds[0]}" if len(cell.seeds) == 1 else "seeds_" + "-".join(map(str, cell.seeds))
    return out / "cells" / cell.contender.name / cell.env.folder / f"{seeds}-{training_key(cell, spec)}"


def algorithm_class(cell: Cell) -> type[BaseAlgorithm]:
    """
    The class a cell trains: the zoo key's, or the recipe's own (``"class": "module:Name"``).

    :param cell: the cell
    :return: the algorithm class
    """
    from sb3_robust.recipes import RECIPES
    from sb3_robust.zoo import register_zoo

    register_zoo()
    from rl_zoo3.utils import ALGOS

    recipe = RECIPES.get(cell.contender.recipe or "", {})
    if "class" in recipe:
        module, _, name = recipe["class"].partition(":")
        return getattr(importlib.import_module(module), name)  # type: ignore[no-any-return]
    return ALGOS[cell.contender.algo]


@contextlib.contextmanager
def _zoo_algorithm(key: str, algorithm: type[BaseAlgorithm]) -> Iterator[None]:
    """rl_zoo3's ``ALGOS[key]`` is ``algorithm`` for the duration (a recipe's own class); restored after."""
    from rl_zoo3.utils import ALGOS

    saved = ALGOS[key]
    ALGOS[key] = algorithm
    try:
        yield
    finally:
        ALGOS[key] = saved


def _run_folders(train: Path, cell: Cell) -> list[Path]:
    """The zoo's run folders of a cell, oldest first (``<algo>/<env>_<n>``, by ``n``)."""
    folder = train / cell.contender.algo
    runs = [path for path in folder.glob(f"{cell.env.folder}_*") if path.name.rsplit("_", 1)[-1].isdigit()]
    return sorted(runs, key=lambda path: int(path.name.rsplit("_", 1)[-1]))


def _final_models(run: Path, cell: Cell) -> list[TrainedModel] | None:
    """The models of a finished run folder (``None``: it has not finished)."""
    name = cell.env.folder
    if len(cell.seeds) == 1 and not (run / f"{name}_seeds.zip").is_file():
        model = run / f"{name}.zip"
        stats = run / name / "vecnormalize.pkl"
        return [TrainedModel(cell.seeds[0], model, stats if stats.is_file() else None)] if model.is_file() else None
    if not (run / f"{name}_seeds.zip").is_file():
        return None
    models = []
    for seed in cell.seeds:
        folder = run / f"seed_{seed}"
        stats = folder / name / "vecnormalize.pkl"
        models.append(TrainedModel(seed, folder / f"{name}.zip", stats if stats.is_file() else None))
    return models


def train_cell(cell: Cell, spec: Spec, folder: Path) -> tuple[list[TrainedModel], dict[str, Any]]:
    """
    Train a cell (or find its finished training, or resume it from its newest checkpoint).

    :param cell: the cell
    :param spec: its spec
    :param folder: its folder (:func:`cell_folder`)
    :return: the trained models, and what happened (``"trained"``: steps trained here, ``"resumed_from"``: the
        checkpoint's step, ``"train_seconds"``)
    """
    from sb3_robust.common.checkpoints import latest_checkpoint, read_checkpoint_state
    from sb3_robust.zoo.cli import main as cli_main

    train = folder / "train"
    for run in reversed(_run_folders(train, cell)):
        models = _final_models(run, cell)
        if models is not None:
            return models, {"trained": 0, "resumed_from": None, "train_seconds": 0.0}
    folder.mkdir(parents=True, exist_ok=True)
    config = folder / "config.yml"
    with atomic_path(config) as tmp:
        tmp.write_text(yaml.safe_dump({cell.env.id: hyperparameters(cell)}, sort_keys=True))
    argv = [
        "train",
        *("--algo", cell.contender.algo, "--env", cell.env.id, "-f", str(train), "--conf-file", str(config)),
        *("-n", str(cell.env.budget), "--num-threads", "1", "--log-interval", "-1"),
        *("--eval-freq", str(spec.eval_freq or -1), "--eval-episodes", str(spec.eval_episodes)),
    ]
    argv += ["--seeds", *map(str, cell.seeds)] if spec.pack_seeds else ["--seed", str(cell.seeds[0])]
    resumed_from = None
    if spec.checkpoint_freq > 0:
        argv += ["--save-freq", str(spec.checkpoint_freq)]
        for run in reversed(_run_folders(train, cell)):
            try:
                checkpoint = latest_checkpoint(run / "checkpoints")
            except (FileNotFoundError, ValueError):
                continue
            resumed_from = int(read_checkpoint_state(checkpoint)["num_timesteps"])
            argv += ["--resume", str(run)]
            break
    start = time.perf_counter()
    log_path = folder / "train.log"  # written as the training goes: tail -f follows a long cell
    try:
        algorithm = algorithm_class(cell)
        with (
            _zoo_algorithm(cell.contender.algo, algorithm),
            open(log_path, "a", buffering=1) as log,
            contextlib.redirect_stdout(log),
            contextlib.redirect_stderr(log),
        ):
            cli_main(argv)
    except SystemExit as exit_:  # sb3-robust train's usage error (2) or divergence (1): this cell fails, not the worker
        if exit_.code:
            lines = log_path.read_text().strip().splitlines() or [f"exit status {exit_.code}"]
            raise TrainingFailed(lines[-1], log_path) from None
    seconds = time.perf_counter() - start
    models = _final_models(_run_folders(train, cell)[-1], cell)
    if models is None:
        raise RuntimeError(f"cell {cell.id}: the training saved no final model (see {folder / 'train.log'})")
    # the steps the model made (a callback such as StopTrainingOnUpdates may end a run before its budget)
    trained = _num_timesteps(models[0].model) - (resumed_from or 0)
    return models, {"trained": trained, "resumed_from": resumed_from, "train_seconds": round(seconds, 3)}


def learning_curves(cell: Cell, folder: Path) -> dict[str, dict[str, list[float]]]:
    """
    The learning curve of each of a cell's seeds: the zoo's evaluations during training (``evaluations.npz`` of
    its run folders, a resumed run's after the killed one's), mean return per evaluation.

    :param cell: the cell
    :param folder: its folder
    :return: seed → ``{"timesteps": [...], "returns": [...]}`` (empty without ``training.eval_freq``)
    """
    import numpy as np

    points: dict[int, float] = {}
    for run in _run_folders(folder / "train", cell):
        path = run / "evaluations.npz"
        if path.is_file():
            with np.load(path) as data:
                for step, results in zip(data["timesteps"], data["results"], strict=True):
                    points[int(step)] = float(np.mean(results))
    if not points:
        return {}
    steps = sorted(points)
    return {str(cell.seeds[0]): {"timesteps": [float(t) for t in steps], "returns": [points[t] for t in steps]}}


def pruning_rounds(models: Sequence[TrainedModel]) -> dict[str, list[dict[str, Any]]]:
    """
    The pruning rounds of each of a cell's models that prunes (AEAP's ``pruning_history``, saved with the model):
    read from the saved model's data, without building the model.

    :param models: the cell's trained models
    :return: seed → the rounds (step, active actors, actors pruned by each test, ``Q̄_i``, ``R``); empty for an
        algorithm without pruning
    """
    from stable_baselines3.common.save_util import json_to_data

    rounds = {}
    for trained in models:
        with zipfile.ZipFile(trained.model) as archive:
            data = json_to_data(archive.read("data").decode())
        if "pruning_history" in data:
            rounds[str(trained.seed)] = list(data["pruning_history"])
    return rounds


def _predictors(cell: Cell, spec: Spec, models: list[TrainedModel], env_kwargs: dict[str, Any]) -> list[tuple[int, Any, Any]]:
    """(member, predictor, VecNormalize or None) of each model, or of the contender's fixed policy."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    if cell.contender.policy is not None:
        module, _, name = cell.contender.policy.partition(":")
        factory = getattr(importlib.import_module(module), name)
        return [(0, factory(cell.env.id, env_kwargs, **cell.contender.policy_kwargs), None)]
    algorithm = algorithm_class(cell)
    loaded = []
    for trained in models:
        env = DummyVecEnv([lambda: gym.make(cell.env.id, **env_kwargs)])
        stats = None
        if trained.vec_normalize is not None:
            stats = VecNormalize.load(str(trained.vec_normalize), env)
            stats.training = False
        # with its env: a model with HER's replay buffer cannot be loaded without one (the evaluator plays its own)
        model = algorithm.load(trained.model, env=env, device="cpu")
        loaded.append((spec.seeds.index(trained.seed), model, stats))
    return loaded


def evaluate_cell(cell: Cell, spec: Spec, models: list[TrainedModel]) -> dict[str, pd.DataFrame]:
    """
    Evaluate a cell's trained models (or its fixed policy) with each of the spec's evaluations, each model its own
    run (``member``: its seed's index among the spec's seeds), on the env without the training wrappers.

    :param cell: the cell
    :param spec: its spec
    :param models: its trained models (none for a fixed policy)
    :return: evaluation name → the per-episode table (the evaluator's columns)
    """
    from sb3_robust.evaluation import evaluate_robustness

    tables = {}
    for name, evaluation in spec.evaluations.items():
        env_kwargs = {**cell.env.env_kwargs, **evaluation.env_kwargs}
        frames = []
        for member, predictor, stats in _predictors(cell, spec, models, env_kwargs):
            df = evaluate_robustness(
                {cell.contender.name: predictor},
                cell.env.id,
                env_kwargs=env_kwargs,
                vec_normalize={cell.contender.name: stats} if stats is not None else None,
                **evaluation.arguments,
            )
            df["member"] = member
            frames.append(df)
        tables[name] = pd.concat(frames, ignore_index=True)
    return tables


def dry_run(cell: Cell, spec: Spec) -> None:
    """
    Build a cell's model and train it for one step in a temporary folder, then load it as the evaluation will (or
    build a fixed policy): a hyperparameter value, a wrapper's argument or a recipe that cannot work fails here, in
    seconds, before the study trains anything.

    :param cell: the cell
    :param spec: its spec
    :raises Exception: what the zoo, the algorithm or the loading raised
    """
    import dataclasses
    import tempfile

    one_step = dataclasses.replace(cell, env=dataclasses.replace(cell.env, budget=1))
    with tempfile.TemporaryDirectory(prefix="sb3_robust_dry_run_") as folder:
        models = [] if cell.contender.policy is not None else train_cell(one_step, spec, Path(folder))[0]
        for evaluation in spec.evaluations.values():
            _predictors(one_step, spec, models, {**cell.env.env_kwargs, **evaluation.env_kwargs})


__all__ = [
    "TrainedModel",
    "TrainingFailed",
    "cell_folder",
    "dry_run",
    "evaluate_cell",
    "hyperparameters",
    "learning_curves",
    "pruning_rounds",
    "train_cell",
    "training_key",
]
