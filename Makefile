# The README's two set-up commands: `make demo` (install, run the main job) and
# `make test` (install everything, run the tests). PYTHON may point at a venv's python.
PYTHON ?= python3
PIP := $(PYTHON) -m pip
DEMO_OUT ?= lfd-demo

.PHONY: demo test install install-dev lint bench

install:
	$(PIP) install -q -e .

install-dev:
	./scripts/install-system-packages.sh
	$(PIP) install -q -e ".[ml,dev]"

demo: install
	$(PYTHON) -m lfd demo --out $(DEMO_OUT)

test: install-dev
	$(PYTHON) -m ruff check .
	$(PYTHON) -m ruff format --check .
	$(PYTHON) -m pytest -q

lint:
	$(PYTHON) -m ruff check . && $(PYTHON) -m ruff format --check .

bench: install
	$(PYTHON) -m lfd bench interlace
