"""
Atomic ``save`` and ``save_replay_buffer`` of every sb3_robust algorithm (``sb3_robust.common.files``).

SB3 writes ``model.save()`` and ``save_replay_buffer()`` in place: a kill or an exception during a save destroys the
previous file. Our algorithms write a temporary file beside the target and ``os.replace`` it. The kill tests SIGKILL a
process that saves in a loop, at seeded random moments, and check that the file always loads; the same harness run on
plain SB3 (the negative control) shows that the kills do land mid-write. They are marked ``crash`` (``make
test-crash`` and CI run them, ``make test`` does not); the exceptions raised mid-save are tested by ``make test``.
"""

import copy
import io
import itertools
import multiprocessing
import os
import signal
import stat
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3 import DQN, TD3
from stable_baselines3.common import save_util
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from test_algorithms import ALGO_CASES

from sb3_robust import ActionRobustDDPG, CVaRReinforce, RobustDQN
from sb3_robust.common import files
from sb3_robust.common.files import AtomicReplayBufferMixin, AtomicSaveMixin, atomic_save
from sb3_robust.zoo import ALGOS

#: kills per kill test (each costs a fork, a few milliseconds of saving and a load: ~0.1 s)
N_KILLS = 30
#: the kill delays are drawn uniformly over this many save durations
DELAY_SAVES = 3.0
TINY: dict[str, Any] = dict(policy_kwargs=dict(net_arch=[16]))
#: the first ALGO_CASES row of each algorithm class
CASE_OF = {case.algo: case for case in reversed(ALGO_CASES)}
OFF_POLICY = [name for name, algo in ALGOS.items() if issubclass(algo, OffPolicyAlgorithm)]
ON_POLICY = [name for name in ALGOS if name not in OFF_POLICY]


# ----------------------------------------------------------------------------------------------------------- helpers


def _make(name: str, seed: int = 0) -> BaseAlgorithm:
    """A tiny model of the package algorithm ``name``, from its ALGO_CASES row (with a small replay buffer)."""
    algo = ALGOS[name]
    assert algo in CASE_OF, f"{algo.__name__} has no row in test_algorithms.ALGO_CASES"
    case = CASE_OF[algo]
    kwargs = copy.deepcopy(case.kwargs)  # the shared table is never mutated
    if case.kind == "off_policy":
        kwargs["buffer_size"] = 1_000
    return algo(case.policy, case.env_id, seed=seed, **kwargs)


def _params(model: BaseAlgorithm) -> dict[str, th.Tensor]:
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def _same(a: dict[str, th.Tensor], b: dict[str, th.Tensor]) -> bool:
    return a.keys() == b.keys() and all(th.equal(a[k], b[k]) for k in a)


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _filled_buffer(model: OffPolicyAlgorithm, seed: int, pos: int) -> ReplayBuffer:
    """A copy of the model's replay buffer with random contents and its write position at ``pos``."""
    buffer = copy.deepcopy(model.replay_buffer)
    rng = np.random.default_rng(seed)
    for name in ("observations", "next_observations", "actions", "rewards"):
        array = getattr(buffer, name)
        array[:] = rng.integers(0, 2, array.shape) if array.dtype.kind in "iu" else rng.standard_normal(array.shape)
    buffer.pos = pos
    return buffer


def _which_buffer(loaded: ReplayBuffer, buffers: Sequence[ReplayBuffer]) -> int:
    """The index of the buffer ``loaded`` equals (position and contents)."""
    for index, buffer in enumerate(buffers):
        if loaded.pos == buffer.pos and all(
            np.array_equal(getattr(loaded, name), getattr(buffer, name))
            for name in ("observations", "next_observations", "actions", "rewards", "dones")
        ):
            return index
    raise AssertionError(f"the replay buffer (pos {loaded.pos}) equals neither saved buffer")


# ----------------------------------------------------------------------------------------------- the kill harness


