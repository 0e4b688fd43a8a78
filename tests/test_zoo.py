"""Tests of the rl_zoo3 bridge: registration, shipped configs, optuna sampler/converter and the ``sb3-robust`` CLI."""

from __future__ import annotations

import argparse
import inspect
import re
import shutil
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import optuna
import pytest
import torch as th
import yaml
from gymnasium import spaces
from gymnasium.envs.registration import parse_env_id
from helpers import TIMEOUT, explain, run_cli, run_cli_here, state
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

import sb3_robust  # noqa: F401  (registers DoubleIntegrator-v0)
from sb3_robust import ActionRobustDDPG, RobustDQN
from sb3_robust.robust_dqn import WorstFractionReplayBuffer
from sb3_robust.zoo import ALGOS, cli, config_path, register_zoo
from sb3_robust.zoo.experiment import (
    TRIAL_ID_WORKAROUND,
    RobustExperimentManager,
    resolve_replay_buffer_class,
    trial_id_zero_is_ignored,
)
from sb3_robust.zoo.samplers import REINFORCE_NET_ARCH, SAMPLERS, convert_td3_family_params, sample_ar_ddpg_params

CONFIG_DIR = Path(config_path("ar_ddpg")).parent
CONFIG_FILES = sorted(CONFIG_DIR.glob("*.yml"))
#: config keys that are not env ids but YAML anchors for a block of the user's own (file stem → keys): no run
#: reads them by themselves; test_config_keys_are_env_ids_or_anchors checks that nothing else is skipped
ANCHOR_KEYS: dict[str, set[str]] = {"robust_dqn": {"paper-table-4"}}
# Our algorithms' own config keys that land on the model as attributes of the same name
OWN_CONFIG_KEYS = (
    "mixture",
    "alpha",
    "n_actor_steps",
    "loss_alpha",
    "loss_scale",
    "adversary_budget",
    "attenuation",
    "protagonist_steps",
    "adversary_steps",
    "worst_fraction",
    "worst_fraction_episodes",
    "worst_fraction_start",
)
# Keys that rl_zoo3 consumes itself and never passes to the algorithm's constructor
ZOO_ONLY_KEYS = {
    "n_timesteps",
    "noise_type",
    "noise_std",
    "normalize",
    "n_envs",
    "env_wrapper",
    "vec_env_wrapper",
    "callback",
    "frame_stack",
    "policy",
    "monitor_kwargs",
    "env_kwargs",
}
# A string value that looks like Python (rl_zoo3 would eval it): calls, brackets, module attributes, lambdas
CODE_LIKE = re.compile(r"[()\[\]{}]|\blambda\b|\bimport\b|\b(nn|th|torch|np|numpy)\.")
# Tiny networks for everything the CLI trains (rl_zoo3 evaluates this -params string itself). No learning_starts:
# the config's (10000 for Pendulum-v1) is scaled to 10% of the short budgets used here.
TINY = ["policy_kwargs:dict(net_arch=[16])"]


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------


@pytest.fixture(autouse=True)
def _run_in_tmp_path(tmp_path, monkeypatch):
    """Every test runs in its own folder: nothing lands in the source tree (MuJoCo writes MUJOCO_LOG.TXT to the
    working directory on a model-compiler warning, e.g. HalfCheetah's deprecated ``settotalmass``)."""
    monkeypatch.chdir(tmp_path)


def _config(algo: str) -> dict[str, Any]:
    """The shipped config of ``algo``, every block (anchors included)."""
    with open(config_path(algo)) as file:
        return yaml.safe_load(file)


def _config_blocks() -> list[tuple[str, str, dict[str, Any]]]:
    """(algo, env id, block) of every shipped env block: the keys of :data:`ANCHOR_KEYS` are not env ids."""
    blocks = []
    for path in CONFIG_FILES:
        with open(path) as file:
            content = yaml.safe_load(file)
        for env_id, block in content.items():
            if env_id not in ANCHOR_KEYS.get(path.stem, set()):
                blocks.append((path.stem, env_id, block))
    return blocks


def _env_available(env_id: str) -> bool:
    try:
        gym.make(env_id).close()
    except Exception:
        return False
    return True


def _load_study(storage: Path, name: str) -> optuna.Study:
    return optuna.load_study(study_name=name, storage=JournalStorage(JournalFileBackend(str(storage))))


def _string_values(value: Any, where: str):
    if isinstance(value, str):
        yield where, value
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from _string_values(item, f"{where}.{key}")
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _string_values(item, f"{where}[{index}]")


# ---------------------------------------------------------------------------------------------
# In-process: registration, configs, sampler and converter
# ---------------------------------------------------------------------------------------------


def test_register_zoo():
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.train
    import rl_zoo3.utils

    register_zoo()
    register_zoo()  # idempotent
    for algo, cls in ALGOS.items():
        assert rl_zoo3.utils.ALGOS[algo] is cls
        # train.py imported ALGOS by name: it must be the same dict object
        assert rl_zoo3.train.ALGOS[algo] is cls
        assert algo in rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER
        assert algo in rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER
    assert rl_zoo3.utils.ALGOS["ar_ddpg"] is ActionRobustDDPG
    assert rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER["ar_ddpg"] is sample_ar_ddpg_params
    assert rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER["ar_ddpg"] is convert_td3_family_params
    assert set(SAMPLERS) == set(ALGOS)  # every algorithm can be tuned, and --trial-id converts its trials


def test_config_path():
    path = config_path("ar_ddpg")
    assert path.is_file()
    assert path.name == "ar_ddpg.yml"
    assert not config_path("no_such_algo").exists()


def test_every_config_has_an_algorithm():
    assert CONFIG_FILES, f"no configs in {CONFIG_DIR}"
    assert sorted(path.stem for path in CONFIG_FILES) == sorted(ALGOS)


@pytest.mark.parametrize("path", CONFIG_FILES, ids=lambda path: path.name)
def test_config_keys_are_env_ids_or_anchors(path):
    """Every key of a config is a versioned env id (``Name-vN``, a namespace allowed) that the zoo can look up, or
    one of the declared :data:`ANCHOR_KEYS`: a YAML anchor of the file, not a registered env id."""
    text = path.read_text()
    content = yaml.safe_load(text)
    anchors = ANCHOR_KEYS.get(path.stem, set())
    assert anchors <= set(content), f"declared anchors missing from {path.name}: {sorted(anchors - set(content))}"
    for key in content:
        if key in anchors:
            assert re.search(rf"^{re.escape(key)}: &\S+$", text, re.MULTILINE), f"{key}: not a YAML anchor"
            assert key not in gym.registry, f"{key}: a registered env id, not only an anchor"
        else:
            assert parse_env_id(key)[2] is not None, f"{key}: not a versioned env id (an anchor? add it to ANCHOR_KEYS)"


@pytest.mark.parametrize("path", CONFIG_FILES, ids=lambda path: path.name)
def test_config_is_plain_yaml(path):
    """Every block parses with safe_load, and nothing in it needs rl_zoo3's eval of strings."""
    with open(path) as file:
        content = yaml.safe_load(file)
    assert isinstance(content, dict) and content
    problems = []
    for env_id, block in content.items():
        if not isinstance(block, dict):
            problems.append(f"{env_id}: block is {type(block).__name__}, not a mapping")
            continue
        if "policy" not in block:
            problems.append(f"{env_id}: no policy")
        if "policy_kwargs" in block and not isinstance(block["policy_kwargs"], dict):
            problems.append(f"{env_id}: policy_kwargs must be a mapping, got {block['policy_kwargs']!r}")
        for where, value in _string_values(block, env_id):
            if CODE_LIKE.search(value):
                problems.append(f"{where}: looks like Python code: {value!r}")
    assert problems == []


