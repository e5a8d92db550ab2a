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

# The suite on every core (pytest-xdist; the tests that share a report section's experiments
# stay on one worker, tests/conftest.py), then the golden, committed-report and acceptance
# tests (marker `golden`) a second time on another CPU kernel: OpenBLAS's Sandybridge kernels
# and numpy's loops without AVX2, which every x86-64 CPU with AVX runs. Both runs are checked
# against the same goldens, so a number that moves with the CPU fails here
# (tests/golden/README.md, "Same numbers on every machine").
# Bytecode is cached even where PYTHONDONTWRITEBYTECODE is set: every worker and every hystctl
# process a test starts would otherwise compile each module it imports from source again
# (measured: collecting the suite takes 8.3 s of CPU without the cache, 4.8 s with it).
WORKERS     := -n auto --dist loadgroup
OTHER_CPU   := OPENBLAS_CORETYPE=Sandybridge NPY_DISABLE_CPU_FEATURES=X86_V3
TEST_ENV    := $(THREADS) PYTHONDONTWRITEBYTECODE=

test: setup
	$(TEST_ENV) $(BIN)/python -m pytest -q $(WORKERS)
	@echo "== again on another CPU kernel ($(OTHER_CPU)): golden and acceptance tests"
	$(TEST_ENV) $(OTHER_CPU) $(BIN)/python -m pytest -q $(WORKERS) -m golden -p no:cacheprovider

# On purpose only: rewrite every golden table (tests/golden/, DEA and piezo) from the current
# code, then check them; review `git diff tests/golden/`, then `make report` and commit both
# (see tests/golden/README.md).
golden: setup
	$(THREADS) $(BIN)/python -m pytest -q $(WORKERS) -p no:cacheprovider --force-regen \
	    tests/unit/report/test_report.py tests/system/test_piezo_paper.py -k golden_tables
	$(THREADS) $(BIN)/python -m pytest -q $(WORKERS) -p no:cacheprovider \
	    tests/unit/report/test_report.py tests/system/test_piezo_paper.py -k golden
	@echo "Golden tables regenerated: review 'git diff tests/golden/', then 'make report'" \
	    "and commit both (tests/system/test_reports_committed.py checks reports/ against a fresh build)."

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
