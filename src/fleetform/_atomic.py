"""Atomic file writes: the one implementation every writer of fleetform uses.

A file is written to a temporary name in the target's directory, flushed to disk, given the mode a
plain ``open(path, "w")`` would give (0o666 less the umask; mkstemp's own is 0o600) and moved over
the target with :func:`os.replace`. After an error, Ctrl-C or a crash the target is either absent
or still the previous file; the temporary file is removed on errors. A write error (a full disk:
ENOSPC) is re-raised as an OSError naming the target.

A process killed outright (SIGKILL, power loss) cannot remove its temporary file: temporaries are
named ``.NAME.XXXXXXXX.tmp`` and :func:`remove_stale_temporaries` removes them; the command line
does so when it takes an output folder's lock (:func:`locked_folder`), which only one process can
hold at a time, so no temporary it removes belongs to a live writer.

netCDF files (HDF5 via h5netcdf) are serialised in memory first and then written like any bytes
(:func:`write_netcdf`): a full disk is an OSError of an ordinary write, never a failure inside the
HDF5 library half-way through its own file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path


def file_mode() -> int:
    """0o666 less the current umask."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same directory, ``suffix`` kept for writers that
    look at it); when the block ends without error it replaces ``path``. Creates the directory."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


#: bytes per write call of :func:`write_bytes`
CHUNK = 1 << 20


@contextlib.contextmanager
def _naming(path: Path) -> Iterator[None]:
    """Re-raise an OSError without a file name (ENOSPC from write) as one that names ``path``."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None and exc.errno is not None:
            raise OSError(exc.errno, os.strerror(exc.errno), str(path)) from None
        raise


def _write_chunk(fh, view: memoryview) -> None:
    fh.write(view)


def write_text(path, text: str, newline: str | None = "\n") -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    path = Path(path)
    with _naming(path), atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline=newline) as fh:
        fh.write(text)
    return path


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically, in chunks of CHUNK bytes; returns the path."""
    path = Path(path)
    view = memoryview(data).cast("B")
    with _naming(path), atomic_path(path) as tmp, open(tmp, "wb") as fh:
        for k in range(0, len(view), CHUNK):
            _write_chunk(fh, view[k : k + CHUNK])
    return path


def write_netcdf(path, ds, **kwargs) -> Path:
    """Write the xarray Dataset ``ds`` as netCDF4 (h5netcdf engine, ``kwargs`` as for
    ``Dataset.to_netcdf``, e.g. encoding) to ``path`` atomically: serialised in memory first, then
    :func:`write_bytes`. Returns the path."""
    data = ds.to_netcdf(None, engine="h5netcdf", **kwargs)
    return write_bytes(path, data)


#: the names :func:`atomic_path` gives its temporaries (mkstemp: 8 characters of [a-z0-9_])
TEMPORARY = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")


def remove_stale_temporaries(directory) -> list[Path]:
    """Remove the temporaries of :func:`atomic_path` left in ``directory`` by a killed writer;
    returns them. Call it only while holding the folder's lock (:func:`locked_folder`)."""
    removed = []
    with contextlib.suppress(FileNotFoundError):
        for entry in os.scandir(directory):
            if TEMPORARY.match(entry.name) and entry.is_file(follow_symlinks=False):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


@contextlib.contextmanager
def locked_folder(directory) -> Iterator[Path]:
    """Create ``directory`` if needed and hold an exclusive lock on it (``flock`` on the folder
    itself: nothing is left behind) for the block; a second holder gets
    :class:`~fleetform.errors.OutputLockedError` at once. The lock goes with the process, so a
    killed run never leaves a stale lock."""
    import fcntl

    from .errors import OutputLockedError

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            raise OutputLockedError(
                f"{directory}: another fleetform run is writing into this folder; wait for it or choose "
                "another --out"
            ) from None
        yield directory
    finally:
        os.close(fd)