@pytest.mark.parametrize(
    ("algo", "env_id", "block"),
    _config_blocks(),
    ids=[f"{algo}-{env_id}" for algo, env_id, _ in _config_blocks()],
)
def test_config_builds_model(algo, env_id, block):
    if not _env_available(env_id):
        pytest.skip(f"{env_id} cannot be made here")
    cls = ALGOS[algo]
    kwargs = {key: value for key, value in block.items() if key not in ZOO_ONLY_KEYS}
    resolve_replay_buffer_class(kwargs)  # "HerReplayBuffer", as RobustExperimentManager resolves it
    if isinstance(kwargs.get("learning_rate"), str):  # "lin_1e-3": rl_zoo3's linear schedule (parsed, not evaluated)
        from rl_zoo3.utils import linear_schedule

        kind, initial = kwargs["learning_rate"].split("_")
        assert kind == "lin"
        kwargs["learning_rate"] = linear_schedule(float(initial))
    # Every remaining key goes straight to the constructor: a typo would only fail at train time
    accepted = set(inspect.signature(cls.__init__).parameters)
    assert set(kwargs) <= accepted, f"unknown constructor arguments {sorted(set(kwargs) - accepted)}"
    if "buffer_size" in accepted:
        kwargs["buffer_size"] = 1000
    # An env object, not the id: SB3 makes ids with render_mode="rgb_array" (see test_env_id_string_double_integrator)
    model = cls(block["policy"], gym.make(env_id, **block.get("env_kwargs", {})), **kwargs, _init_setup_model=True)
    for key in OWN_CONFIG_KEYS:
        if key in block:
            assert getattr(model, key) == block[key], key
    if "net_arch" in block.get("policy_kwargs", {}):
        assert model.policy.net_arch == block["policy_kwargs"]["net_arch"]
    if algo == "robust_dqn":
        # EPOpt's worst fraction (the randomised envs' blocks) stages episodes in its own buffer
        assert isinstance(model.replay_buffer, WorstFractionReplayBuffer) == (block.get("worst_fraction", 1.0) < 1)
        assert (model.adversary is not None) == (block.get("adversary_budget", 0.0) > 0)
    model.env.close()


def test_paper_table_4_anchor_builds_robust_dqn():
    """The paper's Table 4 block (an anchor, not an env id) builds RobustDQN on CartPole-v1 with its values."""
    block = _config("robust_dqn")["paper-table-4"]
    kwargs = {key: value for key, value in block.items() if key not in ZOO_ONLY_KEYS}
    assert kwargs == dict(
        batch_size=32, buffer_size=100000, tau=0.01, target_update_interval=1, learning_rate=2.5e-4, gamma=0.98
    )
    model = RobustDQN(block["policy"], gym.make("CartPole-v1"), **kwargs)
    assert {key: getattr(model, key) for key in kwargs} == kwargs
    assert model.learning_starts < float(block["n_timesteps"])  # RobustDQN's default warm-up, within the budget
    model.env.close()


def test_paper_table_4_anchor_merges_into_a_user_block(tmp_path):
    """The documented use: a copy of robust_dqn.yml with ``MyEnv-v0: {<<: *paper-table-4, ...}`` appended, read by the
    zoo (its loader resolves the merge key), gives Table 4's values and the block's own."""
    config = tmp_path / "mine.yml"
    block = "\nAcrobot-v1:\n  <<: *paper-table-4\n  adversary_budget: 0.05\n"
    config.write_text(config_path("robust_dqn").read_text() + block)
    hyperparams = _processed(_manager(tmp_path, -1, config=config, algo="robust_dqn", env_id="Acrobot-v1"))
    assert (hyperparams["batch_size"], hyperparams["tau"], hyperparams["gamma"]) == (32, 0.01, 0.98)
    model = RobustDQN(env=gym.make("Acrobot-v1"), **{**hyperparams, "buffer_size": 1000})
    # the zoo turns a constant learning rate into a schedule
    assert (model.target_update_interval, model.lr_schedule(1.0), model.adversary_budget) == (1, 2.5e-4, 0.05)
    model.env.close()


@pytest.mark.parametrize(
    ("env_id", "base", "start"),
    [
        ("sb3_robust/RandomizedCartPole-v1", "CartPole-v1", 25000),
        ("sb3_robust/RandomizedRandomBarrier-v0", "sb3_robust/RandomBarrier-v0", 50000),
    ],
    ids=["cartpole", "random-barrier"],
)
def test_robust_dqn_randomized_blocks(tmp_path, env_id, base, start):
    """The randomised envs' blocks, read by the zoo: their nominal env's block (a YAML merge) plus EPOpt's worst
    fraction (with its warm start: half the block's budget), which builds the WorstFractionReplayBuffer with ε and N."""
    hyperparams = _processed(_manager(tmp_path, -1, config=config_path("robust_dqn"), algo="robust_dqn", env_id=env_id))
    nominal = {key: value for key, value in _config("robust_dqn")[base].items() if key not in ZOO_ONLY_KEYS}
    assert hyperparams.pop("learning_rate")(1.0) == nominal.pop("learning_rate")  # the zoo makes it a schedule
    epopt = {"worst_fraction": 0.2, "worst_fraction_episodes": 10, "worst_fraction_start": start}
    assert hyperparams == {**nominal, "policy": "MlpPolicy", **epopt}
    assert 2 * start == float(_config("robust_dqn")[env_id]["n_timesteps"])
    model = RobustDQN(env=gym.make(env_id), **{**hyperparams, "buffer_size": 1000})
    assert isinstance(model.replay_buffer, WorstFractionReplayBuffer)
    assert (model.replay_buffer.worst_fraction, model.replay_buffer.n_episodes) == (0.2, 10)
    model.env.close()


@pytest.mark.parametrize(
    ("algo", "env_id", "block"),
    _config_blocks(),
    ids=[f"{algo}-{env_id}" for algo, env_id, _ in _config_blocks()],
)
def test_config_trains_within_its_budget(algo, env_id, block):
    """Every block makes gradient steps at its own n_timesteps: its warm-up (or the algorithm's default) ends first;
    an episodic algorithm's budget holds at least 10 updates of episodes as long as the env's time limit, and an
    n-step algorithm's at least 10 rollouts (n_steps per env, n_envs envs)."""
    parameters = inspect.signature(ALGOS[algo]).parameters
    if "n_episodes_per_update" in parameters:
        n_episodes = block.get("n_episodes_per_update", parameters["n_episodes_per_update"].default)
        assert 10 * n_episodes * gym.spec(env_id).max_episode_steps <= float(block["n_timesteps"]), env_id
        return
    if "learning_starts" not in parameters:
        n_steps = block.get("n_steps", parameters["n_steps"].default)
        assert 10 * n_steps * block.get("n_envs", 1) <= float(block["n_timesteps"]), env_id
        return
    learning_starts = block.get("learning_starts", parameters["learning_starts"].default)
    assert learning_starts < float(block["n_timesteps"]), f"{env_id}: learning_starts={learning_starts}"


@pytest.mark.filterwarnings("ignore:.*render_mode:UserWarning")
def test_env_id_string_double_integrator():
    """``ActionRobustDDPG("MlpPolicy", "DoubleIntegrator-v0")``, the SB3 idiom, builds the env from its id."""
    model = ActionRobustDDPG("MlpPolicy", "DoubleIntegrator-v0", buffer_size=1000, policy_kwargs={"net_arch": [16]})
    model.env.close()


