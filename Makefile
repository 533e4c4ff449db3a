# Quick start: `make train` and `make test` each create .venv when it is missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
SUMO_BIN = $(shell $(BIN)/python -c "import sumo, os; print(os.path.join(sumo.SUMO_HOME, 'bin'))")
SCENARIO ?= scenarios/merge.sumocfg
TRAIN_ARGS ?=
# test processes (pytest-xdist; pyproject.toml says which tests share one)
TEST_WORKERS ?= 2

.PHONY: venv train test test-fast bench benchmark networks lint clean

$(BIN)/.installed: pyproject.toml constraints-cpu.txt
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints-cpu.txt -e ".[test]"
	touch $@

venv: $(BIN)/.installed

train: venv
	$(BIN)/python -m hero_sumo.train $(SCENARIO) $(TRAIN_ARGS)

test: venv
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

# the edit-test loop: everything but the long end-to-end runs (about eight minutes on 2 cores)
test-fast: venv
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup -m "not slow"

bench: venv
	$(BIN)/python -m hero_sumo.bench $(SCENARIO)

# the benchmark: every missing run of results/benchmark.toml (resumable; BENCHMARK_ARGS="--methods hero maac"
# to train some first), then the results page results/README.md
BENCHMARK_ARGS ?=
benchmark: venv
	$(BIN)/python -m hero_sumo benchmark results/benchmark.toml $(BENCHMARK_ARGS)

# Rebuild the committed networks from their plain-XML sources with the netconvert shipped in eclipse-sumo.
networks: venv
	cd networks && for c in *.netccfg; do $(SUMO_BIN)/netconvert -c $$c || exit 1; done

# ruff, and the layers: no import from a lower layer to a higher one, no import cycle (tests/support/layers.py)
lint: venv
	$(BIN)/ruff check hero_sumo tests benchmarks
	$(BIN)/python -m tests.support.layers

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
