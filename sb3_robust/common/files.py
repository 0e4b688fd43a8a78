"""Writing files so that a kill mid-write never destroys the previous good copy."""

from __future__ import annotations

import io
import json
import os
import re
import socket
import tempfile
import warnings
import zipfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeGuard


def _host() -> str:
    """This machine's name, made safe for a file name."""
    return re.sub(r"[^A-Za-z0-9_.]", "_", socket.gethostname()) or "host"


def _temporary_prefix(target: Path) -> str:
    return f".{target.name}-{_host()}-{os.getpid()}-"


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a process of another user
        return True
    return True


def remove_stale_temporary_files(path: str | os.PathLike) -> list[Path]:
    """
    Remove the temporary files that :func:`atomic_path` left beside ``path`` in processes of this machine that are
    gone (a save killed before its ``os.replace``): each is as large as the file it was to become. Files of a
    running process (a save in progress) and of other machines (a shared folder) are left alone.

    :param path: the file whose leftovers to remove
    :return: the files removed
    """
    target = Path(path)
    pattern = re.compile(rf"^\.{re.escape(target.name)}-{re.escape(_host())}-(\d+)-[^/]*{re.escape(target.suffix)}$")
    removed: list[Path] = []
    try:
        entries = list(target.parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = pattern.match(entry.name)
        if match is None or int(match.group(1)) == os.getpid() or _process_alive(int(match.group(1))):
            continue
        try:
            entry.unlink()
        except OSError:  # removed by another process meanwhile, or not ours to remove
            continue
        removed.append(entry)
    return removed


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """
    A temporary path in the folder of ``path`` to write to; on success it replaces ``path`` in one step
    (``os.replace``), on an exception it is removed and ``path`` is left as it was.

    Example:
        >>> from pathlib import Path
        >>> import tempfile
        >>> target = Path(tempfile.mkdtemp()) / "table.csv"
        >>> with atomic_path(target) as tmp:
        ...     _ = tmp.write_text("a,b\\n1,2\\n")
        >>> target.read_text()
        'a,b\\n1,2\\n'

    The file gets the permissions a plain ``open(path, "w")`` would give it (``0o666`` less the umask), not
    ``mkstemp``'s owner-only ``0o600``.

    A temporary file that a killed process left beside ``path`` is removed by the next write of ``path``
    (:func:`remove_stale_temporary_files`).

    :param path: the file to write
    :return: a context manager yielding the temporary path, a hidden file ``.<name>-<host>-<pid>-XXXX<suffix>``
        (same folder, same suffix, none for a target without one, so writers that infer the format from the suffix,
        like matplotlib's ``savefig``, keep working)
    """
    target = Path(path)
    remove_stale_temporary_files(target)
    # ".name-HOST-PID-XXXX.suffix": a hidden file whose suffix is the target's (none for a target without one); host
    # and pid tell a later save whether the process that wrote it is gone (killed mid-save)
    handle, name = tempfile.mkstemp(dir=target.parent, prefix=_temporary_prefix(target), suffix=target.suffix)
    os.close(handle)
    tmp = Path(name)
    try:
        yield tmp
        # mkstemp creates the file for its owner only (0600): give it the mode a plain open() would (0666 - umask)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def sb3_file_path(path: str | os.PathLike, suffix: str) -> Path:
    """
    The file that SB3 writes for ``path``: ``path`` itself, or ``path`` + ``.suffix`` where it has no suffix
    (``open_path`` in stable_baselines3/common/save_util.py, SB3 2.x: ``model.save("agent")`` writes
    ``agent.zip``).

    :param path: the path given to ``save``
    :param suffix: the suffix SB3 adds, without the dot (``"zip"``, ``"pkl"``)
    :return: the file
    """
    target = Path(path)
    return target if target.suffix else target.with_name(f"{target.name}.{suffix}")


def atomic_save(save: Callable[[Path], Any], path: str | os.PathLike, suffix: str | None = None) -> Path:
    """
    Run a writer (``model.save``, ``model.save_replay_buffer``, ``VecNormalize.save``) on a temporary file beside
    the target and replace the target with it only once the writer has returned: a kill or an exception
    mid-write leaves the previous file as it was.

    :param save: the writer, called with the temporary path (which ends in the target's suffix)
    :param path: the file to write
    :param suffix: the suffix the writer adds to a path without one (SB3's rule, see :func:`sb3_file_path`);
        ``None`` writes ``path`` as given
    :return: the file written
    """
    target = Path(path) if suffix is None else sb3_file_path(path, suffix)
    if not target.parent.is_dir():
        # SB3's save creates a missing folder (with a warning): so does this
        warnings.warn(f"Path {str(target.parent)!r} does not exist. Will create it.", stacklevel=3)
        target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as tmp:
        save(tmp)
    return target


def _is_path(path: Any) -> TypeGuard[str | os.PathLike]:
    """Whether ``path`` names a file (rather than being an open file object, which SB3 also accepts)."""
    return isinstance(path, (str, os.PathLike)) and not isinstance(path, io.IOBase)


#: the key, in the ``data`` of an SB3 zip, that names the sb3_robust algorithm that saved it
ALGORITHM_KEY = "sb3_robust_algorithm"


class ModelFileError(ValueError):
    """A model file that cannot be loaded by the class asked to: not an SB3 zip, damaged, or another algorithm's.
    Its message is one line naming the file and what is wrong."""


class MissingModelFileError(ModelFileError, FileNotFoundError):
    """A model file that does not exist (a ``FileNotFoundError`` too, as SB3 raises)."""


def algorithm_name(algorithm: type) -> str | None:
    """
    The sb3_robust algorithm a class is, or extends: the first class of its MRO defined in sb3_robust
    (``GamidTD3`` for ``GamidTD3`` and for a user's subclass of it); ``None`` for SB3's and sb3-contrib's classes.

    :param algorithm: an algorithm class
    :return: the name, recorded under :data:`ALGORITHM_KEY` when a model is saved
    """
    for klass in algorithm.__mro__:
        if klass.__module__.split(".")[0] == "sb3_robust" and not klass.__name__.endswith("Mixin"):
            return klass.__name__
    return None


def _resolved(path: str | os.PathLike) -> Path:
    """The file SB3's ``load`` reads for ``path``: ``path + ".zip"`` for a path without a suffix that is missing."""
    file = Path(path)
    if not file.exists() and not file.suffix and file.with_name(f"{file.name}.zip").exists():
        return file.with_name(f"{file.name}.zip")
    return file


def _file_name(path: Any) -> str:
    return str(_resolved(path)) if _is_path(path) else getattr(path, "name", None) or repr(path)


def read_model_data(path: str | os.PathLike | io.BufferedIOBase) -> dict[str, Any]:
    """
    The ``data`` entry of an SB3 model zip as plain JSON (nothing is unpickled), to tell what the file is before
    loading it. A file object is read from its current position, which is restored.

    :param path: the file (``.zip`` is added to a path without a suffix that does not exist, as SB3's ``load`` does)
    :return: the JSON object
    :raises ModelFileError: naming the file, for a missing or empty file, one that is not a zip archive (or is
        truncated), a zip without SB3's ``data`` entry, or one whose ``data`` is not a JSON object
    """
    name = _file_name(path)
    if _is_path(path):
        file = _resolved(path)
        if not file.is_file():
            if not file.exists():
                raise MissingModelFileError(f"model file {name!r} does not exist")
            raise ModelFileError(f"model file {name!r} is not a file")
        if file.stat().st_size == 0:
            raise ModelFileError(f"model file {name!r} is empty")
        source: Any = file
    else:
        source = path
    position = None if _is_path(path) else path.tell()  # type: ignore[union-attr]
    try:
        with zipfile.ZipFile(source) as archive:
            if "data" not in archive.namelist():
                raise ModelFileError(f"{name!r} is truncated or not an SB3 model: no 'data' entry in its zip archive")
            raw = archive.read("data")
    except zipfile.BadZipFile as error:
        raise ModelFileError(f"{name!r} is not an SB3 model file: not a readable zip archive ({error})") from None
    except (OSError, EOFError, zipfile.LargeZipFile) as error:
        raise ModelFileError(f"model file {name!r} cannot be read: {error}") from None
    finally:
        if position is not None:
            path.seek(position)  # type: ignore[union-attr]
    try:
        data = json.loads(raw)
    except (UnicodeDecodeError, ValueError) as error:
        raise ModelFileError(f"{name!r} is damaged: its 'data' entry is not valid JSON ({error})") from None
    if not isinstance(data, dict):
        raise ModelFileError(f"{name!r} is damaged: its 'data' entry is not a JSON object")
    return data


def _policy_text(data: dict[str, Any]) -> str:
    """``TD3Policy (stable_baselines3.td3.policies)`` for a saved ``policy_class``, as far as its JSON tells."""
    policy = data.get("policy_class")
    if not isinstance(policy, dict):
        return "an unknown policy"
    module = policy.get("__module__", "an unknown module")
    match = re.match(r"<function (\w+)\.__init__", str(policy.get("__init__", "")))
    return f"{match.group(1)} ({module})" if match else f"a policy of {module}"


def check_model_file(
    path: str | os.PathLike | io.BufferedIOBase, algorithm: type, custom_objects: dict[str, Any] | None = None
) -> None:
    """
    Check that ``algorithm.load(path)`` loads a model of ``algorithm``, before SB3 reads the file: every
    sb3_robust algorithm records what it is when it saves (:data:`ALGORITHM_KEY`), so a file of another algorithm
    is refused with one line naming both instead of loading into the wrong networks or failing deep in SB3.

    - ``algorithm`` an sb3_robust algorithm: the file must record the same algorithm (a subclass of it loads
      files of the algorithm it extends). A file without the record was saved by plain SB3 (refused) or by
      sb3_robust 0.1 (accepted with a warning when its policy comes from the algorithm's own module, refused
      otherwise); ``custom_objects={"sb3_robust_algorithm": "GamidTD3"}`` says what such a file is.
    - ``algorithm`` a class of SB3 or sb3-contrib: a file that records an sb3_robust algorithm is refused.

    :param path: the model file (or a file object)
    :param algorithm: the class that is to load it
    :param custom_objects: ``load()``'s ``custom_objects``: an :data:`ALGORITHM_KEY` entry replaces the record
    :raises ModelFileError: naming the file and what is wrong (see :func:`read_model_data`)
    """
    data = read_model_data(path)
    name = _file_name(path)
    saved = (custom_objects or {}).get(ALGORITHM_KEY, data.get(ALGORITHM_KEY))
    expected = algorithm_name(algorithm)
    if expected is None:
        if saved is not None:
            raise ModelFileError(
                f"{name!r} is a model of sb3_robust's {saved}, not of {algorithm.__name__}: load it with {saved}.load()"
            )
        return
    if saved is not None:
        if saved != expected:
            raise ModelFileError(f"{name!r} is a model of {saved}, not of {expected}: load it with {saved}.load()")
        return
    policy = _policy_text(data)
    own_modules = {alias.__module__ for alias in getattr(algorithm, "policy_aliases", {}).values()}
    module = data.get("policy_class", {}).get("__module__") if isinstance(data.get("policy_class"), dict) else None
    if module not in own_modules:
        where = "sb3_robust" if str(module).startswith("sb3_robust.") else "SB3 or another library"
        raise ModelFileError(
            f"{name!r} is not a model of {expected}: it records no sb3_robust algorithm and its policy is {policy}, "
            f"saved by {where}"
        )
    warnings.warn(
        f"{name!r} records no sb3_robust algorithm (saved by sb3_robust 0.1): loaded as {expected}, whose policy "
        f"{policy} it has; save it again to record it",
        UserWarning,
        stacklevel=3,
    )


class AtomicSaveMixin:
    """
    Mixin for SB3 algorithms: ``save`` writes to a temporary file beside the target and then ``os.replace`` s it,
    so that a kill during a save never destroys the previous good file (SB3 writes in place). File objects are
    written as SB3 does. The file records the algorithm (:data:`ALGORITHM_KEY`), which ``load()`` checks
    (:func:`check_model_file`). Off-policy algorithms take :class:`AtomicReplayBufferMixin` too.
    """

    def save(
        self,
        path: str | os.PathLike | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """
        Save all the attributes of the object and the model parameters in a zip file (SB3's ``save``), atomically.

        :param path: path to the file where the rl agent should be saved (``.zip`` is added to a path without a
            suffix, as in SB3)
        :param exclude: name of parameters that should be excluded in addition to the default ones
        :param include: name of parameters that might be excluded but should be included anyway
        """
        # what this model is, so that load() refuses the file in another algorithm (check_model_file)
        self.sb3_robust_algorithm = algorithm_name(type(self))
        # a mixin: super() is the SB3 algorithm the class also inherits, which mypy cannot see here
        parent: Any = super()
        if _is_path(path):
            atomic_save(lambda tmp: parent.save(tmp, exclude=exclude, include=include), path, "zip")
        else:
            parent.save(path, exclude=exclude, include=include)


class AtomicReplayBufferMixin:
    """
    Mixin for SB3 off-policy algorithms: ``save_replay_buffer`` writes to a temporary file beside the target and
    then ``os.replace`` s it (see :class:`AtomicSaveMixin`).
    """

    def save_replay_buffer(self, path: str | os.PathLike | io.BufferedIOBase) -> None:
        """
        Save the replay buffer as a pickle file (SB3's ``save_replay_buffer``), atomically.

        :param path: path to the file where the replay buffer should be saved (``.pkl`` is added to a path
            without a suffix, as in SB3)
        """
        # a mixin: super() is the SB3 off-policy algorithm the class also inherits, which mypy cannot see here
        parent: Any = super()
        if _is_path(path):
            atomic_save(parent.save_replay_buffer, path, "pkl")
        else:
            parent.save_replay_buffer(path)


__all__ = [
    "ALGORITHM_KEY",
    "AtomicReplayBufferMixin",
    "AtomicSaveMixin",
    "MissingModelFileError",
    "ModelFileError",
    "algorithm_name",
    "atomic_path",
    "atomic_save",
    "check_model_file",
    "read_model_data",
    "remove_stale_temporary_files",
    "sb3_file_path",
]
