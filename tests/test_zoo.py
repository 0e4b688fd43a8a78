"""Tests of the rl_zoo3 bridge: registration, shipped configs, optuna sampler/converter and the ``sb3-robust`` CLI."""

from __future__ import annotations

import inspect
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import optuna
import pandas as pd
import pytest
import yaml
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState
from stable_baselines3 import TD3

import sb3_robust  # noqa: F401  (registers DoubleIntegrator-v0)
from sb3_robust import ActionRobustDDPG
from sb3_robust.zoo import ALGOS, cli, config_path, register_zoo
from sb3_robust.zoo.samplers import convert_ar_ddpg_params, sample_ar_ddpg_params

CONFIG_DIR = Path(config_path("ar_ddpg")).parent
CONFIG_FILES = sorted(CONFIG_DIR.glob("*.yml"))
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
# Tiny networks for everything the CLI trains (rl_zoo3 evaluates this -params string itself)
TINY = ["learning_starts:50", "policy_kwargs:dict(net_arch=[16])"]
TIMEOUT = 120


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------


def _cli() -> list[str]:
    script = Path(sys.executable).parent / "sb3-robust"
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-m", "sb3_robust.zoo.cli"]


def run_cli(args: list[str], cwd: Path, timeout: float = TIMEOUT) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.run([*_cli(), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)


def _explain(result: subprocess.CompletedProcess) -> str:
    return f"returncode {result.returncode}\n--- stdout ---\n{result.stdout[-4000:]}\n--- stderr ---\n{result.stderr[-4000:]}"


def _config_blocks() -> list[tuple[str, str, dict[str, Any]]]:
    blocks = []
    for path in CONFIG_FILES:
        with open(path) as file:
            content = yaml.safe_load(file)
        for env_id, block in content.items():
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
    assert rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER["ar_ddpg"] is convert_ar_ddpg_params


def test_config_path():
    path = config_path("ar_ddpg")
    assert path.is_file()
    assert path.name == "ar_ddpg.yml"
    assert not config_path("no_such_algo").exists()


def test_every_config_has_an_algorithm():
    assert CONFIG_FILES, f"no configs in {CONFIG_DIR}"
    assert sorted(path.stem for path in CONFIG_FILES) == sorted(ALGOS)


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
    # Every remaining key goes straight to the constructor: a typo would only fail at train time
    accepted = set(inspect.signature(cls.__init__).parameters)
    assert set(kwargs) <= accepted, f"unknown constructor arguments {sorted(set(kwargs) - accepted)}"
    kwargs["buffer_size"] = 1000
    # An env object, not the id: SB3 makes ids with render_mode="rgb_array" (see test_env_id_string_double_integrator)
    model = cls(block["policy"], gym.make(env_id), **kwargs, _init_setup_model=True)
    for key in ("mixture", "alpha", "n_actor_steps"):
        if key in block:
            assert getattr(model, key) == block[key]
    if "net_arch" in block.get("policy_kwargs", {}):
        assert model.policy.net_arch == block["policy_kwargs"]["net_arch"]
    model.env.close()


@pytest.mark.filterwarnings("ignore:.*render_mode:UserWarning")
def test_env_id_string_double_integrator():
    """``ActionRobustDDPG("MlpPolicy", "DoubleIntegrator-v0")``, the SB3 idiom, builds the env from its id."""
    model = ActionRobustDDPG("MlpPolicy", "DoubleIntegrator-v0", buffer_size=1000, policy_kwargs={"net_arch": [16]})
    model.env.close()


def test_sampler_and_converter():
    """The sampler's and the converter's constructor arguments agree, and both build an ActionRobustDDPG."""
    env = gym.make("Pendulum-v1")
    additional_args = {"using_her_replay_buffer": False, "her_kwargs": {}}

    def objective(trial: optuna.Trial) -> float:
        sampled = sample_ar_ddpg_params(trial, n_actions=1, n_envs=1, additional_args=additional_args)
        assert {"alpha", "n_actor_steps", "gamma", "batch_size", "learning_rate", "tau", "policy_kwargs"} <= set(sampled)
        assert 0.0 <= sampled["alpha"] <= 0.3
        assert 1 <= sampled["n_actor_steps"] <= 10
        assert {"alpha", "n_actor_steps"} <= set(trial.params)
        converted = convert_ar_ddpg_params(trial.params)
        # The zoo turns noise_type/noise_std into action_noise; everything else must match the sampler's
        noise_type, noise_std = converted.pop("noise_type", None), converted.pop("noise_std", None)
        action_noise = sampled.pop("action_noise", None)
        assert (action_noise is None) == (noise_type is None)
        assert (noise_std is None) == (noise_type is None)  # both dropped when there is no noise
        assert converted == sampled
        for kwargs in (sampled, converted):
            model = ActionRobustDDPG("MlpPolicy", env, **kwargs, buffer_size=1000)
            assert model.alpha == trial.params["alpha"]
            assert model.n_actor_steps == trial.params["n_actor_steps"]
        return 0.0

    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    study.optimize(objective, n_trials=3)
    assert [trial.state for trial in study.trials] == [TrialState.COMPLETE] * 3
    env.close()


# ---------------------------------------------------------------------------------------------
# CLI: train, enjoy, tune, --trial-id
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """``sb3-robust train`` without -conf on Pendulum-v1: (cwd, run folder, process result)."""
    cwd = tmp_path_factory.mktemp("train")
    args = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "200", "-f", "logs", "--seed", "3"]
    args += ["--eval-freq", "100", "--eval-episodes", "1", "-params", *TINY]
    result = run_cli(args, cwd)
    return cwd, cwd / "logs" / "ar_ddpg" / "Pendulum-v1_1", result


