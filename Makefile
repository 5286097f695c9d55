# baltazar-drake: `make demo` runs the main job (baltazar reproduce), `make test` the tests,
# `make real` learns from the real robot's trials, `make docs` writes the API documentation.
# All of them first make the project's virtual environment $(VENV) (newest supported Python
# found, or PYTHON=...) and install into it, never into the system's Python.
# CONSTRAINTS=FILE pins versions (pip -c).
PYTHON ?=
VENV ?= .venv
CONSTRAINTS ?=
SHARED ?= ../shared
TRIALS := $(SHARED)/data/baltazar-affdata.tsv
OUT ?= out
BIN := $(VENV)/bin

.PHONY: venv install system-deps demo real test bench wheel-smoke docs

system-deps:
	bash scripts/install-system-deps.sh

venv:
	PYTHON='$(PYTHON)' bash scripts/venv.sh $(VENV) >/dev/null

install: system-deps venv
	$(BIN)/python -m pip install --quiet -e '.[test,cluster]' $(if $(CONSTRAINTS),-c $(CONSTRAINTS))
	@$(BIN)/python -c 'import sys, pydrake, importlib.metadata as m; \
	  print("installed in $(VENV): Python %d.%d.%d" % sys.version_info[:3], "Drake", m.version("drake"))'

demo: install
	$(BIN)/baltazar reproduce --out $(OUT)/report
	@echo "open $(OUT)/report/index.html"

real: install
	mkdir -p $(OUT)
	@if [ -f $(TRIALS) ]; then data=$(TRIALS); else \
	  echo "($(TRIALS) not found: using the bundled synthetic playground trials)"; \
	  $(BIN)/baltazar synthetic --out $(OUT)/synthetic-trials.csv --trials 300; \
	  data=$(OUT)/synthetic-trials.csv; fi; \
	$(BIN)/baltazar learn $$data --out $(OUT)/model.json --plot $(OUT)/structures.png --export $(OUT)/model.bif && \
	$(BIN)/baltazar evaluate loo $$data --target Action && \
	$(BIN)/baltazar evaluate loo $$data --target Action --hide Contact

test: install
	$(BIN)/python -m pytest tests

# The public API (baltazar_drake.__all__, systems.__all__) as HTML in build/docs.
docs: install
	$(BIN)/python -m pdoc --docformat google --output-directory build/docs baltazar_drake systems
	@echo "open build/docs/index.html"

bench: install
	$(BIN)/python benchmarks/bench_structure.py
	$(BIN)/python benchmarks/bench_inference.py

# The package as a user gets it: the wheel in a fresh venv, run outside the checkout.
wheel-smoke: venv
	PYTHON=$(BIN)/python SHARED=$(abspath $(SHARED)) bash scripts/wheel-smoke.sh
