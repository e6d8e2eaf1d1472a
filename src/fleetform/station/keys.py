"""Signing keys of the station's links: one 32-byte secret per link, in owner-only files.

A fleet has one link per vehicle (station ↔ vehicle ``N``, file ``vehicle-N.key``, MAVLink
signing link id ``N``) and one for the localization source (locate → station, ``locate.key``,
link id :data:`LOCATE_LINK_ID`). ``fleetform keys DIR`` writes them. The station and each vehicle
read only the keys of their own links; the localization source (``fleetform locate``) reads
``locate.key`` and also every ``vehicle-N.key``, to check the truth link from the vehicles
(simulation only), so it holds keys that could sign station → vehicle commands: a known
deviation, not yet fixed (docs/station.md, "Known deviations"). A key file holds the secret as
64 hexadecimal digits and one newline, mode 0600 in a directory of mode 0700. A missing key
file, one that others may read or write (any group/other permission bit, as OpenSSH refuses
private keys), or one that is not 32 bytes of hex is refused with one
:class:`~fleetform.errors.ParameterError` line. Keys never enter scenario or result files:
results record the key file names only.
"""

from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path

from ..errors import ParameterError

__all__ = [
    "KEY_BYTES",
    "LOCATE_LINK_ID",
    "key_path",
    "make_keys",
    "read_key",
]

KEY_BYTES = 32
LOCATE_LINK_ID = 250


def key_path(directory, link: str) -> Path:
    """The key file of one link: ``link`` is ``"vehicle-N"`` or ``"locate"``."""
    return Path(directory) / f"{link}.key"


def _write_owner_only(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically, the file being 0600 from its creation on (the shared
    atomic writer gives the umask's mode, too open for a secret)."""
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "w", encoding="ascii") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o600)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def make_keys(directory, vehicle_ids, *, force: bool = False) -> list[Path]:
    """Write a fresh key for each vehicle link and the localization link into ``directory``
    (created with mode 0700; an existing one must already be owner-only, it is never chmodded).
    Existing key files are kept unless ``force`` (replacing a key silently would cut a fleet that
    still uses it): every target is checked before any is written. Returns the paths written."""
    directory = Path(directory)
    links = [f"vehicle-{int(i)}" for i in vehicle_ids] + ["locate"]
    if directory.exists():
        # an existing directory is never chmodded (``fleetform keys /tmp`` would break /tmp)
        if not directory.is_dir():
            raise ParameterError(f"keys: {directory} exists and is not a directory")
        mode = stat.S_IMODE(directory.stat().st_mode)
        if mode & 0o077:
            raise ParameterError(
                f"keys: directory {directory} has mode {mode:04o}, open to others; "
                f"give a new directory or run `chmod 700 {directory}`"
            )
        if not force:  # every target checked before any is written
            there = [key_path(directory, x) for x in links if key_path(directory, x).exists()]
            if there:
                more = f" and {len(there) - 1} more key files" if len(there) > 1 else ""
                raise ParameterError(
                    f"keys: {there[0]} exists{more} (pass --force to replace; nothing written)"
                )
    else:
        directory.mkdir(parents=True, mode=0o700)
        os.chmod(directory, 0o700)  # mkdir's mode is masked by the umask
    written = []
    for link in links:
        path = key_path(directory, link)
        _write_owner_only(path, secrets.token_hex(KEY_BYTES) + "\n")
        written.append(path)
    return written


def read_key(directory, link: str) -> bytes:
    """The 32-byte secret of one link, refusing a missing, malformed or non-private file."""
    path = key_path(directory, link)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise ParameterError(
            f"keys: key file {path} is missing (make it with `fleetform keys {Path(directory)}`)"
        ) from None
    if not stat.S_ISREG(st.st_mode):
        raise ParameterError(f"keys: key file {path} is not a regular file")
    mode = stat.S_IMODE(st.st_mode)
    if mode & 0o077:
        raise ParameterError(
            f"keys: key file {path} has mode {mode:04o}, readable or writable by others; "
            f"run `chmod 600 {path}`"
        )
    text = path.read_text(encoding="ascii", errors="replace").strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise ParameterError(f"keys: key file {path} does not hold {2 * KEY_BYTES} hex digits")
    return key