def test_cli_train_uses_our_config(trained_run):
    _, run_dir, result = trained_run
    assert result.returncode == 0, _explain(result)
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
    assert model.learning_starts == 50
    assert model.policy.net_arch == [16]
    assert model.num_timesteps == 200


def test_cli_enjoy(trained_run):
    cwd, _, train_result = trained_run
    assert train_result.returncode == 0, _explain(train_result)
    result = run_cli(["enjoy", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-f", "logs", "-n", "20", "--no-render"], cwd)
    assert result.returncode == 0, _explain(result)


@pytest.fixture(scope="module")
def optimized_study(tmp_path_factory):
    """A 2-trial ``train -optimize`` on Pendulum-v1 with journal storage: (cwd, storage file, process result)."""
    cwd = tmp_path_factory.mktemp("optimize")
    args = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "100", "-optimize", "--n-trials", "2"]
    args += ["--storage", "x.log", "--study-name", "s", "--n-evaluations", "1", "--eval-episodes", "1", "--seed", "0"]
    args += ["-params", *TINY]
    return cwd, cwd / "x.log", run_cli(args, cwd)


def test_cli_optimize(optimized_study):
    _, storage, result = optimized_study
    assert result.returncode == 0, _explain(result)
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
    args = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "100", "--storage", "x.log", "--study-name", "s"]
    args += ["--trial-id", str(trial_id), "-f", folder]
    return run_cli(args, cwd), cwd / folder / "ar_ddpg" / "Pendulum-v1_1" / "Pendulum-v1.zip"


def test_cli_trial_id(optimized_study):
    """--trial-id retrains with a stored trial's parameters (through our converter)."""
    cwd, storage, optimize_result = optimized_study
    assert optimize_result.returncode == 0, _explain(optimize_result)
    trial_id, params = _add_fixed_trial(storage, noise_type="normal", noise_std=0.2, alpha=0.25, n_actor_steps=4)
    result, model_file = _train_trial(cwd, trial_id, "logs3")
    assert result.returncode == 0, _explain(result)
    model = ActionRobustDDPG.load(model_file, device="cpu")
    assert model.alpha == params["alpha"]
    assert model.n_actor_steps == params["n_actor_steps"]
    assert model.batch_size == 2 ** params["batch_size_pow"]
    assert model.gamma == pytest.approx(1 - params["one_minus_gamma"])
    assert model.policy.net_arch == [64, 64]


