"""The package as a wheel carries what a run needs: every model file and task spec."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def tracked(folder: str) -> set[str]:
    out = subprocess.run(["git", "ls-files", folder], cwd=ROOT, capture_output=True,
                         text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout: cannot list the tracked files")
    return set(out.stdout.split())


@pytest.mark.slow
def test_the_wheel_carries_every_model_file_and_spec(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w",
                    str(tmp_path), str(ROOT)], check=True, capture_output=True)
    (wheel,) = tmp_path.glob("baltazar_drake-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    models = {"baltazar_models/" + p.removeprefix("models/") for p in tracked("models")}
    specs = tracked("baltazar_drake/imitation/specs")
    assert models and specs
    assert not models - names, "models/ files missing from the wheel (pyproject package-data)"
    assert not specs - names, "task specs missing from the wheel (pyproject package-data)"
