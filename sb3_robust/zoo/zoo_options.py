"""
rl_zoo3's ``train`` and ``enjoy`` options, recorded, so that ``sb3-robust train --help`` (``tune``, ``enjoy``)
answers at once: rl_zoo3's scripts build their parsers only after importing torch, SB3 and optuna (seconds).

The record serves ``--help`` alone, and only with the rl_zoo3 it was recorded from (:data:`RECORDED_VERSION`, read
from the package metadata, without importing rl_zoo3): with another version the help comes from rl_zoo3's own
parser, which always parses a run's arguments. ``tests/test_cli.py`` checks that the help built from the record is
the one rl_zoo3's parser prints; ``python -m sb3_robust.zoo.zoo_options`` prints a new record for this file.
"""

from __future__ import annotations

import argparse
import pprint
import types
from importlib import metadata
from typing import Any

#: the rl_zoo3 version the options below were recorded from
RECORDED_VERSION = "2.9.2"

#: stands for ``list(rl_zoo3.utils.ALGOS)`` (``--algo``'s choices), which holds the algorithms registered
ALGOS_CHOICES = "<ALGOS>"

#: the types the record names (other types are left out: the help does not show them)
_TYPES: dict[str, type] = {"int": int, "float": float, "str": str, "bool": bool}

Option = tuple[tuple[str, ...], dict[str, Any]]


def installed_version() -> str | None:
    """
    The installed rl_zoo3's version, from its metadata (rl_zoo3 is not imported).

    :return: the version, ``None`` when rl_zoo3 is not installed
    """
    try:
        return metadata.version("rl_zoo3")
    except metadata.PackageNotFoundError:
        return None


def record_available() -> bool:
    """Whether the record below matches the installed rl_zoo3 (then ``--help`` is built from it)."""
    return installed_version() == RECORDED_VERSION


class _Recorded(Exception):
    """Raised by the recording parser where the script would parse its arguments."""


def record_options(script: str) -> list[Option]:
    """
    Record the options that rl_zoo3's ``train()`` or ``enjoy()`` adds to its parser (imports rl_zoo3: slow).

    The script runs until it parses its arguments, with a parser that records each ``add_argument`` call
    (the same substitution of ``argparse`` in the script's namespace as :func:`sb3_robust.zoo.cli._our_parser`).

    :param script: ``"train"`` or ``"enjoy"``
    :return: ``(flags, settings)`` per option, in order; a type is named, ``--algo``'s choices are
        :data:`ALGOS_CHOICES`, an action class (rl_zoo3's ``StoreDict``) is named by its class
    """
    import importlib

    import rl_zoo3.utils

    module = importlib.import_module(f"rl_zoo3.{script}")
    algos = list(rl_zoo3.utils.ALGOS)
    options: list[Option] = []

    class Recorder:
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            pass

        def add_argument(self, *flags: str, **settings: Any) -> None:
            kept = dict(settings)
            if "type" in kept:
                kept["type"] = kept["type"].__name__
                if kept["type"] not in _TYPES:
                    del kept["type"]
            if isinstance(kept.get("action"), type):
                kept["action"] = kept["action"].__name__
            if kept.get("choices") is not None and list(kept["choices"]) == algos:
                kept["choices"] = ALGOS_CHOICES
            options.append((tuple(flags), kept))

        def parse_args(self, *args: Any, **kwargs: Any) -> None:
            raise _Recorded

    namespace = vars(module)
    original = namespace["argparse"]
    namespace["argparse"] = types.SimpleNamespace(**{**vars(argparse), "ArgumentParser": Recorder})
    try:
        namespace[script]()
    except _Recorded:
        pass
    finally:
        namespace["argparse"] = original
    return options


def zoo_algos() -> list[str]:
    """rl_zoo3's own algorithm names (``rl_zoo3.utils.ALGOS`` before ours are added; imports rl_zoo3: slow)."""
    import rl_zoo3.utils

    from sb3_robust.zoo import ALGO_CLASSES

    return [name for name in rl_zoo3.utils.ALGOS if name not in ALGO_CLASSES]


