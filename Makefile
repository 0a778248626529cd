# cellplan: every target bootstraps .venv itself (Python 3.11, exact pins from constraints.txt).
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= out

.PHONY: test test-fast demo thesis bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"

$(STAMP): $(PY) pyproject.toml constraints.txt
	$(PY) -m pip install --quiet -c constraints.txt -e ".[test]"
	touch $(STAMP)

# The suite in two worker processes (pytest-xdist), each test file on one worker, the longest first
# (tests/conftest.py); TEST_WORKERS=0 runs it in this process.
TEST_WORKERS ?= 2

test: $(STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup

test-fast: $(STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup -m "not slow"

demo: $(STAMP)
	$(VENV)/bin/cellplan demo --out $(OUT)

thesis: $(STAMP)
	$(VENV)/bin/cellplan demo --thesis --out $(OUT)

bench: $(STAMP)
	$(VENV)/bin/cellplan bench-world --out $(OUT)/bench_world.json

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
