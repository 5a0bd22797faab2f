"""Input files read with a stated size limit, refused before they are read whole.

A mission or map file is small (a 1000-item ``.plan`` is ~0.5 MB, the Philadelphia GeoJSON a
few MB); anything far larger is a mistake or an attack (``assess /dev/zero`` would otherwise
read until the process is killed).  Reading stops one byte past the limit, so devices and
pipes, whose size ``stat`` does not know, are bounded too.
"""

from __future__ import annotations

import stat
from pathlib import Path

__all__ = [
    "MAX_MAP_FILE_BYTES",
    "MAX_MISSION_FILE_BYTES",
    "FileTooLargeError",
    "check_file_size",
    "read_limited",
]

MAX_MISSION_FILE_BYTES = 4 * 2**20
MAX_MAP_FILE_BYTES = 256 * 2**20


class FileTooLargeError(ValueError):
    """An input file is over its size limit."""


def read_limited(path: str | Path, limit_bytes: int) -> bytes:
    """The bytes of ``path``, or :class:`FileTooLargeError` if it holds over ``limit_bytes``."""
    with open(path, "rb") as handle:
        data = handle.read(limit_bytes + 1)
    if len(data) > limit_bytes:
        raise FileTooLargeError(f"{path}: over the size limit of {limit_bytes / 2**20:g} MiB")
    return data


def check_file_size(path: str | Path, limit_bytes: int) -> None:
    """For readers that cannot stop early (NumPy): ``path`` must be a regular file within the
    limit.  Raises :class:`FileTooLargeError`, or ``OSError`` when it cannot be read."""
    info = Path(path).stat()
    if not stat.S_ISREG(info.st_mode):
        raise FileTooLargeError(f"{path}: not a regular file")
    if info.st_size > limit_bytes:
        raise FileTooLargeError(f"{path}: over the size limit of {limit_bytes / 2**20:g} MiB")
