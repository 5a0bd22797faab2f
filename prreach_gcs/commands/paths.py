"""Output paths checked before a command does its work, so a typo costs no run.

Each check raises ``ValueError`` with a one-line message naming the flag; commands print it
and exit 2.  Writing is tried, not predicted from permission bits (``root`` passes every
``os.access`` test, and a read-only file system fails them all the same).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

__all__ = ["check_output_dir", "check_output_file"]


def check_output_file(path: str | Path, flag: str) -> Path:
    """``path`` if a file can be written there (its directory exists and takes files)."""
    target = Path(path)
    if target.is_dir():
        raise ValueError(f"{flag} {target}: is a directory, not a file")
    if not target.parent.is_dir():
        raise ValueError(f"{flag} {target}: directory {target.parent} does not exist")
    _try_writing(target.parent, flag, target)
    return target


def check_output_dir(path: str | Path, flag: str) -> Path:
    """``path`` if it is, or can be made, a directory that takes files."""
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise ValueError(f"{flag} {target}: exists and is not a directory")
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(
            f"{flag} {target}: cannot create the directory ({error.strerror})"
        ) from None
    _try_writing(target, flag, target)
    return target


def _try_writing(directory: Path, flag: str, shown: Path) -> None:
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as error:
        raise ValueError(f"{flag} {shown}: cannot write there ({error.strerror})") from None