def algo_choices() -> list[str]:
    """``--algo``'s choices once our algorithms are registered: rl_zoo3's, then ours (``dict.update``'s order)."""
    from sb3_robust.zoo import ALGO_CLASSES

    return [*ZOO_ALGOS, *(name for name in ALGO_CLASSES if name not in ZOO_ALGOS)]


def add_recorded_options(parser: argparse.ArgumentParser, script: str) -> None:
    """
    Add the recorded options of ``script`` to ``parser``, for its ``--help``.

    :param parser: the parser (ours, see :func:`sb3_robust.zoo.cli._zoo_parser`)
    :param script: ``"train"`` or ``"enjoy"``
    """
    for flags, recorded in OPTIONS[script]:
        settings = dict(recorded)
        if settings.get("choices") == ALGOS_CHOICES:
            settings["choices"] = algo_choices()
        if "type" in settings:
            settings["type"] = _TYPES[settings["type"]]
        if settings.get("action") == "StoreDict":
            del settings["action"]  # rl_zoo3's StoreDict stores KEY:VALUE items: the help shows them the same
        parser.add_argument(*flags, **settings)


def _print_record() -> None:
    """Print a new record (the assignments of :data:`ZOO_ALGOS` and :data:`OPTIONS`) for the installed rl_zoo3."""
    import rl_zoo3

    print(f"RECORDED_VERSION = {rl_zoo3.__version__!r}")
    print(f"ZOO_ALGOS: list[str] = {pprint.pformat(zoo_algos(), width=120, compact=True)}")
    options = {script: record_options(script) for script in ("train", "enjoy")}
    print(f"OPTIONS: dict[str, list[Option]] = {pprint.pformat(options, width=120, sort_dicts=False)}")


