"""Shared fixtures. Tests that read ../shared/data skip, with the reason, when it is absent."""

from pathlib import Path

import pytest

from baltazar_drake.affordances.reference import REAL_ROOTS, REAL_TRIALS


@pytest.fixture(scope="session")
def real_trials_path() -> Path:
    if not REAL_TRIALS.is_file():
        pytest.skip(f"real Baltazar trials not found at {REAL_TRIALS} (../shared/data beside "
                    "the repository)")
    return REAL_TRIALS


@pytest.fixture(scope="session")
def real_trials(real_trials_path):
    from baltazar_drake.affordances.variables import load_table
    return load_table(real_trials_path, roots=list(REAL_ROOTS))
