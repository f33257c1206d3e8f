# Two entry points on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: demo test test-slow lint bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[dev,rl,distributed]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/shakenv demo --out $(OUT)

test: $(STAMP)
	$(PY) -m pytest -q -n auto

test-slow: $(STAMP)
	$(PY) -m pytest -q -n auto -m slow

lint: $(STAMP)
	$(VENV)/bin/ruff check shakenv analysis agents tooling shakenv_cli tests examples

bench: $(STAMP)
	$(VENV)/bin/shakenv bench sim

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
