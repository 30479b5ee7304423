"""Shared fixtures: the ../shared data folder (tests skip cleanly where it is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_root() -> Path | None:
    """../shared beside the checkout, or $EFABRIC_SHARED."""
    env = os.environ.get("EFABRIC_SHARED")
    root = Path(env) if env else REPO.parent / "shared"
    return root if root.is_dir() else None


@pytest.fixture
def shared() -> Path:
    root = shared_root()
    if root is None:
        pytest.skip("../shared is not present")
    return root


@pytest.fixture
def real_data(shared: Path) -> Path:
    path = shared / "data" / "real"
    if not path.is_dir():
        pytest.skip("../shared/data/real is not present")
    return path