#: RobustDQN's own sampled parameters (constructor arguments, and model attributes, of the same names)
ROBUST_DQN_OWN = {"loss_alpha", "loss_scale", "protagonist_steps", "attenuation", "adversary_temperature"}
#: algorithm → (names of its own sampled parameters, check of a model built from a trial's arguments)
SAMPLED: dict[str, tuple[set[str], Callable[[Any, dict[str, Any]], bool]]] = {
    "ar_ddpg": (
        {"alpha", "n_actor_steps"},
        lambda model, params: (model.alpha, model.n_actor_steps) == (params["alpha"], params["n_actor_steps"]),
    ),
    "gamid_td3": (
        {"n_actors", "temperature_initial", "random_actor_prob"},
        lambda model, params: (
            (model.policy.n_actors, model.temperature_initial, model.random_actor_prob)
            == (params["n_actors"], params["temperature_initial"], params["random_actor_prob"])
        ),
    ),
    "aeap": (
        {"preset", "performance_threshold", "target_actor"},
        lambda model, params: (
            (model.preset, model.performance_threshold, model.target_actor)
            == (params["preset"], params["performance_threshold"], params["target_actor"])
        ),
    ),
    "cvar_reinforce": (
        {"n_episodes_per_update", "lagrange_lr", "step_size_offset", "baseline"},
        lambda model, params: (
            (model.n_episodes_per_update, model.lagrange_lr, model.step_size_offset, model.baseline, model.policy.net_arch)
            == (
                params["n_episodes_per_update"],
                params["lagrange_lr"],
                params["step_size_offset"],
                params["baseline"],
                REINFORCE_NET_ARCH[params["net_arch"]],
            )
        ),
    ),
    "cvar_ac": (
        {"lagrange_lr", "var_lr", "spsa_delta"},
        lambda model, params: all(getattr(model, key) == params[key] for key in ("lagrange_lr", "var_lr", "spsa_delta")),
    ),
    "robust_dqn": (
        ROBUST_DQN_OWN,
        lambda model, params: all(getattr(model, key) == params[key] for key in ROBUST_DQN_OWN),
    ),
}
#: what a model needs besides a trial's arguments (off-policy ones get a small replay buffer too): the constraint's
#: bound (CVaR), the adversary's budget (RobustDQN's sampler leaves it to the config)
SAMPLER_EXTRAS: dict[str, dict[str, Any]] = {
    "cvar_reinforce": dict(threshold=1000.0),
    "cvar_ac": dict(threshold=-100.0),
    "robust_dqn": dict(adversary_budget=0.05),
}
#: the env each sampler is tried on: Pendulum-v1 (continuous actions) unless the algorithm needs another
SAMPLER_ENVS: dict[str, str] = {"robust_dqn": "CartPole-v1", "cvar_ac": "CartPole-v1"}


@pytest.mark.parametrize("algo", sorted(SAMPLERS))
def test_sampler_and_converter(algo: str):
    """The sampler's and the converter's constructor arguments agree, and both build the algorithm."""
    sampler, converter = SAMPLERS[algo]
    own, check = SAMPLED[algo]
    env = gym.make(SAMPLER_ENVS.get(algo, "Pendulum-v1"))
    continuous = isinstance(env.action_space, spaces.Box)
    n_actions = env.action_space.shape[0] if isinstance(env.action_space, spaces.Box) else 0  # as rl_zoo3 sets it
    additional_args = {"using_her_replay_buffer": False, "her_kwargs": {}}
    off_policy = issubclass(ALGOS[algo], OffPolicyAlgorithm)
    # rl_zoo3's TD3 space samples τ; its DQN space the target network's period and the exploration schedule
    base_keys = {"gamma", "learning_rate", "policy_kwargs"}
    if off_policy:
        base_keys |= {"batch_size", "gradient_steps"}
        base_keys |= {"tau"} if continuous else {"target_update_interval", "exploration_fraction", "exploration_final_eps"}

    def objective(trial: optuna.Trial) -> float:
        sampled = sampler(trial, n_actions=n_actions, n_envs=1, additional_args=additional_args)
        assert base_keys <= set(sampled)
        assert own <= set(trial.params)
        converted = converter(trial.params)
        # The zoo turns noise_type/noise_std into action_noise; everything else must match the sampler's
        noise_type, noise_std = converted.pop("noise_type", None), converted.pop("noise_std", None)
        action_noise = sampled.pop("action_noise", None)
        assert (action_noise is None) == (noise_type is None)
        assert (noise_std is None) == (noise_type is None)  # both dropped when there is no noise
        assert converted == sampled
        extras = {**(dict(buffer_size=1000) if off_policy else {}), **SAMPLER_EXTRAS.get(algo, {})}
        for kwargs in (sampled, converted):
            model = ALGOS[algo]("MlpPolicy", env, **kwargs, **extras)
            assert check(model, trial.params)
        return 0.0

    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    study.optimize(objective, n_trials=3)
    assert [trial.state for trial in study.trials] == [TrialState.COMPLETE] * 3
    env.close()


# ---------------------------------------------------------------------------------------------
# In-process: the ExperimentManager (warm-up fitted to the budget, --trial-id 0), sampler corners
# ---------------------------------------------------------------------------------------------


def _manager(
    tmp_path: Path,
    n_timesteps: int,
    config: Path | None = None,
    algo: str = "ar_ddpg",
    env_id: str = "Pendulum-v1",
    **kwargs: Any,
) -> RobustExperimentManager:
    register_zoo()
    config = config or config_path(algo)
    return RobustExperimentManager(
        argparse.Namespace(), algo, env_id, str(tmp_path), n_timesteps=n_timesteps, config=str(config), **kwargs
    )


def _processed(manager: RobustExperimentManager) -> dict[str, Any]:
    """The constructor arguments after rl_zoo3's reading and pre-processing (what a run and a trial use)."""
    hyperparams, _ = manager.read_hyperparameters()
    return manager._preprocess_hyperparams(hyperparams)[0]


def test_register_zoo_uses_our_manager():
    import rl_zoo3.train

    register_zoo()
    assert rl_zoo3.train.ExperimentManager is RobustExperimentManager


@pytest.mark.parametrize(
    ("n_timesteps", "optimize", "expected"),
    [(300, False, 30), (10000, False, 1000), (100, True, 10)],
    ids=["train-n-300", "train-n-equal-to-warm-up", "tuning-trial"],
)
def test_warm_up_is_scaled(tmp_path, capsys, n_timesteps, optimize, expected):
    """A config warm-up (Pendulum-v1: 10000) that the budget would not pass is scaled to 10% of it, with a warning."""
    manager = _manager(tmp_path, n_timesteps, optimize_hyperparameters=optimize, n_evaluations=1)
    with pytest.warns(
        UserWarning, match=r"learning_starts=10000 \(from .*ar_ddpg.yml\).*scaled to learning_starts="
    ) as record:
        hyperparams = _processed(manager)
    assert manager.n_timesteps == n_timesteps
    assert hyperparams["learning_starts"] == expected
    assert f"learning_starts={expected}" in str(record[0].message)
    assert ("trial budget" in str(record[0].message)) == optimize


def test_warm_up_set_in_params_only_warns(tmp_path):
    manager = _manager(tmp_path, 300, hyperparams={"learning_starts": 500})
    with pytest.warns(UserWarning, match=r"learning_starts=500 \(set in -params\).*no gradient step"):
        hyperparams = _processed(manager)
    assert hyperparams["learning_starts"] == 500


def test_warm_up_within_the_budget_is_kept(tmp_path):
    """The config's own n_timesteps (no -n), and -params that fit: nothing changes, nothing is said."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _processed(_manager(tmp_path, -1))["learning_starts"] == 10000
        assert _processed(_manager(tmp_path, 300, hyperparams={"learning_starts": 50}))["learning_starts"] == 50


def test_warm_up_default_of_the_algorithm_is_scaled(tmp_path):
    """A block without learning_starts trains with the algorithm's default (100): scaled too under -n 50."""
    config = tmp_path / "config.yml"
    config.write_text(yaml.safe_dump({"Pendulum-v1": {"n_timesteps": 1000, "policy": "MlpPolicy"}}))
    with pytest.warns(UserWarning, match=r"learning_starts=100 \(ActionRobustDDPG's default\)"):
        hyperparams = _processed(_manager(tmp_path, 50, config=config))
    assert hyperparams["learning_starts"] == 5


