"""The persistent XLA compilation cache (used by the CLI, the notebooks and the tests), and
the check that it is private.

A cache folder holds compiled executables (machine code that every process using it runs)
and traced programs (:mod:`motovg_jax._programs`), so a file another user can plant or
change there runs as their code in your processes. :func:`check_private_folder` refuses
such a folder (docs/performance.md, "The cache is private"): the folder, every folder and
file inside it and every folder above it are checked, and the first that fails is named
in a one-line :class:`CacheFolderError` with what to do.
"""

import os
import stat
from pathlib import Path


class CacheFolderError(ValueError):
    """A cache folder (or a file in it) that another user can write, or that another user
    owns. A ``ValueError``: the CLI reports it in one line and exits with status 2."""


def _refuse(path, why, fix):
    raise CacheFolderError(
        f"cache folder refused: {path} {why}; {fix}, or choose a private folder with "
        "MOTOVG_CACHE_DIR (or MOTOVG_NO_CACHE=1 to run without a cache)")


def make_private_folder(path):
    """Create ``path`` and its missing parents owner-only (0700); an existing folder is left
    as it is (:func:`check_private_folder` decides whether it may be used)."""
    path = Path(path).expanduser().absolute()
    missing = []
    p = path
    while not p.exists():
        missing.append(p)
        p = p.parent
    for p in reversed(missing):
        try:
            p.mkdir(mode=0o700)
        except FileExistsError:  # made meanwhile by a concurrent process
            pass
        else:
            os.chmod(p, 0o700)  # mkdir's mode is masked by the umask: set it exactly
    return path


_CHECKED = set()


def check_private_folder(path):
    """Raise :class:`CacheFolderError` unless nobody but this user (and root) can change
    what the folder ``path`` holds.

    - ``path`` and every folder and file inside it: owned by this user; a folder not
      writable by group or others; a file not writable by group or others unless the
      folders leading to it from ``path`` shut that class out (no execute bit for it);
    - every folder above ``path``: owned by this user or root, and not writable by group
      or others unless it has the sticky bit (as ``/tmp`` has: nobody can then rename or
      replace another user's entries).

    A folder that passed is not walked again in this process."""
    path = Path(path).expanduser().absolute()
    if path in _CHECKED:
        return
    me = os.geteuid()
    for up in path.parents:
        st = up.stat()
        if st.st_uid not in (me, 0):
            _refuse(up, f"(above the cache) is owned by uid {st.st_uid}",
                    "use a folder under one that you own")
        if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
            _refuse(up, "(above the cache) is writable by group or others and not sticky",
                    f"run `chmod go-w {up}`")

    def walk(folder, group_in, other_in):
        st = folder.stat()
        if st.st_uid != me:
            _refuse(folder, f"is owned by uid {st.st_uid}, not by you (uid {me})",
                    "remove it")
        if st.st_mode & 0o022:
            _refuse(folder, f"is writable by group or others (mode {st.st_mode & 0o777:o})",
                    f"run `chmod go-w {folder}`")
        group_in = group_in and bool(st.st_mode & stat.S_IXGRP)
        other_in = other_in and bool(st.st_mode & stat.S_IXOTH)
        with os.scandir(folder) as it:
            for entry in it:
                p = Path(entry.path)
                if entry.is_dir(follow_symlinks=False):
                    walk(p, group_in, other_in)
                    continue
                est = entry.stat(follow_symlinks=False)
                if est.st_uid != me:
                    _refuse(p, f"is owned by uid {est.st_uid}, not by you (uid {me})",
                            "remove it")
                if (est.st_mode & stat.S_IWGRP and group_in) or (
                        est.st_mode & stat.S_IWOTH and other_in):
                    _refuse(p, "is writable by group or others "
                               f"(mode {est.st_mode & 0o777:o})", f"run `chmod go-w {p}`")

    walk(path, True, True)
    _CHECKED.add(path)


def enable_compilation_cache(path=None):
    """Store compiled programs on disk so a repeated run does not compile again.

    Directory: ``path``, else ``$MOTOVG_CACHE_DIR``, else ``~/.cache/motovg_jax/xla``;
    created owner-only (0700), and refused with a one-line :class:`CacheFolderError` when
    another user can write it or anything in it (:func:`check_private_folder`). Programs
    with host callbacks (``throw=True`` solvers, ``eqx.error_if`` under jit) are not stored
    by JAX; the analysis programs avoid them. Returns the directory used, or None when
    ``$MOTOVG_NO_CACHE`` is set (the test suite sets it).
    """
    import jax

    if os.environ.get("MOTOVG_NO_CACHE"):
        return None

    cache = path or os.environ.get("MOTOVG_CACHE_DIR") or str(
        Path.home() / ".cache" / "motovg_jax" / "xla")
    cache = make_private_folder(cache)
    check_private_folder(cache)
    jax.config.update("jax_compilation_cache_dir", str(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return str(cache)
