# The README's two commands: `make report` and `make test`. Each sets up .venv from nothing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup report test golden bench lint clean clean-cache

setup: $(STAMP)

$(STAMP): pyproject.toml requirements.lock
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.lock
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

report: setup
	$(THREADS) $(BIN)/hystctl report

# One BLAS thread: on a 2-core machine shared with joblib workers, threaded BLAS on small
# matrices is slower, not faster (measured: SVD 200-500 ms instead of < 1 ms under load).
THREADS := OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1

test: setup
	$(THREADS) $(BIN)/python -m pytest -q

# On purpose only: rewrite the golden tables (tests/golden/) from the current code, then check
# them; review `git diff tests/golden/` before committing (see tests/golden/README.md).
golden: setup
	$(BIN)/python -m pytest -q tests/test_report.py -k golden_tables --force-regen -p no:cacheprovider
	$(BIN)/python -m pytest -q tests/test_report.py -k golden -p no:cacheprovider
	@echo "Golden tables regenerated: review 'git diff tests/golden/' before committing."

bench: setup
	$(BIN)/python benchmarks/run_all.py

lint: setup
	$(BIN)/ruff check .

# numba's on-disk cache of a kernel does not notice edits to the kernels it inlines from
# another module (e.g. loop_kernels <- inverse/kernels): clear it after editing kernels.
clean-cache:
	find hystctl -name '*.nbi' -delete -o -name '*.nbc' -delete

clean: clean-cache
	rm -rf $(VENV) build *.egg-info .pytest_cache