@pytest.mark.filterwarnings("ignore:.*learning_starts=10000:UserWarning")
@pytest.mark.parametrize(
    "corner",
    [
        # every sampled value at its low end (normal noise with σ = 0, α = 0: DDPG)
        dict(batch_size_pow=2, train_freq=1, noise_type="normal", noise_std=0.0, alpha=0.0, n_actor_steps=1),
        # at its high end
        dict(batch_size_pow=11, train_freq=10, noise_type="ornstein-uhlenbeck", noise_std=0.5, alpha=0.3, n_actor_steps=10),
        dict(batch_size_pow=5, train_freq=3, noise_type=None, noise_std=0.2, alpha=0.15, n_actor_steps=5),
    ],
    ids=["low", "high", "no-noise"],
)
def test_sampler_corners_train(tmp_path, corner):
    """Corners of the search space, under a short trial budget (100 steps, config warm-up 10000), make gradient
    steps for the actor and the adversary: the sampler proposes no trial that cannot train."""
    manager = _manager(tmp_path, 100, optimize_hyperparameters=True, n_evaluations=1)
    hyperparams, saved = manager.read_hyperparameters()
    hyperparams = manager._preprocess_hyperparams(hyperparams)[0]
    env = gym.make("Pendulum-v1")
    base = manager._preprocess_action_noise(hyperparams, saved, env)
    low = "low" if corner["alpha"] == 0.0 else "high"
    params = {
        "one_minus_gamma": {"low": 0.0001, "high": 0.03}[low],
        "learning_rate": {"low": 1e-5, "high": 0.002}[low],
        "tau": {"low": 0.001, "high": 0.08}[low],
        "net_arch": "small",
        **corner,
    }
    sampled = sample_ar_ddpg_params(
        optuna.trial.FixedTrial(params), 1, 1, {"using_her_replay_buffer": False, "her_kwargs": {}}
    )
    # as in ExperimentManager.objective, with a tiny network and buffer for speed
    kwargs = {**base, **sampled, "policy_kwargs": {"net_arch": [16]}, "buffer_size": 1000}
    model = ActionRobustDDPG(env=env, seed=0, **kwargs)
    assert model.learning_starts == 10
    model.learn(manager.n_timesteps)
    # N actor steps, then an adversary step: both players were updated
    assert model._n_updates >= model.n_actor_steps + 1
    env.close()


@pytest.mark.parametrize(
    ("algo", "own"),
    [
        ("gamid_td3", dict(n_actors=7, temperature_initial=0.5, random_actor_prob=0.1)),
        ("gamid_td3", dict(n_actors=1, temperature_initial=1e-3, random_actor_prob=0.0)),
        ("aeap", dict(preset="aggressive", performance_threshold=0.95, target_actor="max")),
        ("aeap", dict(preset="conservative", performance_threshold=0.7, target_actor="random")),
    ],
    ids=["gamid-high", "gamid-low", "aeap-aggressive", "aeap-conservative"],
)
def test_ensemble_sampler_corners_train(algo, own):
    """The ensembles' own search space at its corners (with the TD3 space at its large-batch corner) trains."""
    sampler, _ = SAMPLERS[algo]
    params = dict(one_minus_gamma=0.03, learning_rate=0.002, tau=0.08, net_arch="small", batch_size_pow=11, train_freq=1)
    params.update(noise_type="normal", noise_std=0.5, **own)
    sampled = sampler(optuna.trial.FixedTrial(params), 1, 1, {"using_her_replay_buffer": False, "her_kwargs": {}})
    sampled["policy_kwargs"]["net_arch"] = [16]
    model = ALGOS[algo]("MlpPolicy", gym.make("Pendulum-v1"), learning_starts=50, buffer_size=1000, seed=0, **sampled)
    model.learn(150)
    assert model._n_updates == 100 and model.policy.n_actors == own.get("n_actors", model.policy.n_actors)


@pytest.mark.filterwarnings("ignore:.*learning_starts=1000:UserWarning")
@pytest.mark.parametrize(
    "corner",
    [
        # every sampled value at its low end: Geman-McClure (α = −2) at c = 0.1, alternating phases, no H∞ cost,
        # the sharpest softmax; the DQN space's smallest batch, target update at every step, no exploration
        dict(
            one_minus_gamma=0.0001,
            learning_rate=1e-5,
            batch_size_pow=2,
            train_freq=1,
            subsample_steps=1,
            exploration_final_eps=0.0,
            exploration_fraction=0.0,
            target_update_interval=1,
            loss_alpha=-2.0,
            loss_scale=0.1,
            protagonist_steps=1,
            attenuation=0.0,
            adversary_temperature=0.1,
        ),
        # at its high end (subsample_steps=1: the most gradient steps, 10 per 10 env steps)
        dict(
            one_minus_gamma=0.03,
            learning_rate=0.002,
            batch_size_pow=11,
            train_freq=10,
            subsample_steps=1,
            exploration_final_eps=0.2,
            exploration_fraction=0.5,
            target_update_interval=20000,
            loss_alpha=2.0,
            loss_scale=10.0,
            protagonist_steps=8,
            attenuation=10.0,
            adversary_temperature=10.0,
        ),
    ],
    ids=["low", "high"],
)
def test_robust_dqn_sampler_corners_train(tmp_path, corner):
    """The corners of RobustDQN's search space, in a short trial (300 steps, the CartPole block's warm-up 1000 and
    adversary budget 0.05), make gradient steps in both phases: the protagonist's and the adversary's."""
    manager = _manager(tmp_path, 300, algo="robust_dqn", env_id="CartPole-v1", optimize_hyperparameters=True, n_evaluations=1)
    base = _processed(manager)
    sampler, _ = SAMPLERS["robust_dqn"]
    sampled = sampler(
        optuna.trial.FixedTrial({**corner, "net_arch": "small"}), 0, 1, {"using_her_replay_buffer": False, "her_kwargs": {}}
    )
    # as in ExperimentManager.objective, with a tiny network and buffer for speed
    kwargs = {**base, **sampled, "policy_kwargs": {"net_arch": [16]}, "buffer_size": 1000}
    model = RobustDQN(env=gym.make("CartPole-v1"), seed=0, **kwargs)
    assert (model.learning_starts, model.adversary_budget) == (30, 0.05)
    q_net, adversary = state(model.q_net), state(model.adversary)
    model.learn(manager.n_timesteps)
    assert model._n_updates >= model.protagonist_steps + model.adversary_steps
    phases = [model.is_adversary_step(index) for index in range(1, model._n_updates + 1)]
    assert any(phases) and not all(phases)
    # both players were updated
    assert state(model.q_net).keys() == q_net.keys()
    assert any(not th.equal(value, q_net[key]) for key, value in state(model.q_net).items())
    assert any(not th.equal(value, adversary[key]) for key, value in state(model.adversary).items())
    model.env.close()


@pytest.mark.parametrize(
    ("version", "needed"),
    [
        ("2.9.2", True),
        ("2.9.10", True),
        ("2.8.0", True),
        ("2.9.3.post1", True),
        ("2.10.0a1", False),
        ("2.10.0", False),
        ("3.0", False),
    ],
)
def test_trial_id_gate_versions(version, needed):
    assert trial_id_zero_is_ignored(version) is needed


def test_trial_id_gate_matches_upstream():
    """The --trial-id 0 workaround is on exactly where the installed rl_zoo3 still has the bug it works around."""
    import rl_zoo3
    from rl_zoo3.exp_manager import ExperimentManager

    source = inspect.getsource(ExperimentManager.read_hyperparameters)
    buggy = "if self.storage and self.study_name and self.trial_id:" in source
    if TRIAL_ID_WORKAROUND:
        assert buggy, (
            f"rl_zoo3 {rl_zoo3.__version__} no longer tests `self.trial_id` for truth in ExperimentManager."
            "read_hyperparameters: lift the gate in sb3_robust/zoo/experiment.py (trial_id_zero_is_ignored)"
        )
    else:
        assert not buggy, (
            f"rl_zoo3 {rl_zoo3.__version__} still ignores --trial-id 0: extend the gate in sb3_robust/zoo/experiment.py"
        )


# ---------------------------------------------------------------------------------------------
# CLI: train, enjoy, tune, --trial-id. One run of train and of enjoy goes through the console script in a new
# process (run_cli: trained_run, test_cli_enjoy; tune's is test_tuning.py's kill test, robustness's is in
# test_robustness_cli.py); the others run the same main() in this process (run_cli_here): a new interpreter would
# only add seconds of imports to each.
# ---------------------------------------------------------------------------------------------


