"""The layers of the design: every module of the algorithm packages imports without pydrake
and without `systems/`, so that each is usable and testable on its own data."""

import subprocess
import sys

ALGORITHMS = ("baltazar_drake.affordances", "baltazar_drake.imitation",
              "baltazar_drake.perception")
CODE = f"""
import importlib, pkgutil, sys
names = [f"{{p}}.{{m.name}}" for p in {ALGORITHMS!r}
         for m in pkgutil.iter_modules(importlib.import_module(p).__path__)]
for name in names:
    importlib.import_module(name)
print(len(names), sorted(m for m in sys.modules if m.split(".")[0] in ("pydrake", "systems")))
"""


def test_the_algorithm_packages_import_neither_pydrake_nor_systems():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True,
                         check=True).stdout.split(maxsplit=1)
    assert int(out[0]) > 20 and out[1].strip() == "[]", out
