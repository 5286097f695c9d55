#!/usr/bin/env bash
# The package as a user installs it: builds the wheel, installs it (not editable) into a
# fresh virtual environment, and from a directory outside the checkout runs one
# exploration trial in the simulation and learns a model from the real robot's trials.
# PYTHON: the interpreter for the fresh venv; SHARED: the folder holding data/.
set -euo pipefail
cd "$(dirname "$0")/.."
python="${PYTHON:-python3}"
shared="${SHARED:-$(pwd)/../shared}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

"$python" -m pip wheel --quiet --no-deps -w "$work/dist" .
wheel="$(ls "$work"/dist/baltazar_drake-*.whl)"
echo "built $(basename "$wheel")"
"$python" -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet "$wheel"

mkdir "$work/run"
cd "$work/run"
export PATH="$work/venv/bin:$PATH"
python -c 'import baltazar_models, systems; print("models from", baltazar_models.__file__)'
baltazar explore --trials 1 --seed 0 --workers 1 --out raw.csv --json
test "$(python -c 'import csv; print(sum(1 for r in csv.DictReader(open("raw.csv")) if r["status"] == "ok"))')" = 1
baltazar learn "$shared/data/baltazar-affdata.tsv" --roots Action,Color,Shape,Size \
  --out model.json --json > learn.json
python -c 'import json; d = json.load(open("learn.json")); assert d["structure"], d; print("learned", len(d["structure"]), "edges")'
echo "wheel smoke test passed"
