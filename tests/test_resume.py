"""
Resumable training: ``--save-freq`` checkpoints (model, replay buffer, VecNormalize statistics, counters) written
atomically, a SIGKILLed run resumed with ``--resume`` (same step counter and buffer, no second warm-up), and the
zoo's saves made atomic. The kill test is marked ``crash`` (``make test-crash`` and CI run it, ``make test`` does
not).
"""

import argparse
import csv
import os
import signal
import subprocess
import time
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch as th
from helpers import _cli, explain
from stable_baselines3 import TD3
from stable_baselines3.common import save_util
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_robust import CVaRReinforce, RobustDQN
from sb3_robust.common.callbacks import DivergenceGuard
from sb3_robust.common.checkpoints import (
    ResumableCheckpoint,
    latest_checkpoint,
    load_checkpoint,
    read_checkpoint_state,
    save_checkpoint,
)
from sb3_robust.zoo import config_path, register_zoo
from sb3_robust.zoo.experiment import (
    AtomicEvalCallback,
    AtomicSaveVecNormalizeCallback,
    RobustExperimentManager,
    RunOptions,
    run_options,
)

TOTAL = 1400
LEARNING_STARTS = 200
TRAIN = [
    "train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", str(TOTAL), "--save-freq", "300",
    "--eval-freq", "-1", "--seed", "0", "-f", "logs", "-params", "policy_kwargs:dict(net_arch=[16])",
    f"learning_starts:{LEARNING_STARTS}", "buffer_size:5000", "batch_size:32", "n_actor_steps:2",
]  # fmt: skip


def _monitor_rows(run: Path) -> list[list[str]]:
    with open(run / "0.monitor.csv") as handle:
        return list(csv.reader(handle))[2:]  # past the JSON header line and the column names