def _save_forever(save: Callable[[Any, Path], None], items: Sequence[Any], path: Path, started: Any) -> None:
    """
    The child: save ``items[0]``, signal ``started`` (a good file of its own exists), then save ``items[1]``,
    ``items[0]``, ``items[1]``, ... to ``path`` as fast as it can, until killed.
    """
    th.set_num_threads(1)
    save(items[0], path)
    started.set()
    for i in itertools.count(1):
        save(items[i % 2], path)


def _kill_during_saves(
    save: Callable[[Any, Path], None],
    check: Callable[[Path], int],
    items: Sequence[Any],
    path: Path,
    n_kills: int = N_KILLS,
    seed: int = 0,
) -> tuple[list[int | str], list[list[str]]]:
    """
    SIGKILL a process that saves ``items`` to ``path`` in a loop (:func:`_save_forever`), ``n_kills`` times, each a
    seeded random delay after its first save, drawn uniformly over ``DELAY_SAVES`` save durations (measured here
    first), and check ``path`` after each kill.

    Every kill starts from a good file at ``path`` (the parent rewrites ``items[0]`` after a kill that destroyed it).

    :return: per kill, what ``check`` returned (the index of the item the file holds) or the error it raised; and per
        kill, the other files left in the folder (removed after each kill)
    """
    ctx = multiprocessing.get_context("fork")  # the parent has torch imported already: fork is fast
    save(items[0], path)
    start = time.perf_counter()
    for i in range(6):
        save(items[i % 2], path)
    duration = (time.perf_counter() - start) / 6
    save(items[0], path)  # the previous good file of the first kill
    delays = np.random.default_rng(seed).uniform(0.0, DELAY_SAVES * duration, n_kills)
    outcomes: list[int | str] = []
    debris: list[list[str]] = []
    for delay in delays:
        started = ctx.Event()
        process = ctx.Process(target=_save_forever, args=(save, items, path, started), daemon=True)
        process.start()
        try:
            assert started.wait(60), "the saving process did not start"
            time.sleep(delay)
        finally:
            os.kill(process.pid, signal.SIGKILL)
            process.join(60)
        assert process.exitcode == -signal.SIGKILL, f"the saver ended by itself (exit code {process.exitcode})"
        try:
            outcomes.append(check(path))
        except Exception as error:  # the file is corrupt: record it (the negative control counts these)
            outcomes.append(f"{type(error).__name__}: {error}")
            save(items[0], path)
        others = sorted(p for p in path.parent.iterdir() if p != path)
        debris.append([p.name for p in others])
        for other in others:
            other.unlink()
    return outcomes, debris


def _assert_only_temp_debris(path: Path, debris: list[list[str]]) -> int:
    """What a kill leaves beside ``path`` is at most one of our temporary files; returns how many kills left one."""
    for names in debris:
        assert len(names) <= 1, names
        for name in names:
            assert name.startswith(f".{path.name}-") and name.endswith(path.suffix), name
    return sum(len(names) for names in debris)


def _model_checker(algo: type[BaseAlgorithm], models: Sequence[BaseAlgorithm]) -> Callable[[Path], int]:
    saved = [_params(model) for model in models]
    assert not _same(saved[0], saved[1]), "the two models must have different weights"

    def check(path: Path) -> int:
        loaded = _params(algo.load(path, device="cpu"))
        for index, params in enumerate(saved):
            if _same(loaded, params):
                return index
        raise AssertionError("the loaded weights equal neither saved model's")

    return check


@pytest.mark.crash
@pytest.mark.parametrize("atomic", [True, False], ids=["sb3_robust", "plain_sb3"])
def test_kill_during_save(atomic: bool, tmp_path) -> None:
    """
    A kill at a random moment of ``model.save`` leaves the previous file (or the new one) loadable, with the weights
    of one of the two saved models; plain SB3's in-place save is destroyed by the same kills (the negative control).
    """
    algo = ActionRobustDDPG if atomic else TD3
    models = [algo("MlpPolicy", "Pendulum-v1", seed=seed, **TINY) for seed in (0, 1)]
    path = tmp_path / "model.zip"
    outcomes, debris = _kill_during_saves(lambda model, p: model.save(p), _model_checker(algo, models), models, path, seed=1)
    corrupt = [outcome for outcome in outcomes if isinstance(outcome, str)]
    if atomic:
        assert not corrupt, f"{len(corrupt)} of {N_KILLS} kills left an unloadable file: {corrupt[:3]}"
        # the kills land mid-save: many leave the temporary file they were writing (and nothing else)
        assert _assert_only_temp_debris(path, debris) >= 1
    else:
        assert len(corrupt) >= 1, f"no kill of plain SB3's save corrupted the file: {outcomes}"
    assert path.exists()


