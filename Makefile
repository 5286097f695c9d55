# baltazar-drake: `make demo` runs the main job (baltazar reproduce), `make test` the tests,
# `make real` learns from the real robot's trials; all install first.
PYTHON ?= python3
SHARED ?= ../shared
TRIALS := $(SHARED)/data/baltazar-affdata.tsv
OUT ?= out

.PHONY: install system-deps demo real test bench

system-deps:
	bash scripts/install-system-deps.sh

install: system-deps
	$(PYTHON) -m pip install --quiet -e '.[test,cluster]'

demo: install
	baltazar reproduce --out $(OUT)/report
	@echo "open $(OUT)/report/index.html"

real: install
	mkdir -p $(OUT)
	@if [ -f $(TRIALS) ]; then data=$(TRIALS); else \
	  echo "($(TRIALS) not found: using the bundled synthetic playground trials)"; \
	  baltazar synthetic --out $(OUT)/synthetic-trials.csv --trials 300; \
	  data=$(OUT)/synthetic-trials.csv; fi; \
	baltazar learn $$data --out $(OUT)/model.json --plot $(OUT)/structures.png --export $(OUT)/model.bif && \
	baltazar evaluate loo $$data --target Action && \
	baltazar evaluate loo $$data --target Action --hide Contact

test: install
	$(PYTHON) -m pytest tests

bench: install
	$(PYTHON) benchmarks/bench_structure.py
	$(PYTHON) benchmarks/bench_inference.py
