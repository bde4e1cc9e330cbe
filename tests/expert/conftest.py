"""Shared fixture: one tiny DWA expert dataset generated once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from cenav.expert.generate import PRESETS, generate_dataset


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder of the "tiny" preset's dataset (seed 0); copy it before modifying it."""
    root = tmp_path_factory.mktemp("tiny") / "dataset"
    generate_dataset(PRESETS["tiny"], root, seed=0)
    return root
