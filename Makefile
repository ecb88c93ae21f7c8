# Two commands work on a fresh machine: `make demo` and `make test`. Both build .venv first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev
# the suite on every core (-n auto; a test file stays on one worker, so module fixtures run once)
PYTEST = $(BIN)/python -m pytest -n auto --dist loadfile
# every worker imports the whole package to collect its doctests: with bytecode caching off
# (PYTHONDONTWRITEBYTECODE set by some shells and CI images) that recompiles it on every run
unexport PYTHONDONTWRITEBYTECODE

.PHONY: demo test test-slow lint notebooks bench clean

# the runtime for `make demo`; the dev toolchain (pytest, ruff, mypy, nbclient...) on top for
# `make test`, `make lint` and `make notebooks`
$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e .
	touch $(STAMP)

$(DEV_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(DEV_STAMP)

demo: $(STAMP)
	$(BIN)/shakerdesign demo --out out/demo --force

# ruff, mypy and the suite without the few slow end-to-end cases (CI runs those too);
# pytest's exit 5 (no tests collected) is not a failure
test: $(DEV_STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy
	$(PYTEST) -m "not slow"; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected"; exit 0; fi; exit $$rc

test-slow: $(DEV_STAMP)
	$(PYTEST) -m slow; rc=$$?; if [ $$rc -eq 5 ]; then echo "no slow tests collected"; exit 0; fi; exit $$rc

lint: $(DEV_STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy

# execute every notebook (figures and checks) as a person would run them, into a copy beside it
# (NAME.run.ipynb, ignored by git): the shipped notebooks and the tree stay as they are
notebooks: $(DEV_STAMP)
	for nb in notebooks/*.ipynb; do case "$$nb" in *.run.ipynb) continue;; esac; \
	  $(BIN)/jupyter execute --output '{notebook_name}.run' "$$nb" || exit 1; done

bench: $(DEV_STAMP)
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/bench_cli.py
	$(BIN)/python benchmarks/bench_refine_run.py
	$(BIN)/python benchmarks/bench_frontier.py
	$(BIN)/python benchmarks/bench_robustness.py
	$(BIN)/python benchmarks/bench_sweep.py
	$(BIN)/python benchmarks/bench_identify.py
	$(BIN)/python benchmarks/bench_iterate.py
	$(BIN)/python benchmarks/bench_device.py
	$(BIN)/python benchmarks/bench_model_checks.py
	$(BIN)/python benchmarks/bench_hybrid.py
	$(BIN)/python benchmarks/bench_devices.py
	$(BIN)/python benchmarks/bench_models.py

clean:
	rm -rf $(VENV) out
