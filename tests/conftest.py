"""Shared test fixtures: the read-only reference data in ``../shared``."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("AFMCONFOCAL_SHARED", REPO.parent / "shared"))
JPK_DIR = SHARED / "data" / "jpk"


@pytest.fixture(scope="session")
def jpk_dir() -> Path:
    """``../shared/data/jpk`` (the test is skipped when it is absent)."""
    if not (JPK_DIR / "ground_truth.json").is_file():
        pytest.skip(f"real JPK files not available: {JPK_DIR} is absent (set AFMCONFOCAL_SHARED)")
    return JPK_DIR


@pytest.fixture(scope="session")
def jpk_truth(jpk_dir: Path) -> dict:
    """``ground_truth.json`` of the real JPK files."""
    return json.loads((jpk_dir / "ground_truth.json").read_text())