@pytest.mark.crash
@pytest.mark.parametrize("atomic", [True, False], ids=["sb3_robust", "plain_sb3"])
def test_kill_during_save_replay_buffer(atomic: bool, tmp_path) -> None:
    """The same for ``save_replay_buffer``: the file always loads with ``load_replay_buffer``, as one of the buffers."""
    algo = RobustDQN if atomic else DQN
    model = algo("MlpPolicy", "CartPole-v1", buffer_size=20_000, seed=0, **TINY)
    buffers = [_filled_buffer(model, seed=0, pos=123), _filled_buffer(model, seed=1, pos=4567)]
    reader = algo("MlpPolicy", "CartPole-v1", buffer_size=10, **TINY)

    def save(buffer: ReplayBuffer, p: Path) -> None:
        model.replay_buffer = buffer
        model.save_replay_buffer(p)

    def check(p: Path) -> int:
        reader.load_replay_buffer(p)
        return _which_buffer(reader.replay_buffer, buffers)

    path = tmp_path / "buffer.pkl"
    outcomes, debris = _kill_during_saves(save, check, buffers, path, seed=2)
    corrupt = [outcome for outcome in outcomes if isinstance(outcome, str)]
    if atomic:
        assert not corrupt, f"{len(corrupt)} of {N_KILLS} kills left an unloadable buffer: {corrupt[:3]}"
        assert _assert_only_temp_debris(path, debris) >= 1
    else:
        assert len(corrupt) >= 1, f"no kill of plain SB3's save_replay_buffer corrupted the file: {outcomes}"


# ------------------------------------------------------------------------------- exceptions mid-write, in process


def _raise_in_torch_save(exception: BaseException) -> Callable[..., None]:
    def fake_save(obj: Any, f: Any, *args: Any, **kwargs: Any) -> None:
        f.write(b"half a tensor" * 100)
        raise exception

    return fake_save


def _raise_in_data_to_json(*args: Any, **kwargs: Any) -> None:
    raise RuntimeError("interrupted before the first byte (the file is already opened, and truncated by SB3)")


#: where a save is interrupted: before anything is written, half-way through a tensor, by a KeyboardInterrupt
INJECTIONS = ["data_to_json", "torch_save", "keyboard_interrupt"]


def _inject(injection: str, monkeypatch: pytest.MonkeyPatch) -> type[BaseException]:
    """Make SB3's next save fail at ``injection``; returns the exception type it raises."""
    if injection == "data_to_json":
        monkeypatch.setattr(save_util, "data_to_json", _raise_in_data_to_json)
        return RuntimeError
    exception = KeyboardInterrupt() if injection == "keyboard_interrupt" else RuntimeError("interrupted mid-write")
    monkeypatch.setattr(save_util.th, "save", _raise_in_torch_save(exception))
    return type(exception)


@pytest.mark.parametrize("injection", INJECTIONS)
@pytest.mark.parametrize("name", list(ALGOS))
def test_exception_mid_save_keeps_the_previous_file(name: str, injection: str, tmp_path, monkeypatch) -> None:
    model = _make(name)
    path = tmp_path / "model.zip"
    model.save(path)
    previous, saved = path.read_bytes(), _params(model)
    with th.no_grad():  # what the failed save would have written differs from the previous file
        next(model.policy.parameters()).add_(1.0)
    with monkeypatch.context() as patch:
        exception = _inject(injection, patch)
        with pytest.raises(exception):
            model.save(path)
    assert path.read_bytes() == previous
    assert _listing(tmp_path) == ["model.zip"]  # no temporary file left
    assert _same(_params(ALGOS[name].load(path, device="cpu")), saved)


