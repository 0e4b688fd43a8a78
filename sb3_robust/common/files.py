"""Writing files so that a kill mid-write never destroys the previous good copy."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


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
    :return: a context manager yielding the temporary path (same folder, same suffix, so writers that infer the
        format from the suffix, like matplotlib's ``savefig``, keep working)
    """
    target = Path(path)
    handle, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=target.suffix)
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


__all__ = ["atomic_path"]