# The tests of each module fixture below (a CLI run, a study) share an xdist_group: under `make test` (--dist
# loadgroup) one worker runs them all and builds the fixture once.
@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """``sb3-robust train`` without -conf on Pendulum-v1: (cwd, run folder, process result)."""
    cwd = tmp_path_factory.mktemp("train")
    # -n 300 under the config's learning_starts=10000, not overridden: the warm-up is scaled to 30
    args = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "300", "-f", "logs", "--seed", "3"]
    args += ["--eval-freq", "100", "--eval-episodes", "1", "-params", *TINY]
    result = run_cli(args, cwd)
    return cwd, cwd / "logs" / "ar_ddpg" / "Pendulum-v1_1", result


@pytest.mark.parametrize("algo", ["aeap", "gamid_td3"])
def test_cli_train_fetch_with_her(tmp_path, algo):
    """``sb3-robust train --algo aeap --env FetchReach-v4``: our -v4 block (HER, MultiInputPolicy), is_success in
    the monitor files, the success rate in the log."""
    pytest.importorskip("gymnasium_robotics")
    from stable_baselines3 import HerReplayBuffer

    args = ["train", "--algo", algo, "--env", "FetchReach-v4", "-n", "200", "-f", "logs", "--seed", "0"]
    # a small replay buffer: HER's of the config's size (10^6) takes seconds to allocate
    args += ["--eval-freq", "-1", "-params", *TINY, "batch_size:32", "buffer_size:1000", "--log-interval", "1"]
    result = run_cli_here(args, tmp_path)
    assert result.returncode == 0, explain(result)
    assert "success_rate" in result.stdout
    run_dir = tmp_path / "logs" / algo / "FetchReach-v4_1"
    model = ALGOS[algo].load(run_dir / "FetchReach-v4.zip", env=gym.make("FetchReach-v4"), device="cpu")
    assert model.replay_buffer_class is HerReplayBuffer
    # -n 200 is under the config's warm-up: scaled, but to one whole 50-step episode (HER samples finished ones)
    assert model.learning_starts == 51 and model.num_timesteps == 200
    with open(config_path(algo)) as file:
        block = yaml.safe_load(file)["FetchReach-v4"]
    assert model.gamma == block["gamma"]
    if algo == "aeap":
        assert (model.preset, model.policy.n_actors) == ("aggressive", 7)
    monitor = next((run_dir).glob("*.monitor.csv"))
    assert "is_success" in monitor.read_text().splitlines()[1]


def test_cli_train_cvar_reinforce_random_barrier(tmp_path):
    """``sb3-robust train --algo cvar_reinforce --env sb3_robust/RandomBarrier-v0``: our block (CVaR constraint,
    reward scale), the crash rate and the multiplier in the log; λ, λ_max and ν in the saved model."""
    args = ["train", "--algo", "cvar_reinforce", "--env", "sb3_robust/RandomBarrier-v0", "-n", "600", "-f", "logs"]
    args += ["--seed", "0", "--eval-freq", "-1", "--log-interval", "1", "-params", "n_episodes_per_update:10", *TINY]
    result = run_cli_here(args, tmp_path)
    assert result.returncode == 0, explain(result)
    for key in ("crash_rate", "lagrange_multiplier", "constraint_violation", "cvar"):
        assert key in result.stdout, key
    run_dir = tmp_path / "logs" / "cvar_reinforce" / "sb3_robust-RandomBarrier-v0_1"
    model = ALGOS["cvar_reinforce"].load(run_dir / "sb3_robust-RandomBarrier-v0.zip", device="cpu")
    with open(config_path("cvar_reinforce")) as file:
        block = yaml.safe_load(file)["sb3_robust/RandomBarrier-v0"]
    assert (model.constraint, model.threshold, model.reward_scale) == ("cvar", block["threshold"], block["reward_scale"])
    assert model._n_updates >= 5 and float(model.lagrange_multiplier) > 0.0  # the random policy violates β


def test_cli_optimize_cvar_reinforce(tmp_path):
    """Two tuning trials of CVaRReinforce on CartPole (journal storage): its sampler's parameters are stored."""
    args = ["train", "--algo", "cvar_reinforce", "--env", "CartPole-v1", "-n", "300", "-optimize", "--n-trials", "2"]
    args += ["--storage", "x.log", "--study-name", "s", "--n-evaluations", "1", "--eval-episodes", "1", "--seed", "0"]
    result = run_cli_here(args, tmp_path)
    assert result.returncode == 0, explain(result)
    study = _load_study(tmp_path / "x.log", "s")
    assert [trial.state for trial in study.trials] == [TrialState.COMPLETE] * 2
    for trial in study.trials:
        assert {"n_episodes_per_update", "lagrange_lr", "step_size_offset", "baseline", "net_arch"} <= set(trial.params)


def test_cli_train_robust_dqn_cartpole(tmp_path):
    """``sb3-robust train --algo robust_dqn --env CartPole-v1``: our block (Barron's loss, the adversary) on the model,
    the warm-up scaled to the budget, both players' losses in the log."""
    args = ["train", "--algo", "robust_dqn", "--env", "CartPole-v1", "-n", "300", "-f", "logs", "--seed", "0"]
    # 5 gradient steps per 10 env steps: 4 protagonist steps and 1 adversary step in every train() call
    args += ["--eval-freq", "-1", "--log-interval", "1", "-params", *TINY, "train_freq:10", "gradient_steps:5"]
    result = run_cli_here(args, tmp_path)
    assert result.returncode == 0, explain(result)
    for key in ("loss", "adversary_loss", "perturbation_norm"):  # the protagonist's (train/loss) and the adversary's
        assert re.search(rf"^\|\s+{key}\s+\|", result.stdout, re.MULTILINE), key
    model = RobustDQN.load(tmp_path / "logs" / "robust_dqn" / "CartPole-v1_1" / "CartPole-v1.zip", device="cpu")
    block = _config("robust_dqn")["CartPole-v1"]
    for key in ("loss_alpha", "loss_scale", "adversary_budget", "attenuation", "protagonist_steps", "gamma", "batch_size"):
        assert getattr(model, key) == block[key], key
    assert model.learning_starts == 30 and model.num_timesteps == 300
    assert model.policy.net_arch == [16] and model.adversary is not None
    assert model._n_updates > model.protagonist_steps


@pytest.fixture(scope="module")
def robust_dqn_study(tmp_path_factory):
    """A 2-trial ``train -optimize`` of RobustDQN on CartPole-v1 with journal storage: (cwd, storage, result)."""
    cwd = tmp_path_factory.mktemp("optimize_robust_dqn")
    args = ["train", "--algo", "robust_dqn", "--env", "CartPole-v1", "-n", "300", "-optimize", "--n-trials", "2"]
    args += ["--storage", "x.log", "--study-name", "s", "--n-evaluations", "1", "--eval-episodes", "1", "--seed", "0"]
    return cwd, cwd / "x.log", run_cli_here(args, cwd)


@pytest.mark.xdist_group("zoo_robust_dqn_study")
def test_cli_optimize_robust_dqn(robust_dqn_study):
    """Two tuning trials of RobustDQN (the trial budget under the block's warm-up): its own parameters are stored."""
    _, storage, result = robust_dqn_study
    assert result.returncode == 0, explain(result)
    study = _load_study(storage, "s")
    assert [trial.state for trial in study.trials] == [TrialState.COMPLETE] * 2
    for trial in study.trials:
        assert ROBUST_DQN_OWN | {"batch_size_pow", "target_update_interval"} <= set(trial.params)


@pytest.mark.xdist_group("zoo_robust_dqn_study")
def test_cli_trial_id_robust_dqn(robust_dqn_study):
    """--trial-id retrains RobustDQN with a stored trial's parameters (our converter), the budget from the config."""
    cwd, storage, optimize_result = robust_dqn_study
    assert optimize_result.returncode == 0, explain(optimize_result)
    args = ["train", "--algo", "robust_dqn", "--env", "CartPole-v1", "-n", "200", "--storage", "x.log"]
    args += ["--study-name", "s", "--trial-id", "1", "-f", "logs_trial", "--eval-freq", "-1"]
    result = run_cli_here(args, cwd)
    assert result.returncode == 0, explain(result)
    params = _load_study(storage, "s").trials[1].params
    model = RobustDQN.load(cwd / "logs_trial" / "robust_dqn" / "CartPole-v1_1" / "CartPole-v1.zip", device="cpu")
    assert SAMPLED["robust_dqn"][1](model, params)
    assert model.batch_size == 2 ** params["batch_size_pow"]
    assert model.gamma == pytest.approx(1 - params["one_minus_gamma"])
    assert model.adversary_budget == _config("robust_dqn")["CartPole-v1"]["adversary_budget"]