@pytest.mark.parametrize("injection", INJECTIONS)
def test_exception_mid_save_destroys_plain_sb3s_file(injection: str, tmp_path, monkeypatch) -> None:
    """The deterministic negative control: the same failures destroy the file that plain SB3 writes in place."""
    model = TD3("MlpPolicy", "Pendulum-v1", seed=0, buffer_size=1_000, **TINY)
    path = tmp_path / "model.zip"
    model.save(path)
    previous = path.read_bytes()
    with monkeypatch.context() as patch:
        exception = _inject(injection, patch)
        with pytest.raises(exception):
            model.save(path)
    assert path.read_bytes() != previous
    with pytest.raises(Exception):  # noqa: B017 - whatever a truncated or half-written zip raises
        TD3.load(path)


def _raise_in_pickle_dump(obj: Any, file: Any, *args: Any, **kwargs: Any) -> None:
    file.write(b"\x80\x05half a buffer" * 100)
    raise RuntimeError("interrupted mid-write")


@pytest.mark.parametrize("name", OFF_POLICY)
def test_exception_mid_save_replay_buffer_keeps_the_previous_file(name: str, tmp_path, monkeypatch) -> None:
    model = _make(name)
    path = tmp_path / "buffer.pkl"
    model.replay_buffer = _filled_buffer(model, seed=0, pos=7)
    model.save_replay_buffer(path)
    previous = path.read_bytes()
    model.replay_buffer = _filled_buffer(model, seed=1, pos=9)
    with monkeypatch.context() as patch:
        patch.setattr(save_util.pickle, "dump", _raise_in_pickle_dump)
        with pytest.raises(RuntimeError, match="mid-write"):
            model.save_replay_buffer(path)
    assert path.read_bytes() == previous
    assert _listing(tmp_path) == ["buffer.pkl"]
    model.load_replay_buffer(path)
    assert model.replay_buffer.pos == 7


def test_exception_mid_save_replay_buffer_destroys_plain_sb3s_file(tmp_path, monkeypatch) -> None:
    model = TD3("MlpPolicy", "Pendulum-v1", seed=0, buffer_size=1_000, **TINY)
    path = tmp_path / "buffer.pkl"
    model.save_replay_buffer(path)
    previous = path.read_bytes()
    with monkeypatch.context() as patch:
        patch.setattr(save_util.pickle, "dump", _raise_in_pickle_dump)
        with pytest.raises(RuntimeError, match="mid-write"):
            model.save_replay_buffer(path)
    assert path.read_bytes() != previous
    with pytest.raises(Exception):  # noqa: B017 - whatever a half-written pickle raises
        model.load_replay_buffer(path)


# ----------------------------------------------------------------------------------------- paths, modes, objects


@pytest.fixture(scope="module")
def models() -> tuple[BaseAlgorithm, BaseAlgorithm]:
    """An sb3_robust model and a plain SB3 one of the same kind (read-only: the tests only save them)."""
    kwargs = dict(buffer_size=1_000, seed=0, **TINY)
    return ActionRobustDDPG("MlpPolicy", "Pendulum-v1", **kwargs), TD3("MlpPolicy", "Pendulum-v1", **kwargs)


#: file names as given to save (str or Path, with or without a suffix), and the same for save_replay_buffer
SAVE_NAMES = ["a", "b.zip", Path("c"), Path("d.zip"), "e.ckpt", "f.tar.gz"]
BUFFER_NAMES = ["a", "b.pkl", Path("c"), Path("d.pkl"), "e.buffer"]


