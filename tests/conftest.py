"""Shared fixtures: a small synthetic dataset built once per test session, real robot files."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_ROBOTS = REPO.parent / "shared" / "robots"


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory) -> Path:
    """A 3-subject, 3-minute synthetic dataset (100 Hz MCAP recordings + dataset.json)."""
    from neme.synth import generate_dataset

    root = tmp_path_factory.mktemp("dataset")
    generate_dataset(root, minutes=3, subjects=3, seed=11, progress=False, workers=1)
    return root


@pytest.fixture(scope="session")
def shared_robots() -> Path:
    """The real ergoCub descriptions beside the checkout; skips the test when absent."""
    if not (SHARED_ROBOTS / "ergoCub").is_dir():
        pytest.skip("the real ergoCub descriptions (../shared/robots) are not available")
    return SHARED_ROBOTS