def test_cli_trial_id_without_noise(optimized_study):
    cwd, storage, optimize_result = optimized_study
    assert optimize_result.returncode == 0, _explain(optimize_result)
    trial_id, params = _add_fixed_trial(storage, noise_type=None, alpha=0.2, n_actor_steps=2)
    result, model_file = _train_trial(cwd, trial_id, "logs_no_noise")
    assert result.returncode == 0, _explain(result)
    assert ActionRobustDDPG.load(model_file, device="cpu").alpha == params["alpha"]


def test_cli_trial_id_zero_uses_the_trial(optimized_study):
    """rl_zoo3 2.9.2 tests ``if ... and self.trial_id:`` and ignores trial 0; our bridge honours it."""
    cwd, storage, optimize_result = optimized_study
    assert optimize_result.returncode == 0, _explain(optimize_result)
    result, model_file = _train_trial(cwd, 0, "logs_trial0")
    assert result.returncode == 0, _explain(result)
    assert model_file.is_file()
    params = _load_study(storage, "s").trials[0].params
    model = ActionRobustDDPG.load(model_file, device="cpu")
    assert (model.alpha, model.n_actor_steps) == (params["alpha"], params["n_actor_steps"])


def test_cli_tune_is_train_optimize(monkeypatch):
    """``sb3-robust tune`` hands ``train -optimize`` (once) and our config to rl_zoo3."""
    calls = []
    monkeypatch.setattr(cli, "_run_zoo", lambda script, argv: calls.append((script, argv)))
    cli.main(["tune", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "--n-trials", "1"])
    cli.main(["tune", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-optimize", "-conf", "mine.yml"])
    (script, argv), (_, argv_with_conf) = calls
    assert script == "train"
    assert argv.count("-optimize") == 1
    assert argv[argv.index("--conf-file") + 1] == str(config_path("ar_ddpg"))
    assert argv_with_conf.count("-optimize") == 1
    assert "--conf-file" not in argv_with_conf  # the user's -conf wins


@pytest.mark.slow
def test_cli_tune(tmp_path):
    """A real 1-trial ``sb3-robust tune``."""
    args = ["tune", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "100", "--n-trials", "1", "--storage", "t.log"]
    args += ["--study-name", "t", "--n-evaluations", "1", "--eval-episodes", "1", "--seed", "0", "-params", *TINY]
    result = run_cli(args, tmp_path)
    assert result.returncode == 0, _explain(result)
    study = _load_study(tmp_path / "t.log", "t")
    assert [trial.state for trial in study.trials] == [TrialState.COMPLETE]
    assert {"alpha", "n_actor_steps"} <= set(study.trials[0].params)


# ---------------------------------------------------------------------------------------------
# CLI: robustness
# ---------------------------------------------------------------------------------------------

ROBUST_ENV = "InvertedPendulum-v5"


@pytest.fixture(scope="module")
def robustness_models(tmp_path_factory):
    """A tiny ActionRobustDDPG zip, a stock TD3 zip and a fake zoo run folder, all on InvertedPendulum-v5."""
    root = tmp_path_factory.mktemp("robustness")
    tiny = {"policy_kwargs": {"net_arch": [16]}, "buffer_size": 1000, "seed": 0}
    ar_ddpg = ActionRobustDDPG("MlpPolicy", ROBUST_ENV, learning_starts=50, **tiny).learn(150)
    ar_ddpg.save(root / "ar_ddpg.zip")
    TD3("MlpPolicy", ROBUST_ENV, **tiny).save(root / "td3.zip")
    run_dir = root / "logs" / "ar_ddpg" / f"{ROBUST_ENV}_1"
    run_dir.mkdir(parents=True)
    ar_ddpg.save(run_dir / f"{ROBUST_ENV}.zip")
    return root, run_dir


def _robustness_args(*models: str, out: str = "out") -> list[str]:
    args = ["robustness", "--env", ROBUST_ENV]
    for model in models:
        args += ["--model", model]
    grid = ["--masses", "0.5", "1", "2", "--noise", "0", "0.5", "--episodes", "1", "--noise-episodes", "1"]
    return [*args, *grid, "--out", out]


def test_cli_robustness(robustness_models):
    """Two zips (ours and stock TD3) and a zoo run folder, in one run."""
    root, run_dir = robustness_models
    models = (f"ar_ddpg={root / 'ar_ddpg.zip'}", f"td3={root / 'td3.zip'}", f"zoo:ar_ddpg={run_dir}")
    result = run_cli(_robustness_args(*models), root)
    assert result.returncode == 0, _explain(result)
    out = root / "out"
    for name in ("episodes.csv", "summary.csv", "robustness.csv", "mass_sweep.png", "noise_heatmap.png"):
        assert (out / f"robustness_{name}").is_file(), name
    episodes = pd.read_csv(out / "robustness_episodes.csv")
    assert set(episodes["model"]) == {"ar_ddpg", "td3", "zoo"}
    # 3 models x 3 masses x 2 noise levels x 1 episode
    assert len(episodes) == 18
    assert sorted(episodes["mass_scale"].unique()) == [0.5, 1.0, 2.0]
    assert sorted(episodes["noise_prob"].unique()) == [0.0, 0.5]
    # The run folder holds the same model as ar_ddpg.zip, and every model sees the same seeds: same returns
    by_model = {name: group["return"].to_numpy() for name, group in episodes.groupby("model")}
    assert list(by_model["zoo"]) == list(by_model["ar_ddpg"])


@pytest.mark.parametrize(
    "specs",
    [("no_equal_sign.zip",), ("not_an_algo=model.zip",), ("a:ar_ddpg={zip}", "a:ar_ddpg={zip}")],
    ids=["no-equal-sign", "unknown-algo", "duplicate-name"],
)
def test_cli_robustness_bad_model(robustness_models, tmp_path, capsys, specs):
    root, _ = robustness_models
    args = _robustness_args(*(spec.format(zip=root / "ar_ddpg.zip") for spec in specs), out=str(tmp_path / "out"))
    with pytest.raises(SystemExit) as error:
        cli.robustness(args[1:])
    assert error.value.code != 0
    assert "--model" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_cli_robustness_missing_model(tmp_path, capsys):
    args = _robustness_args(f"ar_ddpg={tmp_path / 'missing.zip'}", out=str(tmp_path / "out"))[1:]
    with pytest.raises((SystemExit, FileNotFoundError)) as error:
        cli.robustness(args)
    if error.type is SystemExit:
        assert error.value.code != 0
    assert "missing.zip" in str(error.value) + capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------
# CLI: usage
# ---------------------------------------------------------------------------------------------


def test_cli_no_arguments(tmp_path):
    """The console script itself, without arguments: usage and a non-zero exit."""
    result = run_cli([], tmp_path)
    assert result.returncode != 0
    assert "usage" in (result.stdout + result.stderr).lower()


def test_cli_help(capsys):
    with pytest.raises(SystemExit) as error:
        cli.main(["--help"])
    assert error.value.code == 0
    assert "usage" in capsys.readouterr().out.lower()


def test_cli_unknown_command(capsys):
    with pytest.raises(SystemExit) as error:
        cli.main(["bogus"])
    assert error.value.code != 0
    assert "bogus" in capsys.readouterr().err


def test_wheel_ships_the_zoo_configs(tmp_path):
    """A non-editable install finds zoo_configs/: the wheel carries them as sb3_robust/zoo_configs/*.yml."""
    import zipfile

    repo = Path(__file__).resolve().parents[1]
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(repo)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    (wheel,) = tmp_path.glob("sb3_robust-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for config in (repo / "zoo_configs").glob("*.yml"):
        assert f"sb3_robust/zoo_configs/{config.name}" in names
    assert "sb3_robust/py.typed" in names
    assert "sb3_robust/version.txt" in names