def test_suffix_rules_are_sb3s(models, tmp_path) -> None:
    """``save`` and ``save_replay_buffer`` write the files that plain SB3 writes for the same names."""
    written = {}
    for model, folder in zip(models, ("ours", "sb3"), strict=True):
        (tmp_path / folder).mkdir()
        for name in SAVE_NAMES:
            model.save(tmp_path / folder / name if isinstance(name, Path) else str(tmp_path / folder / name))
        written[folder] = _listing(tmp_path / folder)
    assert written["ours"] == written["sb3"] == ["a.zip", "b.zip", "c.zip", "d.zip", "e.ckpt", "f.tar.gz"]
    ours = models[0]
    assert _same(_params(ActionRobustDDPG.load(tmp_path / "ours" / "a", device="cpu")), _params(ours))  # finds a.zip


def test_replay_buffer_suffix_rules_are_sb3s(models, tmp_path) -> None:
    written = {}
    for model, folder in zip(models, ("ours", "sb3"), strict=True):
        (tmp_path / folder).mkdir()
        for name in BUFFER_NAMES:
            model.save_replay_buffer(tmp_path / folder / name if isinstance(name, Path) else str(tmp_path / folder / name))
        written[folder] = _listing(tmp_path / folder)
    assert written["ours"] == written["sb3"] == ["a.pkl", "b.pkl", "c.pkl", "d.pkl", "e.buffer"]
    models[0].load_replay_buffer(tmp_path / "ours" / "a")  # finds a.pkl


def test_save_to_a_file_object(models, tmp_path, monkeypatch) -> None:
    """An open file object is written as SB3 writes it, and no file appears anywhere."""
    monkeypatch.chdir(tmp_path)
    model = models[0]
    archive, buffer = io.BytesIO(), io.BytesIO()
    model.save(archive)
    model.save_replay_buffer(buffer)
    assert _listing(tmp_path) == []
    archive.seek(0)
    buffer.seek(0)
    assert _same(_params(ActionRobustDDPG.load(archive, device="cpu")), _params(model))
    reader = ActionRobustDDPG("MlpPolicy", "Pendulum-v1", buffer_size=10, **TINY)
    reader.load_replay_buffer(buffer)
    assert reader.replay_buffer.buffer_size == model.replay_buffer.buffer_size
    with open(tmp_path / "opened.zip", "wb") as file:  # a real file object: written in place, as SB3 does
        model.save(file)
    assert _listing(tmp_path) == ["opened.zip"]
    assert _same(_params(ActionRobustDDPG.load(tmp_path / "opened.zip", device="cpu")), _params(model))


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_file_mode_is_that_of_a_plain_open(umask: int, models, tmp_path) -> None:
    """``0o666 & ~umask``, as SB3's ``open(path, "wb")`` gives, not ``mkstemp``'s ``0o600``."""
    previous = os.umask(umask)
    try:
        modes = {}
        for model, folder in zip(models, ("ours", "sb3"), strict=True):
            (tmp_path / folder).mkdir()
            model.save(tmp_path / folder / "model")
            model.save(tmp_path / folder / "model")  # over an existing file too
            model.save_replay_buffer(tmp_path / folder / "buffer")
            modes[folder] = {p.name: stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / folder).iterdir()}
    finally:
        os.umask(previous)
    expected = 0o666 & ~umask
    assert modes["ours"] == modes["sb3"] == {"model.zip": expected, "buffer.pkl": expected}


def test_sb3_creates_a_missing_folder(models, tmp_path) -> None:
    """The baseline that the next test compares with: plain SB3 creates the folder (with a warning) and saves."""
    with pytest.warns(UserWarning, match="does not exist"):
        models[1].save(tmp_path / "missing" / "model")
    with pytest.warns(UserWarning, match="does not exist"):
        models[1].save_replay_buffer(tmp_path / "missing_too" / "buffer")
    assert (tmp_path / "missing" / "model.zip").is_file() and (tmp_path / "missing_too" / "buffer.pkl").is_file()


@pytest.mark.parametrize("method", ["save", "save_replay_buffer"])
def test_save_into_a_missing_folder_is_no_worse_than_sb3(method: str, models, tmp_path) -> None:
    """As SB3: the folder is created, with SB3's warning, and the file saved."""
    with pytest.warns(UserWarning, match="does not exist"):
        getattr(models[0], method)(tmp_path / "missing" / "file")
    assert len(list((tmp_path / "missing").iterdir())) == 1


