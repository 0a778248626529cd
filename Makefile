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

test: $(STAMP)
	$(PY) -m pytest

test-fast: $(STAMP)
	$(PY) -m pytest -m "not slow"

demo: $(STAMP)
	$(VENV)/bin/cellplan demo --out $(OUT)

thesis: $(STAMP)
	$(VENV)/bin/cellplan demo --thesis --out $(OUT)

bench: $(STAMP)
	$(VENV)/bin/cellplan bench-world --out $(OUT)/bench_world.json

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
