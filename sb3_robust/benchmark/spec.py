"""
Study specs of ``sb3-robust benchmark``: a YAML file naming the contenders, the envs, the training seeds, the budget
and the evaluation, read and checked by :func:`load_spec` before anything trains.

A spec::

    name: pendulum_robustness        # the study's name (default: the file's stem)
    envs: [Pendulum-v1]              # ids, or {id: ..., env_kwargs: {...}, budget: N} (a budget of its own)
    seeds: [0, 1, 2]                 # training seeds; each (contender, env, seed) is one cell
    budget: 20000                    # environment steps per training run
    pack_seeds: false                # train a contender's seeds in one process (sb3_robust.MultiSeed)
    checkpoint_freq: 5000            # a retried cell resumes from its last checkpoint (0: starts again)
    contenders:
      - name: ddpg                   # unique; names the cell folders and the report's rows
        algo: ddpg                   # a zoo key (sb3-robust train --algo)
        recipe: null                 # a named recipe (sb3_robust.recipes.RECIPES), under hyperparams
        hyperparams: {learning_starts: 1000, policy_kwargs: "dict(net_arch=[64, 64])"}
        wrappers: []                 # training-env wrappers: paths, or {path: kwargs}
    evaluation:                      # sb3_robust.evaluation.evaluate_robustness, per trained model
      episodes: 20
      seed: 10000                    # the first evaluation episode's seed: never a training seed
      deterministic: true
      params: {body_mass: [0.5, 1.0, 2.0]}
      noise: {probs: [0.0, 0.1], mode: pr, episodes: 10}
      attacks: {kinds: [uniform, fgsm], eps: [0.05], episodes: 10, steps: 10, scale: raw}
      search: {trials: 10, episodes: 3, sampler: auto}
      discount: 1.0                  # the return's γ (the double integrator's cost is discounted)
      batch_size: 1                  # episodes played in lockstep, one predict per step (evaluate_robustness)
      env_kwargs: {}                 # over the env's, for the evaluated env only
      success_threshold: null        # an episode returning at least this is a success (the report's success rate)

``evaluations: {name: {...}, ...}`` gives several evaluations instead of one (``evaluation`` is named ``main``);
``training: {eval_freq: N, eval_episodes: M}`` records learning curves; a contender may be a fixed policy
(``policy: "module:function"``, called with the env id, its keyword arguments and the contender's
``policy_kwargs``, returning an object with SB3's ``predict``), never trained; ``reference: NAME`` divides every run's
nominal return by that contender's (an evaluation's own ``reference`` replaces it for that evaluation).

A contender's hyperparameters are its recipe's (over the zoo config's block of the recipe's ``zoo_block`` env, if
it names one) or, without a recipe, the zoo config's block for the env when ``zoo_configs/<algo>.yml`` has one (as
``sb3-robust train`` uses them); then its own ``hyperparams``, each replacing a key of the earlier. ``n_timesteps``
is the budget.

Every error is one line naming the key and the value (:class:`SpecError`, a ``ValueError``): an unknown key, a
contender twice (also a key written twice in a YAML mapping), an unknown zoo key, recipe or env, no seeds, a budget
below 1, an evaluation axis that the env does not have, an evaluation seed range that holds a training seed.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

#: a contender's or a study's name: it names folders
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
#: the keys of each level of a spec, with their defaults (``...``: required)
TOP_KEYS: dict[str, Any] = {
    "name": None,
    "description": "",
    "envs": ...,
    "seeds": ...,
    "budget": ...,
    "pack_seeds": False,
    "checkpoint_freq": 0,
    "contenders": ...,
    "evaluation": None,
    "evaluations": None,
    "reference": None,
    "training": None,
}
ENV_KEYS: dict[str, Any] = {"id": ..., "env_kwargs": {}, "budget": None}
CONTENDER_KEYS: dict[str, Any] = {
    "name": ...,
    "algo": None,
    "policy": None,
    "recipe": None,
    "hyperparams": {},
    "wrappers": [],
    "policy_kwargs": {},
}
TRAINING_KEYS: dict[str, Any] = {"eval_freq": 0, "eval_episodes": 5}
EVALUATION_KEYS: dict[str, Any] = {
    "episodes": 20,
    "seed": 10_000,
    "deterministic": True,
    "discount": 1.0,
    "batch_size": 1,
    "env_kwargs": {},
    "params": {},
    "noise": None,
    "attacks": None,
    "search": None,
    "success_threshold": None,
    "reference": None,
}
NOISE_KEYS: dict[str, Any] = {"probs": ..., "mode": "pr", "episodes": 10}
ATTACK_KEYS: dict[str, Any] = {"kinds": ..., "eps": ..., "episodes": 10, "steps": 10, "scale": "raw"}
SEARCH_KEYS: dict[str, Any] = {"trials": 30, "episodes": 5, "sampler": "auto"}
#: the zoo's hyperparameters that are not constructor arguments (rl_zoo3's ExperimentManager reads them)
ZOO_KEYS = (
    "n_timesteps",
    "policy",
    "normalize",
    "normalize_kwargs",
    "n_envs",
    "env_wrapper",
    "vec_env_wrapper",
    "frame_stack",
    "callback",
    "noise_type",
    "noise_std",
    "monitor_kwargs",
    "env_kwargs",
)


class SpecError(ValueError):
    """A study spec that cannot run: the message is one line naming the key and the value."""


@dataclass(frozen=True)
class EnvSpec:
    """
    One env of a study.

    :param id: the Gymnasium id
    :param env_kwargs: ``gym.make`` keyword arguments, for training and evaluation
    :param budget: environment steps per training run on this env
    """

    id: str
    env_kwargs: dict[str, Any]
    budget: int

    @property
    def folder(self) -> str:
        """The env as a folder name (``/`` replaced by ``-``, as rl_zoo3 names its files)."""
        return self.id.replace("/", "-")


@dataclass(frozen=True)
class ContenderSpec:
    """
    One contender of a study.

    :param name: its name in folders and the report
    :param algo: the zoo key (``""`` for a ``policy``)
    :param recipe: the named recipe its hyperparameters start from, if any
    :param hyperparams: its own hyperparameters (zoo-config syntax)
    :param wrappers: training-env wrappers (the zoo's ``env_wrapper``)
    :param policy: a factory ``"module:function"`` of a fixed policy, ``function(env_id, env_kwargs)`` returning an
        object with SB3's ``predict`` (e.g. an oracle): evaluated beside the trained models, never trained
    :param policy_kwargs: more keyword arguments of the policy factory (e.g. a game's α)
    """

    name: str
    algo: str
    recipe: str | None
    hyperparams: dict[str, Any]
    wrappers: list[Any]
    policy: str | None = None
    policy_kwargs: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class EvaluationSpec:
    """
    One evaluation of every trained model: the arguments of :func:`~sb3_robust.evaluation.evaluate_robustness`.

    :param name: its name (a spec's single ``evaluation`` is ``"main"``)
    :param arguments: its keyword arguments (``params``, ``n_episodes``, ``seed``, ...)
    :param env_kwargs: ``gym.make`` keyword arguments of the evaluated env, over the env's own
    :param success_threshold: the return at and above which an episode is a success (the report's success rate;
        None: none)
    :param reference: the contender this evaluation's nominal returns are divided by, over the spec's ``reference``
        (e.g. a game's own optimum for an evaluation against its adversary)
    """

    name: str
    arguments: dict[str, Any]
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    success_threshold: float | None = None
    reference: str | None = None

    @property
    def seed_range(self) -> range:
        """The seeds of the evaluation episodes (episode ``i`` is reset with ``seed + i``)."""
        counts = [self.arguments[key] for key in ("n_episodes", "noise_n_episodes", "attack_n_episodes")]
        if self.arguments["worst_case_search"]:
            counts.append(self.arguments["search_episodes"])
        return range(self.arguments["seed"], self.arguments["seed"] + max(counts))


@dataclass(frozen=True)
class Cell:
    """
    One trial of a study: a contender trained on an env with one seed (or, packed, with all of them).

    :param contender: the contender
    :param env: the env
    :param seeds: its training seeds
    """

    contender: ContenderSpec
    env: EnvSpec
    seeds: tuple[int, ...]

    @property
    def id(self) -> str:
        """The cell's name, the value of the study's grid parameter ``cell`` (a fixed policy's ends in ``policy``)."""
        return f"{self.contender.name}:{self.env.id}:{'-'.join(map(str, self.seeds)) or 'policy'}"


@dataclass(frozen=True)
class Spec:
    """
    A checked study spec (:func:`load_spec`).

    :param name: the study's name
    :param description: a line on what it measures
    :param envs: the envs
    :param contenders: the contenders
    :param seeds: the training seeds
    :param pack_seeds: train a contender's seeds in one process
    :param checkpoint_freq: steps between checkpoints (0: none)
    :param evaluations: the evaluations, by name
    :param data: the spec with every default filled in (what the hash covers)
    :param path: the file it was read from
    :param reference: the contender each one's nominal return is divided by (``ratio_to_reference`` in the report)
    :param eval_freq: steps between the learning-curve evaluations during training (0: none)
    :param eval_episodes: episodes of each of them
    """

    name: str
    description: str
    envs: list[EnvSpec]
    contenders: list[ContenderSpec]
    seeds: tuple[int, ...]
    pack_seeds: bool
    checkpoint_freq: int
    evaluations: dict[str, EvaluationSpec]
    data: dict[str, Any] = field(repr=False)
    path: Path | None = None
    reference: str | None = None
    eval_freq: int = 0
    eval_episodes: int = 5

    @property
    def hash(self) -> str:
        """SHA-256 of the spec with its defaults filled in: comments and layout do not change it."""
        return hashlib.sha256(json.dumps(self.data, sort_keys=True, default=str).encode()).hexdigest()

    @property
    def study_name(self) -> str:
        """The optuna study of this spec: its name and the start of its hash (a changed spec is a new study)."""
        return f"benchmark_{self.name}_{self.hash[:10]}"

    def cells(self) -> list[Cell]:
        """
        Every (contender, env, seed) of the study; one cell per contender and env when seeds are packed, and for
        a fixed policy (it has no seed).
        """
        groups = [self.seeds] if self.pack_seeds else [(seed,) for seed in self.seeds]
        return [
            Cell(c, e, seeds)
            for c in self.contenders
            for e in self.envs
            for seeds in ([()] if c.policy is not None else groups)
        ]

    def cell(self, cell_id: str) -> Cell:
        """
        The cell of a grid value.

        :param cell_id: :attr:`Cell.id`
        :return: the cell
        :raises KeyError: for a value that is not one of this spec's cells
        """
        for cell in self.cells():
            if cell.id == cell_id:
                return cell
        raise KeyError(cell_id)


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key written twice in one mapping (PyYAML keeps the last one silently)."""


def _mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)  # type: ignore[no-untyped-call]
        if key in seen:
            raise SpecError(f"the key {key!r} is written twice (line {key_node.start_mark.line + 1})")
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def _fields(where: str, value: Any, keys: Mapping[str, Any]) -> dict[str, Any]:
    """``value``'s keys, each known, the required ones present, the defaults filled in."""
    if not isinstance(value, Mapping):
        raise SpecError(f"{where} must be a mapping, got {value!r}")
    unknown = [key for key in value if key not in keys]
    if unknown:
        raise SpecError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(keys)})")
    missing = [key for key, default in keys.items() if default is ... and key not in value]
    if missing:
        raise SpecError(f"{where}: the key {missing[0]!r} is required")
    return {key: value.get(key, default) for key, default in keys.items()}


def _check(where: str, function: Any, *args: Any, **kwargs: Any) -> Any:
    """A check of :mod:`sb3_robust.common.checks` whose error becomes a :class:`SpecError` naming ``where``."""
    try:
        return function(where, *args, **kwargs)
    except (TypeError, ValueError) as error:
        message = str(error)
        raise SpecError(message if message.startswith(where) else f"{where}: {message}") from None


def _name(where: str, value: Any) -> str:
    from sb3_robust.common.checks import check_str

    name = _check(where, check_str, value)
    if not NAME_PATTERN.match(name):
        raise SpecError(f"{where} must be letters, digits, '_', '.' or '-' (it names folders), got {name!r}")
    return str(name)


def _budget(where: str, value: Any) -> int:
    from sb3_robust.common.checks import check_int

    if isinstance(value, float) and value.is_integer():
        value = int(value)  # YAML's !!float 2e5, as the zoo configs write budgets
    return int(_check(where, check_int, value, low=1))


def _envs(values: Any, budget: int) -> list[EnvSpec]:
    import gymnasium as gym

    import sb3_robust  # noqa: F401  (registers the package's envs)
    from sb3_robust.common.checks import check_mapping

    if isinstance(values, (str, Mapping)) or not isinstance(values, Sequence) or not values:
        raise SpecError(f"envs must be a non-empty list of env ids or {{id: ...}} mappings, got {values!r}")
    envs = []
    for index, value in enumerate(values):
        where = f"envs[{index}]"
        entry = _fields(where, {"id": value} if isinstance(value, str) else value, ENV_KEYS)
        env_id = _check(f"{where}.id", _str, entry["id"])
        if env_id.startswith("Fetch"):
            import gymnasium_robotics  # noqa: F401  (registers the Fetch tasks)
        try:
            gym.spec(env_id)
        except gym.error.Error as error:
            raise SpecError(f"{where}.id: unknown env {env_id!r} ({str(error).splitlines()[0]})") from None
        env_kwargs = _check(f"{where}.env_kwargs", check_mapping, entry["env_kwargs"])
        own = entry["budget"]
        envs.append(EnvSpec(env_id, env_kwargs, budget if own is None else _budget(f"{where}.budget", own)))
    ids = [env.id for env in envs]
    twice = next((env_id for env_id in ids if ids.count(env_id) > 1), None)
    if twice is not None:
        raise SpecError(f"envs: {twice!r} is listed twice")
    return envs


def _str(where: str, value: Any) -> str:
    from sb3_robust.common.checks import check_str

    return str(check_str(where, value))


def _contenders(values: Any, pack_seeds: bool) -> list[ContenderSpec]:
    from sb3_robust.zoo import register_zoo

    register_zoo()
    if isinstance(values, (str, Mapping)) or not isinstance(values, Sequence) or not values:
        raise SpecError(f"contenders must be a non-empty list of {{name: ..., algo: ...}} mappings, got {values!r}")
    contenders: list[ContenderSpec] = []
    for index, value in enumerate(values):
        where = f"contenders[{index}]"
        entry = _fields(where, value, CONTENDER_KEYS)
        name = _name(f"{where}.name", entry["name"])
        if any(other.name == name for other in contenders):
            raise SpecError(f"{where}.name: two contenders are named {name!r}")
        if entry["policy"] is not None:
            contenders.append(_policy_contender(where, name, entry))
        else:
            contenders.append(_trained_contender(where, name, entry, pack_seeds))
    return contenders


def _trained_contender(where: str, name: str, entry: dict[str, Any], pack_seeds: bool) -> ContenderSpec:
    """A contender to train: its zoo key, recipe, hyperparameters and wrappers exist."""
    from rl_zoo3.utils import ALGOS

    from sb3_robust.recipes import RECIPES

    algo, recipe = entry["algo"], entry["recipe"]
    if algo is None:
        raise SpecError(f"{where}: give algo (a zoo key to train) or policy (a fixed policy's factory)")
    if entry["policy_kwargs"]:
        raise SpecError(f"{where}.policy_kwargs: the keyword arguments of a fixed policy's factory; {name!r} is trained")
    if algo not in ALGOS:
        raise SpecError(f"{where}.algo: unknown zoo key {algo!r} (choose from {', '.join(sorted(ALGOS))})")
    if recipe is not None:
        if recipe not in RECIPES:
            raise SpecError(f"{where}.recipe: unknown recipe {recipe!r} (choose from {', '.join(sorted(RECIPES))})")
        if RECIPES[recipe]["algo"] != algo:
            raise SpecError(f"{where}.recipe: {recipe!r} is a recipe of {RECIPES[recipe]['algo']!r}, not of {algo!r}")
    hyperparams = entry["hyperparams"]
    if not isinstance(hyperparams, Mapping):
        raise SpecError(f"{where}.hyperparams must be a mapping, got {hyperparams!r}")
    _check_hyperparams(f"{where}.hyperparams", ALGOS[algo], dict(hyperparams))
    wrappers = entry["wrappers"]
    if not isinstance(wrappers, list) or not all(_is_wrapper(wrapper) for wrapper in wrappers):
        raise SpecError(f"{where}.wrappers must be a list of wrapper paths or {{path: kwargs}} mappings, got {wrappers!r}")
    if "env_wrapper" in hyperparams and wrappers:
        raise SpecError(f"{where}: give the training-env wrappers once, in wrappers or in hyperparams.env_wrapper")
    for wrapper in wrappers:
        _import_path(f"{where}.wrappers", next(iter(wrapper)) if isinstance(wrapper, Mapping) else wrapper)
    if pack_seeds:
        from sb3_robust.multiseed.multiseed import UPDATES

        if ALGOS[algo] not in UPDATES or (recipe is not None and "class" in RECIPES[recipe]):
            names = ", ".join(sorted(cls.__name__ for cls in UPDATES))
            raise SpecError(f"{where}.algo: pack_seeds trains {names} only, not {ALGOS[algo].__name__} ({algo!r})")
    return ContenderSpec(name, algo, recipe, dict(hyperparams), list(wrappers))


def _policy_contender(where: str, name: str, entry: dict[str, Any]) -> ContenderSpec:
    """A fixed policy: its factory imports, and it has nothing to train."""
    policy = entry["policy"]
    given = [key for key in ("algo", "recipe") if entry[key] is not None]
    given += [key for key in ("hyperparams", "wrappers") if entry[key]]
    policy_kwargs = entry["policy_kwargs"]
    if not isinstance(policy_kwargs, Mapping):
        raise SpecError(f"{where}.policy_kwargs must be a mapping of keyword arguments, got {policy_kwargs!r}")
    if given:
        raise SpecError(f"{where}: a policy is not trained: {given[0]!r} does not apply to it")
    if not isinstance(policy, str) or ":" not in policy:
        raise SpecError(f"{where}.policy must be 'module:function', got {policy!r}")
    _import_path(f"{where}.policy", policy.replace(":", "."), "policy factory")
    return ContenderSpec(name, "", None, {}, [], policy, dict(policy_kwargs))


def _check_hyperparams(where: str, algorithm: type, hyperparams: dict[str, Any]) -> None:
    """Each key is a constructor argument of ``algorithm`` or a key the zoo reads itself."""
    import inspect

    parameters = inspect.signature(algorithm).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return
    for key in hyperparams:
        if key not in parameters and key not in ZOO_KEYS:
            raise SpecError(f"{where}: unknown key {key!r} ({algorithm.__name__} has no argument {key!r})")
    if "n_timesteps" in hyperparams:
        raise SpecError(f"{where}: n_timesteps is the spec's budget; set budget instead")


def _is_wrapper(value: Any) -> bool:
    return isinstance(value, str) or (isinstance(value, Mapping) and len(value) == 1 and isinstance(next(iter(value)), str))


def _import_path(where: str, path: str, what: str = "wrapper") -> None:
    import importlib

    module, _, name = path.rpartition(".")
    try:
        getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        example = "sb3_robust.wrappers.MassShiftWrapper" if what == "wrapper" else "module:function"
        raise SpecError(f"{where}: no {what} {path!r} (such as {example})") from None


def _evaluations(entry: Mapping[str, Any], envs: Sequence[EnvSpec], seeds: Sequence[int]) -> dict[str, EvaluationSpec]:
    """``evaluation`` (one, named ``main``) or ``evaluations`` (several, by name)."""
    if entry["evaluation"] is not None and entry["evaluations"] is not None:
        raise SpecError("give evaluation (one) or evaluations (several, by name), not both")
    if entry["evaluations"] is None:
        return {"main": _evaluation("evaluation", "main", entry["evaluation"], envs, seeds)}
    named = entry["evaluations"]
    if not isinstance(named, Mapping) or not named:
        raise SpecError(f"evaluations must be a non-empty mapping of name -> evaluation, got {named!r}")
    return {
        _name("evaluations", name): _evaluation(f"evaluations.{name}", name, value, envs, seeds)
        for name, value in named.items()
    }


def _evaluation(where: str, name: str, value: Any, envs: Sequence[EnvSpec], seeds: Sequence[int]) -> EvaluationSpec:
    from sb3_robust.common.checks import (
        check_bool,
        check_choice,
        check_float,
        check_float_sequence,
        check_int,
        check_mapping,
        check_str_sequence,
    )
    from sb3_robust.evaluation.episodes import NOISE_MODES, make_plan, parse_axis
    from sb3_robust.evaluation.grid import ATTACK_SCALES, EPS_RANGE, FACTOR_RANGE, OBS_ATTACKS, SEARCH_SAMPLERS

    entry = _fields(where, value if value is not None else {}, EVALUATION_KEYS)
    arguments: dict[str, Any] = {
        "n_episodes": _check(f"{where}.episodes", check_int, entry["episodes"], low=1),
        "seed": _check(f"{where}.seed", check_int, entry["seed"], low=0),
        "deterministic": _check(f"{where}.deterministic", check_bool, entry["deterministic"]),
        "discount": _check(f"{where}.discount", check_float, entry["discount"], 0.0, 1.0, low_open=True),
    }
    batch_size = _check(f"{where}.batch_size", check_int, entry["batch_size"], low=1)
    if batch_size != 1:  # the default stays out of the filled spec: a spec without the key keeps its hash (its study)
        arguments["batch_size"] = batch_size
    env_kwargs = _check(f"{where}.env_kwargs", check_mapping, entry["env_kwargs"])
    params = entry["params"]
    if not isinstance(params, Mapping):
        raise SpecError(f"{where}.params must be a mapping of axis -> factors, got {params!r}")
    arguments["params"] = {
        axis: list(
            _check(f"{where}.params[{axis!r}]", check_float_sequence, factors, *FACTOR_RANGE, allow_scalar=True, unique=True)
        )
        for axis, factors in params.items()
    }
    noise = _fields(f"{where}.noise", entry["noise"], NOISE_KEYS) if entry["noise"] is not None else None
    if noise is not None:
        arguments["noise_probs"] = list(_check(f"{where}.noise.probs", check_float_sequence, noise["probs"], 0.0, 1.0))
        arguments["noise_mode"] = _check(f"{where}.noise.mode", check_choice, noise["mode"], NOISE_MODES)
    arguments["noise_n_episodes"] = _check(
        f"{where}.noise.episodes", check_int, noise["episodes"] if noise else NOISE_KEYS["episodes"], low=1
    )
    attacks = _fields(f"{where}.attacks", entry["attacks"], ATTACK_KEYS) if entry["attacks"] is not None else None
    if attacks is not None:
        kinds = _check(f"{where}.attacks.kinds", check_str_sequence, attacks["kinds"])
        for kind in kinds:
            _check(f"{where}.attacks.kinds", check_choice, kind, (*OBS_ATTACKS, "random"))
        arguments["obs_attacks"] = list(kinds)
        arguments["eps"] = list(_check(f"{where}.attacks.eps", check_float_sequence, attacks["eps"], *EPS_RANGE))
        arguments["attack_steps"] = _check(f"{where}.attacks.steps", check_int, attacks["steps"], low=1)
        arguments["attack_scale"] = _check(f"{where}.attacks.scale", check_choice, attacks["scale"], ATTACK_SCALES)
    arguments["attack_n_episodes"] = _check(
        f"{where}.attacks.episodes", check_int, attacks["episodes"] if attacks else ATTACK_KEYS["episodes"], low=1
    )
    search = entry["search"]
    if search is not None and search is not False:
        search = _fields(f"{where}.search", {} if search is True else search, SEARCH_KEYS)
        arguments["worst_case_search"] = True
        arguments["search_trials"] = _check(f"{where}.search.trials", check_int, search["trials"], low=1)
        arguments["search_episodes"] = _check(f"{where}.search.episodes", check_int, search["episodes"], low=1)
        arguments["search_sampler"] = _check(f"{where}.search.sampler", check_choice, search["sampler"], SEARCH_SAMPLERS)
        if not arguments["params"]:
            raise SpecError(f"{where}.search: the worst-case search needs a box (evaluation.params with two values)")
    else:
        arguments["worst_case_search"] = False
    threshold = entry["success_threshold"]
    if threshold is not None:
        threshold = _check(f"{where}.success_threshold", check_float, threshold)
    reference = entry["reference"]
    if reference is not None and not isinstance(reference, str):
        raise SpecError(f"{where}.reference must be a contender's name, got {reference!r}")
    evaluation = EvaluationSpec(name, arguments, env_kwargs, threshold, reference)
    overlap = sorted(set(seeds) & set(evaluation.seed_range))
    if overlap:
        span = evaluation.seed_range
        raise SpecError(
            f"{where}.seed: the evaluation episodes' seeds {span.start}..{span.stop - 1} hold the training seed "
            f"{overlap[0]}; move evaluation.seed past the training seeds"
        )
    axes = []
    for name in arguments["params"]:
        try:
            axes.append(parse_axis(name))
        except (TypeError, ValueError) as error:
            raise SpecError(f"{where}.params: {error}") from None
    for env in envs:
        try:
            make_plan(
                env.id, {**env.env_kwargs, **env_kwargs}, axes
            )  # makes the env once: an axis it does not have is refused here
        except (TypeError, ValueError) as error:
            raise SpecError(f"{where}.params on {env.id}: {str(error).splitlines()[0]}") from None
    return evaluation


def parse_spec(data: Any, path: Path | None = None) -> Spec:
    """
    Check a spec given as data (the parsed YAML).

    :param data: the spec
    :param path: the file it came from (its stem is the default name)
    :return: the spec
    :raises SpecError: for the first thing wrong in it, in one line
    """
    from sb3_robust.common.checks import check_bool, check_int, check_int_sequence

    entry = _fields("the spec", data, TOP_KEYS)
    name = _name("name", entry["name"] if entry["name"] is not None else (path.stem if path else None))
    description = entry["description"]
    if not isinstance(description, str):
        raise SpecError(f"description must be a string, got {description!r}")
    seeds = _check("seeds", check_int_sequence, entry["seeds"], low=0, high=2**32 - 1, unique=True)
    budget = _budget("budget", entry["budget"])
    pack_seeds = _check("pack_seeds", check_bool, entry["pack_seeds"])
    checkpoint_freq = _check("checkpoint_freq", check_int, entry["checkpoint_freq"], low=0)
    envs = _envs(entry["envs"], budget)
    contenders = _contenders(entry["contenders"], pack_seeds)
    evaluations = _evaluations(entry, envs, seeds)
    reference = entry["reference"]
    names = [c.name for c in contenders]
    references = [("reference", reference)] + [(f"evaluations.{k}.reference", e.reference) for k, e in evaluations.items()]
    for where, name_ in references:
        if name_ is not None and name_ not in names:
            raise SpecError(f"{where}: {name_!r} is not a contender (the contenders: {', '.join(names)})")
    training = _fields("training", entry["training"] if entry["training"] is not None else {}, TRAINING_KEYS)
    eval_freq = _check("training.eval_freq", check_int, training["eval_freq"], low=0)
    eval_episodes = _check("training.eval_episodes", check_int, training["eval_episodes"], low=1)
    if eval_freq and pack_seeds:
        raise SpecError("training.eval_freq: the learning curves need one seed per process (pack_seeds: false)")
    filled = {
        "name": name,
        "description": description,
        "envs": [{"id": e.id, "env_kwargs": e.env_kwargs, "budget": e.budget} for e in envs],
        "seeds": list(seeds),
        "pack_seeds": pack_seeds,
        "checkpoint_freq": checkpoint_freq,
        "contenders": [
            {
                "name": c.name,
                "algo": c.algo,
                "recipe": c.recipe,
                "hyperparams": c.hyperparams,
                "wrappers": c.wrappers,
                "policy": c.policy,
                **({"policy_kwargs": c.policy_kwargs} if c.policy_kwargs else {}),  # the hash of older specs stays
            }
            for c in contenders
        ],
        "evaluations": {key: {**e.arguments, "env_kwargs": e.env_kwargs} for key, e in evaluations.items()},
        "reference": reference,
        "training": {"eval_freq": eval_freq, "eval_episodes": eval_episodes},
    }
    return Spec(
        name,
        description,
        envs,
        contenders,
        tuple(seeds),
        pack_seeds,
        checkpoint_freq,
        evaluations,
        filled,
        path,
        reference,
        eval_freq,
        eval_episodes,
    )


def load_spec(path: str | Path) -> Spec:
    """
    Read and check a spec file.

    :param path: the YAML file
    :return: the spec
    :raises SpecError: for a file that is missing or not YAML, and for anything :func:`parse_spec` refuses
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise SpecError(f"cannot read the spec {str(path)!r}: {error.strerror or error}") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise SpecError(f"the spec {str(path)!r} is not YAML{where}: {getattr(error, 'problem', error)}") from None
    return parse_spec(data, path)


__all__ = ["Cell", "ContenderSpec", "EnvSpec", "EvaluationSpec", "Spec", "SpecError", "load_spec", "parse_spec"]