# ---------------------------------------------------------------------------- the record (rl_zoo3 2.9.2)
# fmt: off
ZOO_ALGOS: list[str] = ['a2c', 'ddpg', 'dqn', 'ppo', 'sac', 'td3', 'ars', 'crossq', 'qrdqn', 'tqc', 'trpo', 'ppo_lstm']
OPTIONS: dict[str, list[Option]] = {'train': [(('--algo',),
            {'help': 'RL Algorithm', 'default': 'ppo', 'type': 'str', 'required': False, 'choices': '<ALGOS>'}),
           (('--env',), {'type': 'str', 'default': 'CartPole-v1', 'help': 'environment ID'}),
           (('-tb', '--tensorboard-log'), {'help': 'Tensorboard log dir', 'default': '', 'type': 'str'}),
           (('-i', '--trained-agent'),
            {'help': 'Path to a pretrained agent to continue training', 'default': '', 'type': 'str'}),
           (('--truncate-last-trajectory',),
            {'help': 'When using HER with online sampling the last trajectory in the replay buffer will be truncated '
                     'after reloading the replay buffer.',
             'default': True,
             'type': 'bool'}),
           (('-n', '--n-timesteps'), {'help': 'Overwrite the number of timesteps', 'default': -1, 'type': 'int'}),
           (('--num-threads',),
            {'help': 'Number of threads for PyTorch (-1 to use default)', 'default': -1, 'type': 'int'}),
           (('--log-interval',),
            {'help': 'Override log interval (default: -1, no change, -2: no logging useful when using custom logging '
                     'freq)',
             'default': -1,
             'type': 'int'}),
           (('--eval-freq',),
            {'help': 'Evaluate the agent every n steps (if negative, no evaluation). During hyperparameter '
                     'optimization n-evaluations is used instead',
             'default': 25000,
             'type': 'int'}),
           (('--optimization-log-path',),
            {'help': 'Path to save the evaluation log and optimal policy for each hyperparameter tried during '
                     'optimization. Disabled if no argument is passed.',
             'type': 'str'}),
           (('--eval-episodes',), {'help': 'Number of episodes to use for evaluation', 'default': 5, 'type': 'int'}),
           (('--n-eval-envs',), {'help': 'Number of environments for evaluation', 'default': 1, 'type': 'int'}),
           (('--save-freq',),
            {'help': 'Save the model every n steps (if negative, no checkpoint)', 'default': -1, 'type': 'int'}),
           (('--save-replay-buffer',),
            {'help': 'Save the replay buffer too (when applicable)', 'action': 'store_true', 'default': False}),
           (('-f', '--log-folder'), {'help': 'Log folder', 'type': 'str', 'default': 'logs'}),
           (('--seed',), {'help': 'Random generator seed', 'type': 'int', 'default': -1}),
           (('--vec-env',),
            {'help': 'VecEnv type', 'type': 'str', 'default': 'dummy', 'choices': ['dummy', 'subproc']}),
           (('--device',), {'help': 'PyTorch device to be use (ex: cpu, cuda...)', 'default': 'auto', 'type': 'str'}),
           (('--n-trials',),
            {'help': 'Number of trials for optimizing hyperparameters. This applies to each optimization runner, not '
                     'the entire optimization process.',
             'type': 'int',
             'default': 500}),
           (('--max-total-trials',),
            {'help': 'Number of (potentially pruned) trials for optimizing hyperparameters. This applies to the entire '
                     'optimization process and takes precedence over --n-trials if set.',
             'type': 'int',
             'default': None}),
           (('-optimize', '--optimize-hyperparameters'),
            {'action': 'store_true', 'default': False, 'help': 'Run hyperparameters search'}),
           (('--no-optim-plots',),
            {'action': 'store_true', 'default': False, 'help': 'Disable hyperparameter optimization plots'}),
           (('--n-jobs',),
            {'help': 'Number of parallel jobs when optimizing hyperparameters', 'type': 'int', 'default': 1}),
           (('--sampler',),
            {'help': 'Sampler to use when optimizing hyperparameters',
             'type': 'str',
             'default': 'tpe',
             'choices': ['random', 'tpe', 'auto']}),
           (('--pruner',),
            {'help': 'Pruner to use when optimizing hyperparameters',
             'type': 'str',
             'default': 'median',
             'choices': ['halving', 'median', 'none']}),
           (('--n-startup-trials',),
            {'help': 'Number of trials before using optuna sampler', 'type': 'int', 'default': 10}),
           (('--n-evaluations',),
            {'help': 'Training policies are evaluated every n-timesteps // n-evaluations steps when doing '
                     'hyperparameter optimization.Default is 1 evaluation per 100k timesteps.',
             'type': 'int',
             'default': None}),
           (('--storage',),
            {'help': 'Database storage path if distributed optimization should be used',
             'type': 'str',
             'default': None}),
           (('--study-name',), {'help': 'Study name for distributed optimization', 'type': 'str', 'default': None}),
           (('--trial-id',), {'help': 'Trial id to load for a Optuna storage.', 'type': 'int'}),
           (('--verbose',), {'help': 'Verbose mode (0: no output, 1: INFO)', 'default': 1, 'type': 'int'}),
           (('--gym-packages',),
            {'type': 'str',
             'nargs': '+',
             'default': [],
             'help': 'Additional external Gym environment package modules to import'}),
           (('--env-kwargs',),
            {'type': 'str',
             'nargs': '+',
             'action': 'StoreDict',
             'help': 'Optional keyword argument to pass to the env constructor'}),
           (('--eval-env-kwargs',),
            {'type': 'str',
             'nargs': '+',
             'action': 'StoreDict',
             'help': 'Optional keyword argument to pass to the env constructor for evaluation'}),
           (('-params', '--hyperparams'),
            {'type': 'str',
             'nargs': '+',
             'action': 'StoreDict',
             'help': 'Overwrite hyperparameter (e.g. learning_rate:0.01 train_freq:10)'}),
           (('-conf', '--conf-file'),
            {'type': 'str',
             'default': None,
             'help': 'Custom yaml file or python package from which the hyperparameters will be loaded.We expect that '
                     "python packages contain a dictionary called 'hyperparams' which contains a key for each "
                     'environment.'}),
           (('-uuid', '--uuid'),
            {'action': 'store_true', 'default': False, 'help': 'Ensure that the run has a unique ID'}),
           (('--track',),
            {'action': 'store_true',
             'default': False,
             'help': 'if toggled, this experiment will be tracked with Weights and Biases'}),
           (('--wandb-project-name',), {'type': 'str', 'default': 'sb3', 'help': "the wandb's project name"}),
           (('--wandb-entity',), {'type': 'str', 'default': None, 'help': "the entity (team) of wandb's project"}),
           (('--wandb-group',), {'type': 'str', 'default': None, 'help': "the wandb's group name"}),
           (('-P', '--progress'),
            {'action': 'store_true',
             'default': False,
             'help': 'if toggled, display a progress bar using tqdm and rich'}),
           (('-tags', '--wandb-tags'),
            {'type': 'str', 'default': [], 'nargs': '+', 'help': 'Tags for wandb run, e.g.: -tags optimized pr-123'})],
 'enjoy': [(('--env',), {'help': 'environment ID', 'default': 'CartPole-v1'}),
           (('-f', '--folder'), {'help': 'Log folder', 'type': 'str', 'default': 'rl-trained-agents'}),
           (('--algo',),
            {'help': 'RL Algorithm', 'default': 'ppo', 'type': 'str', 'required': False, 'choices': '<ALGOS>'}),
           (('-n', '--n-timesteps'), {'help': 'number of timesteps', 'default': 1000, 'type': 'int'}),
           (('--num-threads',),
            {'help': 'Number of threads for PyTorch (-1 to use default)', 'default': -1, 'type': 'int'}),
           (('--n-envs',), {'help': 'number of environments', 'default': 1, 'type': 'int'}),
           (('--exp-id',),
            {'help': 'Experiment ID (default: 0: latest, -1: no exp folder)', 'default': 0, 'type': 'int'}),
           (('--verbose',), {'help': 'Verbose mode (0: no output, 1: INFO)', 'default': 1, 'type': 'int'}),
           (('--no-render',),
            {'action': 'store_true', 'default': False, 'help': 'Do not render the environment (useful for tests)'}),
           (('--deterministic',), {'action': 'store_true', 'default': False, 'help': 'Use deterministic actions'}),
           (('--device',), {'help': 'PyTorch device to be use (ex: cpu, cuda...)', 'default': 'auto', 'type': 'str'}),
           (('--load-best',),
            {'action': 'store_true', 'default': False, 'help': 'Load best model instead of last model if available'}),
           (('--load-checkpoint',),
            {'type': 'int',
             'help': 'Load checkpoint instead of last model if available, you must pass the number of timesteps '
                     'corresponding to it'}),
           (('--load-last-checkpoint',),
            {'action': 'store_true',
             'default': False,
             'help': 'Load last checkpoint instead of last model if available'}),
           (('--stochastic',), {'action': 'store_true', 'default': False, 'help': 'Use stochastic actions'}),
           (('--norm-reward',),
            {'action': 'store_true',
             'default': False,
             'help': 'Normalize reward if applicable (trained with VecNormalize)'}),
           (('--seed',), {'help': 'Random generator seed', 'type': 'int', 'default': 0}),
           (('--reward-log',), {'help': 'Where to log reward', 'default': '', 'type': 'str'}),
           (('--gym-packages',),
            {'type': 'str',
             'nargs': '+',
             'default': [],
             'help': 'Additional external Gym environment package modules to import'}),
           (('--env-kwargs',),
            {'type': 'str',
             'nargs': '+',
             'action': 'StoreDict',
             'help': 'Optional keyword argument to pass to the env constructor'}),
           (('--custom-objects',),
            {'action': 'store_true', 'default': False, 'help': 'Use custom objects to solve loading issues'}),
           (('-P', '--progress'),
            {'action': 'store_true',
             'default': False,
             'help': 'if toggled, display a progress bar using tqdm and rich'})]}
# fmt: on

if __name__ == "__main__":
    _print_record()
