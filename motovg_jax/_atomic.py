"""Atomic file writes: through a temporary file in the same folder and ``os.replace``, so
an interrupted write never leaves a truncated file under the final name. Used by the
application's writers (:mod:`motovg_jax.app.io`) and by the compiled-program cache
(:mod:`motovg_jax._programs`)."""

import contextlib
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_write(path, mode="w", perm=None, **open_kw):
    """Open a temporary file beside ``path``; on a clean exit it replaces ``path``, on an
    exception it is removed and ``path`` is left as it was. ``perm``: the new file's mode
    (default: the existing file's, else 0o666 less the umask, as ``open`` would)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        # mkstemp makes the file owner-only: give it the mode a plain open() would (the
        # existing file's, else 0o666 less the umask)
        if perm is None:
            try:
                perm = path.stat().st_mode & 0o7777
            except FileNotFoundError:
                perm = 0o666 & ~_umask()
        os.chmod(tmp, perm)
        with open(tmp, mode, **open_kw) as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path, text: str):
    with atomic_write(path, encoding="utf-8") as fh:
        fh.write(text)