def test_atomic_save_writes_the_exact_path_without_a_suffix(tmp_path) -> None:
    given: list[Path] = []

    def writer(path: Path) -> None:
        given.append(path)
        assert path.parent == tmp_path and path.name.startswith(".")
        path.write_bytes(b"contents")

    assert atomic_save(writer, tmp_path / "noext") == tmp_path / "noext"
    assert atomic_save(writer, str(tmp_path / "data.bin"), suffix=None) == tmp_path / "data.bin"
    assert atomic_save(writer, tmp_path / "model", suffix="zip") == tmp_path / "model.zip"
    assert atomic_save(writer, tmp_path / "other.zip", suffix="zip") == tmp_path / "other.zip"
    assert _listing(tmp_path) == ["data.bin", "model.zip", "noext", "other.zip"]
    # the writer sees the target's suffix (a target without one gets mkstemp's random tail, which looks like one)
    names = ("noext", "data.bin", "model.zip", "other.zip")
    assert all(p.name.startswith(f".{name}-") for p, name in zip(given, names, strict=True)), given
    assert Path(given[0]).suffix == "", given[0]  # no made-up suffix for a target without one
    assert [p.suffix for p in given[1:]] == [".bin", ".zip", ".zip"]
    assert (tmp_path / "noext").read_bytes() == b"contents"


# -------------------------------------------------------------------------------------- every algorithm has them


@pytest.mark.parametrize("name", list(ALGOS))
def test_every_algorithm_saves_atomically(name: str) -> None:
    """The mixins come before SB3's classes in the MRO, so their methods are the ones called."""
    mro = ALGOS[name].__mro__
    assert AtomicSaveMixin in mro and mro.index(AtomicSaveMixin) < mro.index(BaseAlgorithm)
    if name in OFF_POLICY:
        assert AtomicReplayBufferMixin in mro and mro.index(AtomicReplayBufferMixin) < mro.index(OffPolicyAlgorithm)
    else:
        assert AtomicReplayBufferMixin not in mro


def test_on_policy_algorithms_have_no_save_replay_buffer() -> None:
    """rl_zoo3 tests ``hasattr(model, "save_replay_buffer")`` to decide whether to save a replay buffer."""
    assert "cvar_reinforce" in ON_POLICY
    for name in ON_POLICY:
        assert not hasattr(ALGOS[name], "save_replay_buffer")
        assert not hasattr(_make(name), "save_replay_buffer")
    assert not hasattr(CVaRReinforce, "save_replay_buffer")


@pytest.mark.parametrize("name", list(ALGOS))
def test_round_trip_through_the_mixin(name: str, tmp_path, monkeypatch) -> None:
    """save (through ``atomic_save``) → load gives the same parameters and the same deterministic actions."""
    calls: list[Path] = []
    real_atomic_save = files.atomic_save

    def spy(save: Callable[[Path], Any], path: Any, suffix: str | None = None) -> Path:
        calls.append(Path(path))
        return real_atomic_save(save, path, suffix)

    monkeypatch.setattr(files, "atomic_save", spy)
    model = _make(name, seed=3)
    model.learn(150)
    observations = np.stack([model.observation_space.sample() for _ in range(5)])
    actions, _ = model.predict(observations, deterministic=True)
    model.save(tmp_path / "model")
    assert calls == [tmp_path / "model"]
    assert _listing(tmp_path) == ["model.zip"]
    loaded = ALGOS[name].load(tmp_path / "model.zip", device="cpu")
    assert _same(_params(loaded), _params(model))
    np.testing.assert_array_equal(loaded.predict(observations, deterministic=True)[0], actions)
    if name in OFF_POLICY:
        model.save_replay_buffer(tmp_path / "buffer")
        assert calls[-1] == tmp_path / "buffer"
        loaded.load_replay_buffer(tmp_path / "buffer.pkl")
        assert _which_buffer(loaded.replay_buffer, [model.replay_buffer]) == 0
