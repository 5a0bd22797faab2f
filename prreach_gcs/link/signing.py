"""MAVLink 2 signing keys from files (see ``docs/link.md``).

A key file holds the 32-byte secret shared by the ground station and the vehicle, either as
the raw 32 bytes or as 64 hexadecimal digits (surrounding whitespace ignored).  Like an SSH
private key it must be readable by its owner only: a key others can read is not secret, and
the service refuses it rather than sign with it.
"""

from __future__ import annotations

import stat
from pathlib import Path

__all__ = ["KEY_BYTES", "SigningKeyError", "load_signing_key"]

KEY_BYTES = 32
_MAX_FILE_BYTES = 4096  # a key file is 32 or ~65 bytes; refuse anything else unread


class SigningKeyError(ValueError):
    """A signing key file is missing, unreadable, too open or not a 32-byte key."""


def load_signing_key(path: str | Path) -> bytes:
    """The 32-byte key in ``path`` (raw or hex); :class:`SigningKeyError` naming the file."""
    path = Path(path)
    try:
        info = path.stat()
    except OSError as error:
        raise SigningKeyError(f"signing key {path}: {error.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise SigningKeyError(f"signing key {path}: not a regular file")
    if info.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningKeyError(
            f"signing key {path}: permissions {stat.S_IMODE(info.st_mode):04o} let others read "
            f"it; run chmod 600 {path}"
        )
    if info.st_size > _MAX_FILE_BYTES:
        raise SigningKeyError(f"signing key {path}: {info.st_size} bytes is not a key file")
    try:
        raw = path.read_bytes().strip()
    except OSError as error:
        raise SigningKeyError(f"signing key {path}: {error.strerror}") from None
    if len(raw) == KEY_BYTES:
        return raw
    try:
        key = bytes.fromhex(raw.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != KEY_BYTES:
        raise SigningKeyError(
            f"signing key {path}: expected {KEY_BYTES} raw bytes or {2 * KEY_BYTES} hex digits, "
            f"found {len(raw)} bytes" + (" (the file is empty)" if not raw else "")
        )
    return key