@pytest.mark.crash
def test_killed_run_resumes_from_its_checkpoint(tmp_path):
    """SIGKILL a ``--save-freq`` run, resume it with ``--resume``: the step counter, the gradient steps and the
    replay buffer continue from the checkpoint, with no second warm-up, in the same run folder."""
    env = dict(os.environ, MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    run = tmp_path / "logs" / "ar_ddpg" / "Pendulum-v1_1"
    first = subprocess.Popen([*_cli(), *TRAIN], cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 180
    while not list((run / "checkpoints").glob("step_00000000060*")):  # the checkpoint at step 600
        assert first.poll() is None, first.communicate()[0][-3000:]
        assert time.monotonic() < deadline, "no checkpoint in time"
        time.sleep(0.1)
    first.send_signal(signal.SIGKILL)
    first.wait()
    checkpoint = latest_checkpoint(run)
    state = read_checkpoint_state(checkpoint)
    assert 600 <= state["num_timesteps"] < TOTAL and not (run / "Pendulum-v1.zip").exists()
    with open(checkpoint / "replay_buffer.pkl", "rb") as handle:
        saved_buffer: ReplayBuffer = save_util.pickle.load(handle)
    rows_before = _monitor_rows(run)

    resumed = subprocess.run(
        [*_cli(), *TRAIN, "--resume", str(run), "--save-replay-buffer"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert resumed.returncode == 0, explain(resumed)
    assert f"at step {state['num_timesteps']}: {TOTAL - state['num_timesteps']} steps to go" in resumed.stdout
    assert not (tmp_path / "logs" / "ar_ddpg" / "Pendulum-v1_2").exists()  # the same run, in its folder
    from sb3_robust import ActionRobustDDPG

    final = ActionRobustDDPG.load(run / "Pendulum-v1.zip")
    assert final.num_timesteps == TOTAL
    # one train() per env step past the warm-up, each making the same number of gradient steps
    per_train = state["n_updates"] // (state["num_timesteps"] - LEARNING_STARTS)
    assert per_train * (state["num_timesteps"] - LEARNING_STARTS) == state["n_updates"]
    assert final._n_updates == state["n_updates"] + per_train * (TOTAL - state["num_timesteps"])  # no warm-up
    final.load_replay_buffer(run / "replay_buffer.pkl")
    buffer = final.replay_buffer
    assert buffer.pos == state["buffer_pos"] + TOTAL - state["num_timesteps"]
    for name in ("observations", "actions", "rewards", "next_observations", "dones"):
        np.testing.assert_array_equal(
            getattr(buffer, name)[: saved_buffer.pos], getattr(saved_buffer, name)[: saved_buffer.pos]
        )
    # the monitor file is appended to, not truncated
    rows_after = _monitor_rows(run)
    assert rows_after[: len(rows_before)] == rows_before and len(rows_after) > len(rows_before)
    # the resumed run wrote its own checkpoints, further on
    assert read_checkpoint_state(latest_checkpoint(run))["num_timesteps"] > state["num_timesteps"]


def test_resume_of_another_algorithm_is_refused(tmp_path, capsys):
    model = TD3("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [16]}, learning_starts=10)
    model.learn(20)
    save_checkpoint(model, tmp_path / "run" / "checkpoints")
    from sb3_robust.zoo import cli

    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "--resume", str(tmp_path / "run")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "argument --resume: the checkpoint" in err and "is of TD3, not of --algo ar_ddpg" in err


def _vec_normalized(env_id: str, n_envs: int = 1) -> VecNormalize:
    return VecNormalize(make_vec_env(env_id, n_envs=n_envs, seed=0))


def test_checkpoint_round_trip_keeps_the_extra_state(tmp_path):
    """RobustDQN with the worst-fraction buffer (its staged episodes), VecNormalize statistics and the counters."""
    model = RobustDQN(
        "MlpPolicy", _vec_normalized("CartPole-v1", 2), policy_kwargs={"net_arch": [16]}, learning_starts=50,
        buffer_size=2000, worst_fraction=0.5, worst_fraction_episodes=4, adversary_budget=0.05, seed=0,
    )  # fmt: skip
    model.learn(400)
    path = save_checkpoint(model, tmp_path / "checkpoints", env_name="CartPole-v1")
    assert latest_checkpoint(tmp_path) == path and path.name == f"step_{model.num_timesteps:012d}"
    loaded = load_checkpoint(path, RobustDQN, env=make_vec_env("CartPole-v1", n_envs=2, seed=1))
    assert (loaded.num_timesteps, loaded._n_updates, loaded._episode_num) == (
        model.num_timesteps, model._n_updates, model._episode_num,
    )  # fmt: skip
    for name in ("observations", "actions", "rewards", "dones"):
        np.testing.assert_array_equal(getattr(loaded.replay_buffer, name), getattr(model.replay_buffer, name))
    assert loaded.replay_buffer.pos == model.replay_buffer.pos
    for name in ("n_transitions_added", "n_episodes_ranked", "n_episodes_admitted", "n_transitions_admitted"):
        assert getattr(loaded.replay_buffer, name) == getattr(model.replay_buffer, name) > 0, name
    assert [len(e) for e in loaded.replay_buffer.staged] == [len(e) for e in model.replay_buffer.staged]
    assert [len(e) for e in loaded.replay_buffer.finished] == [len(e) for e in model.replay_buffer.finished]
    normalize = loaded.get_vec_normalize_env()
    assert normalize is not None
    np.testing.assert_array_equal(normalize.obs_rms.mean, model.get_vec_normalize_env().obs_rms.mean)
    for key, value in model.policy.state_dict().items():
        th.testing.assert_close(loaded.policy.state_dict()[key], value, rtol=0, atol=0)
    # continuing: the counter goes on and gradient steps are made at once (the warm-up is passed)
    updates = loaded._n_updates
    loaded.learn(20, reset_num_timesteps=False)
    assert loaded.num_timesteps >= model.num_timesteps + 20
    assert loaded._n_updates > updates


def test_on_policy_checkpoint_keeps_the_lagrange_multiplier(tmp_path):
    model = CVaRReinforce(
        "MlpPolicy", "CartPole-v1", n_episodes_per_update=2, threshold=-100.0, lagrange_init=0.7,
        policy_kwargs={"net_arch": [16]}, seed=0,
    )  # fmt: skip
    model.learn(300)
    assert float(model.lagrange_multiplier) > 0  # λ is state that a fresh model would not have
    path = save_checkpoint(model, tmp_path)
    assert not (path / "replay_buffer.pkl").exists()
    loaded = load_checkpoint(path, CVaRReinforce, env=make_vec_env("CartPole-v1", n_envs=1))
    assert loaded.num_timesteps == model.num_timesteps
    assert float(loaded.lagrange_multiplier) == float(model.lagrange_multiplier)
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.num_timesteps > model.num_timesteps


def test_failed_checkpoint_leaves_the_previous_one(tmp_path, monkeypatch):
    model = TD3("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [16]}, learning_starts=10, seed=0)
    model.learn(30)
    previous = save_checkpoint(model, tmp_path)
    model.learn(30, reset_num_timesteps=False)

    def broken(path: object) -> None:
        Path(str(path)).write_bytes(b"half a buffer")
        raise KeyboardInterrupt  # a kill mid-save, as far as this process can tell

    monkeypatch.setattr(model, "save_replay_buffer", broken)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(model, tmp_path)
    assert latest_checkpoint(tmp_path) == previous
    assert sorted(p.name for p in tmp_path.iterdir()) == [previous.name]
    assert read_checkpoint_state(previous)["num_timesteps"] == 30


def test_resumable_checkpoint_frequency_and_keep(tmp_path):
    model = TD3("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=2), policy_kwargs={"net_arch": [16]}, learning_starts=10)
    model.learn(500, callback=ResumableCheckpoint(save_freq=100, save_path=tmp_path, keep=2))
    kept = sorted(p.name for p in tmp_path.iterdir())
    assert kept == ["step_000000000400", "step_000000000500"] or kept == ["step_000000000300", "step_000000000400"]
    with pytest.raises(ValueError, match="save_freq"):
        ResumableCheckpoint(save_freq=0, save_path=tmp_path)
    with pytest.raises(ValueError, match="keep"):
        save_checkpoint(model, tmp_path, keep=0)
    with pytest.raises(TypeError, match="save_path must be a path, got None"):
        ResumableCheckpoint(save_freq=10, save_path=None)
    with pytest.raises(TypeError, match="save_freq"):
        ResumableCheckpoint(save_freq="10", save_path=tmp_path)


def _manager(tmp_path: Path, **kwargs) -> RobustExperimentManager:
    register_zoo()
    return RobustExperimentManager(
        argparse.Namespace(), "ar_ddpg", "Pendulum-v1", str(tmp_path), n_timesteps=300,
        config=str(config_path("ar_ddpg")), **kwargs,
    )  # fmt: skip


@pytest.mark.parametrize("guard", [True, False])
def test_zoo_callbacks_are_atomic_and_guarded(tmp_path, guard):
    run_options(RunOptions(divergence_guard=guard))
    try:
        manager = _manager(tmp_path, save_freq=100, eval_freq=100)
        manager.setup_experiment()
    finally:
        run_options(RunOptions())
    kinds = [type(callback) for callback in manager.callbacks]
    assert ResumableCheckpoint in kinds and CheckpointCallback not in kinds
    assert AtomicEvalCallback in kinds and EvalCallback not in kinds
    assert (DivergenceGuard in kinds) == guard
    evaluation = next(c for c in manager.callbacks if isinstance(c, AtomicEvalCallback))
    assert isinstance(evaluation.callback_on_new_best, AtomicSaveVecNormalizeCallback)


def test_best_model_is_saved_atomically(tmp_path, monkeypatch):
    """A zoo algorithm (SB3's TD3, which saves in place): a save that fails mid-way keeps the last best model."""
    model = TD3("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [16]}, learning_starts=10, seed=0)
    callback = AtomicEvalCallback(
        make_vec_env("Pendulum-v1"), best_model_save_path=str(tmp_path), eval_freq=50, n_eval_episodes=1, verbose=0
    )
    model.learn(50, callback=callback)
    best = tmp_path / "best_model.zip"
    saved = best.read_bytes()
    callback.best_mean_reward = -np.inf  # the next evaluation is a new best

    def broken(*args: object, **kwargs: object) -> str:
        raise KeyboardInterrupt

    monkeypatch.setattr(save_util, "data_to_json", broken)
    with pytest.raises(KeyboardInterrupt):
        model.learn(50, callback=callback, reset_num_timesteps=False)
    assert best.read_bytes() == saved
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best_model.zip"]


def test_cli_train_stops_on_divergence(tmp_path):
    """``sb3-robust train`` with an exploding learning rate: one line naming the loss, status 1, no model saved."""
    from helpers import run_cli_here

    argv = [
        "train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "400", "--eval-freq", "-1", "-f", "logs",
        "--seed", "0", "-params", "policy_kwargs:dict(net_arch=[16])", "learning_starts:100", "learning_rate:1e10",
    ]  # fmt: skip
    result = run_cli_here(argv, tmp_path)
    assert result.returncode == 1, explain(result)
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("sb3-robust train: stopped, the run diverged: train/"), explain(result)
    assert "became" in last and "learning rate" in last, last
    assert not (tmp_path / "logs" / "ar_ddpg" / "Pendulum-v1_1" / "Pendulum-v1.zip").exists()
    # without the guard it trains on to the end, on NaN weights
    result = run_cli_here([*argv, "--no-divergence-guard"], tmp_path)
    assert result.returncode == 0, explain(result)
    from sb3_robust import ActionRobustDDPG

    weights = ActionRobustDDPG.load(tmp_path / "logs" / "ar_ddpg" / "Pendulum-v1_2" / "Pendulum-v1.zip").policy.parameters()
    assert not all(th.isfinite(p).all() for p in weights)


def test_diverging_trial_is_pruned(tmp_path, monkeypatch):
    """In a trial, a DivergenceError prunes the trial with its message, and the guard was among the callbacks."""
    import optuna
    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_robust.common.callbacks import DivergenceError

    seen = []

    def diverging(self, trial):
        seen.append(list(self.specified_callbacks))
        raise DivergenceError("train/critic_loss became nan at step 9", "train/critic_loss", float("nan"), 9)

    monkeypatch.setattr(ExperimentManager, "objective", diverging)
    manager = _manager(tmp_path, optimize_hyperparameters=True)
    trial = optuna.create_study().ask()
    with pytest.raises(optuna.TrialPruned, match="critic_loss became nan"):
        manager.objective(trial)
    assert seen == [["sb3_robust.common.callbacks.DivergenceGuard"]]
    assert trial.user_attrs["diverged"].startswith("train/critic_loss became nan")
    assert manager.specified_callbacks == []  # restored


def _finished_run(tmp_path: Path) -> tuple[Path, Path]:
    """A run folder as ``train --save-freq`` leaves it when it finished: checkpoints and the final model."""
    from sb3_robust import ActionRobustDDPG

    run = tmp_path / "logs" / "ar_ddpg" / "Pendulum-v1_1"
    model = ActionRobustDDPG("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, learning_starts=10, seed=0)
    model.learn(20)
    save_checkpoint(model, run / "checkpoints", env_name="Pendulum-v1")
    model.learn(20, reset_num_timesteps=False)
    model.save(run / "Pendulum-v1.zip")
    return run, run / "Pendulum-v1.zip"


@pytest.mark.parametrize("where", ["run", "checkpoint"])
def test_resume_of_a_finished_run_does_nothing(tmp_path, capsys, where):
    """``--resume`` of a run whose final model is there: one line saying so, status 0, the final model untouched
    (it used to retrain from the last checkpoint and replace it)."""
    from sb3_robust.zoo import cli

    run, final = _finished_run(tmp_path)
    saved = final.read_bytes()
    target = run if where == "run" else latest_checkpoint(run)
    argv = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "20", "-f", str(tmp_path / "logs")]
    cli.main([*argv, "--eval-freq", "-1", "--resume", str(target)])  # no SystemExit: status 0
    captured = capsys.readouterr()
    assert captured.out.strip() == (
        f"sb3-robust train: the run in {str(target)!r} has finished ({str(final)!r}): nothing to resume"
    )
    assert final.read_bytes() == saved
    assert sorted(p.name for p in run.parent.iterdir()) == ["Pendulum-v1_1"]


def test_load_checkpoint_refuses_a_missing_part(tmp_path):
    """The library's ``load_checkpoint`` checks the parts too (the CLI's cases are in tests/test_zoo.py)."""
    from sb3_robust.common.checkpoints import CheckpointError

    model = TD3("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, learning_starts=10)
    path = save_checkpoint(model, tmp_path)
    assert read_checkpoint_state(path)["vec_normalize"] is False
    (path / "replay_buffer.pkl").unlink()
    with pytest.raises(CheckpointError, match=r"lacks the replay buffer \(replay_buffer\.pkl\), which resuming"):
        load_checkpoint(path, TD3)


class _NaNReward(gymnasium.Wrapper):
    """A NaN reward at the 60th step."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.steps = 0

    def step(self, action: np.ndarray) -> tuple:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        return obs, float("nan") if self.steps == 60 else reward, terminated, truncated, info


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("guard", [True, False])
def test_no_divergence_guard_turns_the_algorithms_guard_off(tmp_path, guard):
    """``--no-divergence-guard`` (RunOptions(divergence_guard=False)): the model the zoo trains has its own guard
    off too (``model.divergence_guard = False``) and trains through a NaN reward; the saved model keeps the
    algorithm's default. Without the flag the zoo's guard stops the run, naming the reward."""
    from sb3_robust.common.callbacks import DivergenceError

    run_options(RunOptions(divergence_guard=guard))
    try:
        hyperparams = {"policy_kwargs": {"net_arch": [8]}, "learning_starts": 50}
        manager = _manager(tmp_path, hyperparams=hyperparams, log_interval=-1)
        model, _ = manager.setup_experiment()
    finally:
        run_options(RunOptions())
    assert model.divergence_guard is guard
    assert (DivergenceGuard in [type(c) for c in manager.callbacks]) == guard
    model.set_env(make_vec_env("Pendulum-v1", wrapper_class=_NaNReward))
    if guard:
        with pytest.raises(DivergenceError, match="reward from env 0 at step 60 is nan"):
            manager.learn(model)
        return
    manager.learn(model)
    assert model.num_timesteps == 300
    assert not all(th.isfinite(p).all() for p in model.policy.parameters())  # trained on the NaN
    manager.save_trained_model(model)
    from sb3_robust import ActionRobustDDPG

    assert ActionRobustDDPG.load(Path(manager.save_path) / "Pendulum-v1.zip").divergence_guard is True


def test_no_divergence_guard_in_a_trial(tmp_path, monkeypatch):
    """``tune --no-divergence-guard``: the trial's model (built by rl_zoo3's objective) has its guard off."""
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.utils import ALGOS

    seen = []

    def objective(self, trial):
        model = ALGOS[self.algo]("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, buffer_size=100)
        seen.append(model.divergence_guard)
        return 0.0

    monkeypatch.setattr(ExperimentManager, "objective", objective)
    algo_class = ALGOS["ar_ddpg"]
    import optuna

    for guard in (False, True):
        run_options(RunOptions(divergence_guard=guard))
        try:
            manager = _manager(tmp_path, optimize_hyperparameters=True)
        finally:
            run_options(RunOptions())
        manager.objective(optuna.create_study().ask())
    assert seen == [False, True]
    assert ALGOS["ar_ddpg"] is algo_class  # restored
