"""Shared pytest fixtures for marine_adaptive_control."""

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope='session')
def repo_root() -> Path:
    """The repository root, which is also the ament_python package's source directory."""
    return REPO_ROOT
