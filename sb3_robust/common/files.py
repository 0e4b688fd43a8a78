"""Writing files so that a kill mid-write never destroys the previous good copy."""

from __future__ import annotations

import io
import os
import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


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

    :param path: the file to write
    :return: a context manager yielding the temporary path, a hidden file ``.<name>-XXXX<suffix>`` (same folder,
        same suffix, none for a target without one, so writers that infer the
        format from the suffix, like matplotlib's ``savefig``, keep working)
    """
    target = Path(path)
    # ".name-XXXX.suffix": a hidden file whose suffix is the target's (none for a target without one)
    handle, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}-", suffix=target.suffix)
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


def _is_path(path: Any) -> bool:
    """Whether ``path`` names a file (rather than being an open file object, which SB3 also accepts)."""
    return isinstance(path, (str, os.PathLike)) and not isinstance(path, io.IOBase)


class AtomicSaveMixin:
    """
    Mixin for SB3 algorithms: ``save`` writes to a temporary file beside the target and then ``os.replace`` s it,
    so that a kill during a save never destroys the previous good file (SB3 writes in place). File objects are
    written as SB3 does. Off-policy algorithms take :class:`AtomicReplayBufferMixin` too.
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
        parent = super()
        if not _is_path(path):
            parent.save(path, exclude=exclude, include=include)  # type: ignore[misc]
            return
        atomic_save(lambda tmp: parent.save(tmp, exclude=exclude, include=include), path, "zip")  # type: ignore[misc]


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
        parent = super()
        if not _is_path(path):
            parent.save_replay_buffer(path)  # type: ignore[misc]
            return
        atomic_save(parent.save_replay_buffer, path, "pkl")  # type: ignore[misc]


__all__ = ["AtomicReplayBufferMixin", "AtomicSaveMixin", "atomic_path", "atomic_save", "sb3_file_path"]
