"""Shared fixtures. Tests that read ../shared/data skip, with the reason, when it is absent;
under CI (CI set in the environment) they fail instead, so that a missing data set cannot
turn the suite green by skipping."""

import os
from pathlib import Path

import pytest

from baltazar_drake.affordances.reference import REAL_ROOTS, REAL_TRIALS


@pytest.fixture(scope="session")
def real_trials_path() -> Path:
    if not REAL_TRIALS.is_file():
        reason = (f"real Baltazar trials not found at {REAL_TRIALS} (../shared/data beside "
                  "the repository)")
        if os.environ.get("CI"):
            pytest.fail(reason + "; CI needs them")
        pytest.skip(reason)
    return REAL_TRIALS


@pytest.fixture(scope="session")
def real_trials(real_trials_path):
    from baltazar_drake.affordances.variables import load_table
    return load_table(real_trials_path, roots=list(REAL_ROOTS))
