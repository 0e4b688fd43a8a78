"""
Checkpoints that a killed run resumes from: the model, its replay buffer, the ``VecNormalize`` statistics and the
counters, written together and atomically.

A checkpoint is a folder ``step_<num_timesteps>`` (zero-padded, so that names sort by step) holding
``model.zip``, ``replay_buffer.pkl`` (off-policy algorithms), ``<env name>/vecnormalize.pkl`` (when the env is
normalised; the place where rl_zoo3 looks for it beside a model) and ``state.json`` (the counters, written last).
The folder is written under a temporary name and renamed when complete, so a kill leaves either the previous
checkpoints or the new one, never a half-written one.

Resuming::

    from sb3_robust.common.checkpoints import latest_checkpoint, load_checkpoint

    model = load_checkpoint(latest_checkpoint("runs/hopper/checkpoints"), ActionRobustDDPG, env=env)
    model.learn(total_timesteps - model.num_timesteps, reset_num_timesteps=False)

``reset_num_timesteps=False`` keeps the step counter (and so the schedules and the warm-up, ``learning_starts``,
which is already passed); the replay buffer is the checkpoint's.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_robust.common.checks import check_int, check_str

#: prefix of a complete checkpoint folder; the step count follows, zero-padded to this many digits
CHECKPOINT_PREFIX = "step_"
STEP_DIGITS = 12
STATE_FILE = "state.json"
MODEL_FILE = "model.zip"
REPLAY_BUFFER_FILE = "replay_buffer.pkl"
VECNORMALIZE_FILE = "vecnormalize.pkl"


def checkpoint_state(model: BaseAlgorithm) -> dict[str, Any]:
    """
    The counters of a model that a resumed run must continue from (they are also in ``model.zip``; ``state.json``
    makes them readable without loading the model).

    :param model: the model
    :return: ``num_timesteps``, ``n_updates``, ``episode_num``, the algorithm's class and the replay buffer's
        fill (``buffer_pos``, ``buffer_full``; absent for on-policy algorithms)
    """
    # A MultiSeed (sb3_robust.multiseed) records the algorithm of its agents, and their seeds
    algorithm = getattr(model, "algorithm", type(model))
    state: dict[str, Any] = {
        "algorithm": f"{algorithm.__module__}.{algorithm.__qualname__}",
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(getattr(model, "_n_updates", 0)),
        "episode_num": int(getattr(model, "_episode_num", 0)),
        "time": time.time(),
    }
    if hasattr(model, "seeds"):
        state["seeds"] = [int(seed) for seed in model.seeds]
    buffer = getattr(model, "replay_buffer", None)
    if buffer is not None:
        state["buffer_pos"] = int(buffer.pos)
        state["buffer_full"] = bool(buffer.full)
    return state


def _has_replay_buffer(model: Any) -> bool:
    """An off-policy algorithm's (or a MultiSeed's) replay buffer, which a checkpoint keeps."""
    saves = isinstance(model, OffPolicyAlgorithm) or hasattr(model, "save_replay_buffer")
    return saves and getattr(model, "replay_buffer", None) is not None


def save_checkpoint(model: BaseAlgorithm, folder: str | os.PathLike, env_name: str = "env", keep: int = 2) -> Path:
    """
    Write a checkpoint of ``model`` into ``folder/step_<num_timesteps>``, atomically, and remove the older
    checkpoints beyond the ``keep`` newest.

    :param model: the model
    :param folder: the folder of checkpoints
    :param env_name: the sub-folder for ``vecnormalize.pkl`` (rl_zoo3's ``<env name>``)
    :param keep: how many checkpoints to keep (at least 1)
    :return: the checkpoint folder
    """
    check_int("keep", keep, low=1)
    check_str("env_name", env_name)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"{CHECKPOINT_PREFIX}{model.num_timesteps:0{STEP_DIGITS}d}"
    for debris in folder.glob(f".{CHECKPOINT_PREFIX}*"):  # a checkpoint a killed run did not finish
        shutil.rmtree(debris, ignore_errors=True)
    tmp = Path(tempfile.mkdtemp(dir=folder, prefix=f".{target.name}."))
    try:
        model.save(tmp / MODEL_FILE)
        if _has_replay_buffer(model):
            model.save_replay_buffer(tmp / REPLAY_BUFFER_FILE)  # type: ignore[attr-defined]
        vec_normalize = model.get_vec_normalize_env()
        if vec_normalize is not None:
            (tmp / env_name).mkdir()
            vec_normalize.save(str(tmp / env_name / VECNORMALIZE_FILE))
        # state.json last: a folder holding it is complete; it lists the parts a resumed run needs
        state = {**checkpoint_state(model), "env_name": env_name, "vec_normalize": vec_normalize is not None}
        (tmp / STATE_FILE).write_text(json.dumps(state, indent=2))
        os.chmod(tmp, 0o777 & ~_umask())
        if target.exists():  # the same step saved twice (a resumed run's first checkpoint): replace it
            shutil.rmtree(target)
        os.rename(tmp, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for old in _checkpoints(folder)[:-keep]:
        shutil.rmtree(old, ignore_errors=True)
    return target


def _umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _checkpoints(folder: Path) -> list[Path]:
    """The complete checkpoint folders in ``folder``, oldest first."""
    if not folder.is_dir():
        return []
    found = [
        path
        for path in folder.iterdir()
        if path.name.startswith(CHECKPOINT_PREFIX) and path.is_dir() and (path / STATE_FILE).is_file()
    ]
    return sorted(found, key=lambda path: path.name)


def latest_checkpoint(folder: str | os.PathLike) -> Path:
    """
    The newest complete checkpoint in ``folder`` (a folder of checkpoints, a run folder holding ``checkpoints/``,
    or a checkpoint itself).

    :param folder: where to look
    :return: the checkpoint folder
    :raises FileNotFoundError: when there is none
    """
    folder = Path(folder)
    if (folder / STATE_FILE).is_file():
        return folder
    for candidate in (folder / "checkpoints", folder):
        found = _checkpoints(candidate)
        if found:
            return found[-1]
    raise FileNotFoundError(
        f"no checkpoint in {str(folder)!r}: expected folders {CHECKPOINT_PREFIX}<steps> holding {STATE_FILE} "
        "(written by --save-freq / ResumableCheckpoint)"
    )


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed from: a part it needs is missing, or its ``state.json`` is unreadable."""


def read_checkpoint_state(checkpoint: str | os.PathLike) -> dict[str, Any]:
    """
    The counters saved with a checkpoint (:func:`checkpoint_state`).

    :param checkpoint: the checkpoint folder
    :return: the state
    :raises CheckpointError: for a ``state.json`` that is missing or not a JSON object
    """
    path = Path(checkpoint) / STATE_FILE
    try:
        state = json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(f"checkpoint {str(checkpoint)!r} has no {STATE_FILE}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CheckpointError(f"checkpoint {str(checkpoint)!r}: {STATE_FILE} is unreadable ({error})") from None
    if not isinstance(state, dict) or not isinstance(state.get("num_timesteps"), int):
        raise CheckpointError(f"checkpoint {str(checkpoint)!r}: {STATE_FILE} holds no step count (num_timesteps)")
    return state


def check_checkpoint(checkpoint: str | os.PathLike) -> dict[str, Any]:
    """
    Check that a checkpoint holds every part a resumed run needs: the model, the replay buffer of an off-policy
    algorithm (``state.json`` records its fill) and the ``VecNormalize`` statistics of a run that normalises
    (recorded since ``state.json`` lists them). Resuming without one of them would go on silently from an empty
    buffer or fresh statistics.

    :param checkpoint: the checkpoint folder
    :return: its state (:func:`read_checkpoint_state`)
    :raises CheckpointError: naming the checkpoint and the missing part
    """
    checkpoint = Path(checkpoint)
    state = read_checkpoint_state(checkpoint)
    parts = [(MODEL_FILE, "the model", True), (REPLAY_BUFFER_FILE, "the replay buffer", "buffer_pos" in state)]
    stats = f"{state.get('env_name', 'env')}/{VECNORMALIZE_FILE}"
    parts.append((stats, "the VecNormalize statistics", bool(state.get("vec_normalize", False))))
    for name, part, needed in parts:
        if needed and not (checkpoint / name).is_file():
            raise CheckpointError(f"checkpoint {str(checkpoint)!r} lacks {part} ({name}), which resuming it needs")
    return state


def load_checkpoint(
    checkpoint: str | os.PathLike, algorithm: type[BaseAlgorithm], env: VecEnv | None = None, **kwargs: Any
) -> BaseAlgorithm:
    """
    Load a checkpoint: the model, its replay buffer and (when ``env`` is given and the checkpoint has them) the
    ``VecNormalize`` statistics, which wrap ``env``.

    :param checkpoint: the checkpoint folder (see :func:`latest_checkpoint`)
    :param algorithm: the algorithm class
    :param env: the environment to continue on (``None``: prediction only)
    :param kwargs: passed to ``algorithm.load``
    :return: the model, with ``num_timesteps`` and the other counters of the checkpoint
    :raises CheckpointError: for a checkpoint missing a part it needs (:func:`check_checkpoint`)
    """
    checkpoint = Path(checkpoint)
    state = check_checkpoint(checkpoint)
    stats = checkpoint / state.get("env_name", "env") / VECNORMALIZE_FILE
    if env is not None and stats.is_file() and not isinstance(env, VecNormalize):
        env = VecNormalize.load(str(stats), env)
    model = algorithm.load(checkpoint / MODEL_FILE, env=env, **kwargs)
    if (checkpoint / REPLAY_BUFFER_FILE).is_file() and _has_replay_buffer(model):
        model.load_replay_buffer(checkpoint / REPLAY_BUFFER_FILE)  # type: ignore[attr-defined]
    return model


class ResumableCheckpoint(BaseCallback):
    """
    Save a resumable checkpoint (:func:`save_checkpoint`) every ``save_freq`` environment steps.

    The checkpoint is taken between two iterations — at the start of a rollout, after the previous ``train()`` —
    so the model, the replay buffer and the counters agree: a resumed run loses the steps since the checkpoint and
    nothing else. With several envs, ``save_freq`` counts the steps of all of them (``num_timesteps``), unlike
    SB3's ``CheckpointCallback``, which counts calls.

    :param save_freq: environment steps between checkpoints
    :param save_path: the folder of checkpoints
    :param env_name: the sub-folder of a checkpoint for ``vecnormalize.pkl``
    :param keep: how many checkpoints to keep
    :param verbose: 1 prints a line per checkpoint
    """

    def __init__(
        self, save_freq: int, save_path: str | os.PathLike, env_name: str = "env", keep: int = 2, verbose: int = 0
    ) -> None:
        super().__init__(verbose=verbose)
        self.save_freq = check_int("save_freq", save_freq, low=1)
        if not isinstance(save_path, (str, os.PathLike)):
            raise TypeError(f"save_path must be a path, got {save_path!r}")
        self.save_path = Path(save_path)
        self.env_name = check_str("env_name", env_name)
        self.keep = check_int("keep", keep, low=1)
        self.last_saved: int | None = None

    def _on_training_start(self) -> None:
        # A resumed run starts from its checkpoint's count: the next checkpoint is save_freq steps after it
        self.last_saved = self.model.num_timesteps

    def _on_rollout_start(self) -> None:
        assert self.last_saved is not None
        if self.model.num_timesteps - self.last_saved >= self.save_freq:
            path = save_checkpoint(self.model, self.save_path, self.env_name, self.keep)
            self.last_saved = self.model.num_timesteps
            if self.verbose >= 1:
                print(f"Saving checkpoint to {path}")

    def _on_step(self) -> bool:
        return True


__all__ = [
    "CheckpointError",
    "ResumableCheckpoint",
    "check_checkpoint",
    "checkpoint_state",
    "latest_checkpoint",
    "load_checkpoint",
    "read_checkpoint_state",
    "save_checkpoint",
]