@pytest.mark.xdist_group("zoo_trained_run")
def test_cli_train_uses_our_config(trained_run):
    _, run_dir, result = trained_run
    assert result.returncode == 0, explain(result)
    assert str(config_path("ar_ddpg")) in result.stdout
    model_file = run_dir / "Pendulum-v1.zip"
    assert model_file.is_file()
    with open(config_path("ar_ddpg")) as file:
        config = yaml.safe_load(file)["Pendulum-v1"]
    model = ActionRobustDDPG.load(model_file, device="cpu")
    assert model.mixture == config["mixture"]
    assert model.alpha == config["alpha"]
    assert model.n_actor_steps == config["n_actor_steps"]
    assert model.gamma == config["gamma"]
    # -params override the config
    assert model.policy.net_arch == [16]
    assert model.num_timesteps == 300


@pytest.mark.xdist_group("zoo_trained_run")
def test_cli_train_scales_the_warm_up(trained_run):
    """-n 300 under the config's learning_starts=10000: scaled to 10% with a warning, and the run does train."""
    _, run_dir, result = trained_run
    assert result.returncode == 0, explain(result)
    assert "the warm-up is scaled to learning_starts=30" in result.stdout + result.stderr
    model = ActionRobustDDPG.load(run_dir / "Pendulum-v1.zip", device="cpu")
    assert model.learning_starts == 30 < 300
    assert model._n_updates > 0
    # the run's config.yml records the warm-up the run used (rl_zoo3 writes it with yaml.dump of an OrderedDict)
    with open(run_dir / "Pendulum-v1" / "config.yml") as file:
        saved = dict(yaml.load(file, Loader=yaml.UnsafeLoader))  # our own test file, not user input
    assert saved["learning_starts"] == 30
    assert saved["alpha"] == 0.1


@pytest.mark.xdist_group("zoo_trained_run")
def test_cli_enjoy(trained_run):
    cwd, _, train_result = trained_run
    assert train_result.returncode == 0, explain(train_result)
    result = run_cli(["enjoy", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-f", "logs", "-n", "20", "--no-render"], cwd)
    assert result.returncode == 0, explain(result)


@pytest.fixture(scope="module")
def optimized_study(tmp_path_factory):
    """A 2-trial ``train -optimize`` on Pendulum-v1 with journal storage: (cwd, storage file, process result)."""
    cwd = tmp_path_factory.mktemp("optimize")
    args = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "100", "-optimize", "--n-trials", "2"]
    args += ["--storage", "x.log", "--study-name", "s", "--n-evaluations", "1", "--eval-episodes", "1", "--seed", "0"]
    args += ["-params", *TINY]
    return cwd, cwd / "x.log", run_cli_here(args, cwd)


@pytest.mark.xdist_group("zoo_optimized_study")
def test_cli_optimize(optimized_study):
    cwd, storage, result = optimized_study
    assert result.returncode == 0, explain(result)
    # tuning leaves no empty run folder for enjoy (or --exp-id 0) to take for the latest run
    assert not list((cwd / "logs" / "ar_ddpg").glob("Pendulum-v1_*"))
    # the trials (-n 100) train: the config's learning_starts=10000 is scaled for them
    assert "the trial budget n_timesteps=100" in result.stdout + result.stderr
    assert storage.is_file()
    study = _load_study(storage, "s")
    assert [trial.state for trial in study.trials] == [TrialState.COMPLETE] * 2
    for trial in study.trials:
        assert {"alpha", "n_actor_steps"} <= set(trial.params)


def _add_fixed_trial(storage: Path, **overrides: Any) -> tuple[int, dict[str, Any]]:
    """Append a COMPLETE trial with the search space of trial 0 and the given params; return its number and params."""
    study = _load_study(storage, "s")
    first = study.trials[0]
    params = {**first.params, "net_arch": "small", "batch_size_pow": 5, "train_freq": 1, **overrides}
    study.add_trial(optuna.trial.create_trial(params=params, distributions=first.distributions, value=0.0))
    return len(study.trials) - 1, params


def _train_trial(cwd: Path, trial_id: int, folder: str) -> tuple[subprocess.CompletedProcess, Path]:
    # a short run: what is checked is the trial's parameters on the model (a trial may hold a batch of 2048)
    args = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "30", "--storage", "x.log", "--study-name", "s"]
    args += ["--trial-id", str(trial_id), "-f", folder]
    return run_cli_here(args, cwd), cwd / folder / "ar_ddpg" / "Pendulum-v1_1" / "Pendulum-v1.zip"


@pytest.mark.xdist_group("zoo_optimized_study")
def test_cli_trial_id(optimized_study):
    """--trial-id retrains with a stored trial's parameters (through our converter)."""
    cwd, storage, optimize_result = optimized_study
    assert optimize_result.returncode == 0, explain(optimize_result)
    trial_id, params = _add_fixed_trial(storage, noise_type="normal", noise_std=0.2, alpha=0.25, n_actor_steps=4)
    result, model_file = _train_trial(cwd, trial_id, "logs3")
    assert result.returncode == 0, explain(result)
    model = ActionRobustDDPG.load(model_file, device="cpu")
    assert model.alpha == params["alpha"]
    assert model.n_actor_steps == params["n_actor_steps"]
    assert model.batch_size == 2 ** params["batch_size_pow"]
    assert model.gamma == pytest.approx(1 - params["one_minus_gamma"])
    assert model.policy.net_arch == [64, 64]


@pytest.mark.xdist_group("zoo_optimized_study")
def test_cli_trial_id_without_noise(optimized_study):
    cwd, storage, optimize_result = optimized_study
    assert optimize_result.returncode == 0, explain(optimize_result)
    trial_id, params = _add_fixed_trial(storage, noise_type=None, alpha=0.2, n_actor_steps=2)
    result, model_file = _train_trial(cwd, trial_id, "logs_no_noise")
    assert result.returncode == 0, explain(result)
    assert ActionRobustDDPG.load(model_file, device="cpu").alpha == params["alpha"]


@pytest.mark.xdist_group("zoo_optimized_study")
def test_cli_trial_id_zero_uses_the_trial(optimized_study):
    """rl_zoo3 2.9.2 tests ``if ... and self.trial_id:`` and ignores trial 0; our bridge honours it."""
    cwd, storage, optimize_result = optimized_study
    assert optimize_result.returncode == 0, explain(optimize_result)
    result, model_file = _train_trial(cwd, 0, "logs_trial0")
    assert result.returncode == 0, explain(result)
    assert model_file.is_file()
    params = _load_study(storage, "s").trials[0].params
    model = ActionRobustDDPG.load(model_file, device="cpu")
    assert (model.alpha, model.n_actor_steps) == (params["alpha"], params["n_actor_steps"])


def test_cli_resume_with_bad_params_fails_before_training(tmp_path):
    """``train -i model.zip -params alpha:5.0``: load() checks the overrides, so the run stops before it trains."""
    model_file = tmp_path / "model.zip"
    ActionRobustDDPG("MlpPolicy", "Pendulum-v1", buffer_size=1000, policy_kwargs={"net_arch": [16]}).save(model_file)
    args = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-i", str(model_file), "-n", "100", "-f", "logs"]
    result = run_cli_here([*args, "-params", "alpha:5.0"], tmp_path)
    assert result.returncode != 0, explain(result)
    assert "alpha" in result.stdout + result.stderr
    assert list((tmp_path / "logs").rglob("*.zip")) == []


