"""Where the scripts find the shared data: ``$PRREACH_DATA_DIR``, else ``../shared/data`` beside
the project root (the scripts live in the repository, unlike the package, which never looks
outside itself)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from prreach_gcs.maps.registry import DATA_ENV

PROJECT_ROOT = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    override = os.environ.get(DATA_ENV)
    return Path(override) if override else PROJECT_ROOT.parent / "shared" / "data"


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()
