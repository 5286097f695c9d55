"""Shared fixtures. Tests that read ../shared/data skip, with the reason, when it is absent;
under CI (CI set in the environment) they fail instead, so that a missing data set cannot
turn the suite green by skipping."""

import importlib.util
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


@pytest.fixture(scope="session")
def stored_run() -> Path:
    """The stored default run's results (tests/data/reproduce-results.json)."""
    return Path(__file__).parent / "data" / "reproduce-results.json"


@pytest.fixture(scope="session")
def script():
    """Loads scripts/NAME.py as a module, for its `main(argv)`."""
    def load(name: str):
        path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(name.replace("-", "_"), path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    return load
