"""Shared fixtures: where the third-party meshes are."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def shared_meshes() -> Path | None:
    """The folder of third-party meshes (../shared/meshes), or None if absent."""
    env = os.environ.get("TGRASP_SHARED_MESHES")
    path = Path(env) if env else ROOT.parent / "shared" / "meshes"
    return path if path.is_dir() else None


@pytest.fixture(scope="session")
def meshes_dir() -> Path:
    path = shared_meshes()
    if path is None:
        pytest.skip("../shared/meshes is absent: third-party mesh tests skipped")
    return path
