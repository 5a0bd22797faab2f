"""The reproduction needs the paper's grids from the shared data directory."""

from __future__ import annotations

from pathlib import Path

import pytest

from prreach_gcs.maps.registry import data_root


@pytest.fixture(scope="session")
def data_dir() -> Path:
    root = data_root()
    if not root.is_dir():
        pytest.skip(f"shared data directory {root} is absent (set PRREACH_DATA_DIR)")
    return root
