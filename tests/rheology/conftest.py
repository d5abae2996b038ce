"""Shared fixtures of the rheology tests: the ../shared/data/rheology inputs."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# ../shared relative to the repository root (AFMCONFOCAL_SHARED overrides, as in tests/conftest.py)
SHARED = Path(os.environ.get("AFMCONFOCAL_SHARED",
                             Path(__file__).resolve().parents[2].parent / "shared"))
RHEOLOGY = SHARED / "data" / "rheology"


def shared_file(name: str) -> Path:
    """Path of a shared rheology file, or skip the test with the reason."""
    path = RHEOLOGY / name
    if not path.is_file():
        pytest.skip(f"shared test data not found: {path} (set AFMCONFOCAL_SHARED)")
    return path


@pytest.fixture(scope="session")
def sylgard_csv() -> Path:
    return shared_file("synthetic_sylgard60.csv")


@pytest.fixture(scope="session")
def pyvisco_master_csv() -> Path:
    return shared_file("pyvisco_freq_user_master.csv")


@pytest.fixture(scope="session")
def sylgard_fit(sylgard_csv):
    from afmconfocal.rheology import fit_prony, read_rheology

    return fit_prony(read_rheology(sylgard_csv))