def test_cli_tune_is_train_optimize(monkeypatch):
    """``sb3-robust tune`` hands ``train -optimize`` (once) and our config to rl_zoo3."""
    calls = []
    monkeypatch.setattr(cli, "_run_zoo", lambda script, argv, command=None: calls.append((script, argv)))
    cli.main(["tune", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "--n-trials", "1"])
    cli.main(["tune", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-optimize", "-conf", "mine.yml"])
    (script, argv), (_, argv_with_conf) = calls
    assert script == "train"
    assert argv.count("-optimize") == 1
    assert argv[argv.index("--conf-file") + 1] == str(config_path("ar_ddpg"))
    assert argv_with_conf.count("-optimize") == 1
    assert "--conf-file" not in argv_with_conf  # the user's -conf wins


def test_cli_tune(tmp_path):
    """A real 1-trial ``sb3-robust tune`` (its console script runs in test_tuning.py's kill test, marked crash)."""
    args = ["tune", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "100", "--n-trials", "1", "--storage", "t.log"]
    args += ["--study-name", "t", "--n-evaluations", "1", "--eval-episodes", "1", "--seed", "0", "-params", *TINY]
    result = run_cli_here(args, tmp_path)
    assert result.returncode == 0, explain(result)
    study = _load_study(tmp_path / "t.log", "t")
    assert [trial.state for trial in study.trials] == [TrialState.COMPLETE]
    assert {"alpha", "n_actor_steps"} <= set(study.trials[0].params)


# ---------------------------------------------------------------------------------------------
# CLI: usage
# ---------------------------------------------------------------------------------------------


def test_cli_no_arguments(tmp_path):
    """The console script itself, without arguments: a one-line error that points to --help, status 2."""
    result = run_cli([], tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == "sb3-robust: error: a command is required (see 'sb3-robust --help')"


@pytest.mark.parametrize(
    ("argv", "prog", "message"),
    [
        ([], "sb3-robust", "a command is required"),
        (["nosuchcmd"], "sb3-robust", "unknown command 'nosuchcmd'"),
        (["robustness", "--env", "Pendulum-v1"], "sb3-robust robustness", "required: --model"),
        (
            ["robustness", "--env", "Pendulum-v1", "--model", "td3=x.zip", "--episodes", "zero"],
            "sb3-robust robustness",
            "--episodes",
        ),
    ],
)
def test_cli_usage_errors_are_one_line(capsys, argv, prog, message):
    """No usage block before the error: one line, as every other error of the CLI."""
    with pytest.raises(SystemExit) as error:
        cli.main(argv)
    assert error.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: ") and message in lines[0], lines


def test_cli_help(capsys):
    with pytest.raises(SystemExit) as error:
        cli.main(["--help"])
    assert error.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: sb3-robust")
    # every command on one line, with its summary
    for command, (summary, _) in cli.COMMANDS.items():
        assert re.search(rf"^  {command} +{re.escape(summary)}$", out, re.MULTILINE), f"{command}:\n{out}"


@pytest.mark.parametrize("argv", [["--help"], ["robustness", "--help"]], ids=["top", "robustness"])
def test_cli_help_imports_nothing_heavy(tmp_path, argv):
    """``sb3-robust --help`` imports neither torch, SB3, rl_zoo3 nor the plotting stack (it must answer at once)."""
    code = (
        "import sys\n"
        "from sb3_robust.zoo.cli import main\n"
        f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
        "heavy = ('torch', 'stable_baselines3', 'rl_zoo3', 'optuna', 'pandas', 'matplotlib', 'sb3_robust.ar_ddpg')\n"
        "print('IMPORTED', sorted(name for name in heavy if name in sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 0, result.stderr
    assert "IMPORTED []" in result.stdout, result.stdout


@pytest.mark.parametrize("command", ["train", "tune", "enjoy"])
def test_cli_zoo_command_help(capsys, command):
    """Each zoo command's help is its own: prog, description, and defaults shown."""
    import rl_zoo3.enjoy
    import rl_zoo3.train

    with pytest.raises(SystemExit) as error:
        cli.main([command, "--help"])
    assert error.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: sb3-robust {command} ")
    assert " ".join(cli.COMMANDS[command][1].split()[:6]) in " ".join(out.split())
    assert "(default: " in out
    # the parser is ours for the duration of the call only
    assert rl_zoo3.train.argparse is argparse
    assert rl_zoo3.enjoy.argparse is argparse


def test_cli_zoo_error_names_our_command(capsys):
    with pytest.raises(SystemExit) as error:
        cli.main(["tune", "--algo", "no_such_algo"])
    assert error.value.code == 2
    assert "sb3-robust tune: error: argument --algo" in capsys.readouterr().err


@pytest.mark.parametrize("script", ["train", "enjoy"])
def test_zoo_scripts_build_a_bare_parser(script):
    """cli._our_parser relies on rl_zoo3's train()/enjoy() building ``argparse.ArgumentParser()`` through the name
    ``argparse`` of their module (rl_zoo3 2.9.2): if upstream changes that, our help and prog are silently lost."""
    import importlib

    import rl_zoo3

    module = importlib.import_module(f"rl_zoo3.{script}")
    source = inspect.getsource(getattr(module, script))
    assert module.argparse is argparse and "parser = argparse.ArgumentParser()" in source, (
        f"rl_zoo3 {rl_zoo3.__version__}: {script}() no longer builds `parser = argparse.ArgumentParser()`; "
        "update sb3_robust/zoo/cli.py::_our_parser"
    )


def test_cli_unknown_command(capsys):
    with pytest.raises(SystemExit) as error:
        cli.main(["bogus"])
    assert error.value.code != 0
    assert "bogus" in capsys.readouterr().err


def test_wheel_ships_the_zoo_configs(tmp_path):
    """A non-editable install finds zoo_configs/: the wheel carries them as sb3_robust/zoo_configs/*.yml.

    The wheel is built from a copy of the sources in tmp_path: nothing is written into the repository."""
    import zipfile

    repo = Path(__file__).resolve().parents[1]
    build_artifacts = {path.name for path in repo.iterdir() if path.name in ("build", "dist") or path.suffix == ".egg-info"}
    source = tmp_path / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(repo / name, source / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("sb3_robust", "zoo_configs"):
        shutil.copytree(repo / name, source / name, ignore=ignore)
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "wheels"), str(source)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    (wheel,) = (tmp_path / "wheels").glob("sb3_robust-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for config in (repo / "zoo_configs").glob("*.yml"):
        assert f"sb3_robust/zoo_configs/{config.name}" in names
    assert "sb3_robust/py.typed" in names
    assert "sb3_robust/version.txt" in names
    # every module of the package (pyproject lists the packages one by one: a new folder must be added there)
    modules = {path.relative_to(repo).as_posix() for path in (repo / "sb3_robust").rglob("*.py")}
    assert modules - set(names) == set()
    after = {path.name for path in repo.iterdir() if path.name in ("build", "dist") or path.suffix == ".egg-info"}
    assert after == build_artifacts, f"the build wrote {sorted(after - build_artifacts)} into {repo}"


# ---------------------------------------------------------------------------------------------
# CLI: every error is one line, before training
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory) -> Path:
    """Model files and checkpoints that ``train -i`` / ``--resume`` must refuse, and the empty run folders that
    tuning used to leave behind (for ``enjoy``)."""
    from stable_baselines3 import TD3
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_robust.common.checkpoints import save_checkpoint

    root = tmp_path_factory.mktemp("bad_files")
    TD3("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, buffer_size=100).save(root / "td3.zip")
    model = ActionRobustDDPG("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, buffer_size=100)
    model.save(root / "ar_ddpg.zip")
    data = (root / "ar_ddpg.zip").read_bytes()
    (root / "truncated.zip").write_bytes(data[: len(data) // 2])
    (root / "text.zip").write_text("not a zip")
    for name, part in [("no_buffer", "replay_buffer.pkl"), ("no_model", "model.zip"), ("bad_state", None)]:
        checkpoint = save_checkpoint(model, root / name / "checkpoints", env_name="Pendulum-v1")
        if part is not None:
            (checkpoint / part).unlink()
        else:
            (checkpoint / "state.json").write_text("{not json")
    normalized = ActionRobustDDPG(
        "MlpPolicy", VecNormalize(make_vec_env("Pendulum-v1")), policy_kwargs={"net_arch": [8]}, buffer_size=100
    )
    checkpoint = save_checkpoint(normalized, root / "no_stats" / "checkpoints", env_name="Pendulum-v1")
    (checkpoint / "Pendulum-v1" / "vecnormalize.pkl").unlink()
    for run in (1, 2):
        (root / "tuned" / "ar_ddpg" / f"Pendulum-v1_{run}").mkdir(parents=True)
    return root


_TRAIN = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "--eval-freq", "-1", "-f", "{logs}"]
_TUNE = ["tune", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "--storage", "{logs}/study.log", "-f", "{logs}"]
_ENJOY = ["enjoy", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "--no-render", "-n", "5"]
_N = ["-n", "20000"]  # above the config's warm-up: no warning on stderr

CLI_ERRORS = [
    # -n <= 0: rl_zoo3 reads it as "not given" and trains the config's whole budget
    ([*_TRAIN, "-n", "0"], "argument -n/--n-timesteps: must be >= 1, got 0"),
    ([*_TRAIN, "-n", "-5"], "argument -n/--n-timesteps: must be >= 1, got -5"),
    ([*_TRAIN, "--n-timesteps=-1"], "argument -n/--n-timesteps: must be >= 1, got -1"),
    ([*_TUNE, "-n", "-1"], "argument -n/--n-timesteps: must be >= 1, got -1"),
    # -params: out of range, wrong type, unknown key, unparseable; train and tune
    ([*_TRAIN, *_N, "-params", "alpha:1.5"], "argument -params: alpha must be in [0, 1], got 1.5"),
    ([*_TRAIN, *_N, "-params", "n_actor_steps:0"], "argument -params: n_actor_steps must be in [1, inf), got 0"),
    ([*_TRAIN, *_N, "-params", "alpha:'x'"], "argument -params: alpha must be a number, got 'x'"),
    ([*_TRAIN, *_N, "-params", "bogus:1"], "argument -params: unknown key 'bogus': ActionRobustDDPG has no argument"),
    ([*_TRAIN, *_N, "-params", "alpha:foo"], "argument -params: alpha: the value 'foo' is not a Python value"),
    ([*_TRAIN, *_N, "-params", "alpha:(1,"], "argument -params: alpha: the value '(1,' is not a Python value"),
    ([*_TRAIN, *_N, "-params", "alpha"], "argument -params: expected KEY:VALUE (e.g. alpha:0.1), got 'alpha'"),
    ([*_TUNE, *_N, "-params", "alpha:1.5"], "argument -params: alpha must be in [0, 1], got 1.5"),
    ([*_TUNE, *_N, "-params", "bogus:1"], "argument -params: unknown key 'bogus'"),
    ([*_TUNE, *_N, "-params", "alpha:foo"], "argument -params: alpha: the value 'foo' is not a Python value"),
    # -i: a missing file, not a zip, another algorithm's model, a damaged one
    ([*_TRAIN, *_N, "-i", "{root}/none.zip"], "argument -i/--trained-agent: no file '{root}/none.zip'"),
    ([*_TRAIN, *_N, "-i", "{root}/no_model"], "argument -i/--trained-agent: no file '{root}/no_model'"),
    ([*_TRAIN, *_N, "-i", "{root}/td3.zip"], "-i/--trained-agent: '{root}/td3.zip' is not a model of ActionRobustDDPG"),
    ([*_TRAIN, *_N, "-i", "{root}/truncated.zip"], "argument -i/--trained-agent: '{root}/truncated.zip' is truncated"),
    ([*_TRAIN, *_N, "-i", "{root}/text.zip"], "argument -i/--trained-agent: '{root}/text.zip' is not an SB3 model"),
    # --resume: a checkpoint missing a part it needs, or unreadable
    ([*_TRAIN, *_N, "--resume", "{root}/no_buffer"], "lacks the replay buffer (replay_buffer.pkl)"),
    ([*_TRAIN, *_N, "--resume", "{root}/no_model"], "lacks the model (model.zip)"),
    (
        [*_TRAIN, *_N, "-i", "{root}/no_buffer/checkpoints/step_000000000000/model.zip"],
        "argument -i/--trained-agent: checkpoint '{root}/no_buffer/checkpoints/step_000000000000' lacks the replay",
    ),
    ([*_TRAIN, *_N, "--resume", "{root}/no_stats"], "lacks the VecNormalize statistics (Pendulum-v1/vecnormalize.pkl)"),
    ([*_TRAIN, *_N, "--resume", "{root}/bad_state"], "argument --resume: checkpoint '{root}/bad_state/checkpoints/step_"),
    ([*_TRAIN, *_N, "--resume", "{root}/none"], "argument --resume: no checkpoint in '{root}/none'"),
    ([*_TRAIN, *_N, "--keep-checkpoints", "0"], "argument --keep-checkpoints: must be >= 1, got 0"),
    # enjoy after tune: only empty run folders
    ([*_ENJOY, "-f", "{root}/tuned"], "argument -f/--folder: no trained ar_ddpg model for Pendulum-v1 in '{root}/tuned/"),
    ([*_ENJOY, "-f", "{root}/tuned", "--exp-id", "2"], "argument --exp-id: the run folder '{root}/tuned/ar_ddpg/Pendulum"),
    ([*_ENJOY, "-f", "{root}/tuned", "--exp-id", "7"], "Pendulum-v1_7' does not exist (Pendulum-v1.zip; no run holds one)"),
    ([*_ENJOY, "-f", "{logs}"], "no trained ar_ddpg model for Pendulum-v1 in '{logs}/ar_ddpg': it has no run"),
    # argparse's own errors
    ([*_TRAIN, "--algo", "nope"], "argument --algo: invalid choice: 'nope'"),
    ([*_ENJOY, "--exp-id", "x"], "argument --exp-id: invalid int value: 'x'"),
]


@pytest.mark.parametrize(
    ("argv", "message"), CLI_ERRORS, ids=[" ".join(row[0][:1] + row[0][8:]).replace("{root}/", "") for row in CLI_ERRORS]
)
def test_cli_errors_are_one_line(bad_files, tmp_path, argv, message, monkeypatch, capsys):
    """Each bad argument ends in one line ``sb3-robust COMMAND: error: ...`` naming it, status 2, before training."""
    from rl_zoo3.exp_manager import ExperimentManager

    def no_training(*args: object, **kwargs: object) -> None:
        raise AssertionError("the run reached training")

    for name in ("learn", "objective"):
        monkeypatch.setattr(ExperimentManager, name, no_training)
    monkeypatch.setattr(RobustExperimentManager, "learn", no_training)
    root, logs = str(bad_files), str(tmp_path / "logs")
    argv = [arg.format(root=root, logs=logs) for arg in argv]
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert exit_info.value.code == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"sb3-robust {argv[0]}: error: "), err
    assert message.format(root=root, logs=logs) in lines[0], err
    # nothing was created for the run
    assert not list(Path(logs).glob("ar_ddpg/Pendulum-v1_*"))


def test_cli_enjoy_takes_the_latest_run_with_a_model(tmp_path, capsys):
    """After ``tune`` (run folders without a model above the trained one), ``enjoy`` replays the trained run."""
    run = tmp_path / "logs" / "ar_ddpg" / "Pendulum-v1_1"
    run.mkdir(parents=True)
    ActionRobustDDPG("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, buffer_size=100).save(
        run / "Pendulum-v1.zip"
    )
    for empty in (2, 3):
        (tmp_path / "logs" / "ar_ddpg" / f"Pendulum-v1_{empty}").mkdir()
    cli.main(["enjoy", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-f", str(tmp_path / "logs"), "-n", "5", "--no-render"])
    out = capsys.readouterr().out
    assert f"Loading {run / 'Pendulum-v1.zip'}" in out
    assert "holds no Pendulum-v1.zip: loading run 1" in out
