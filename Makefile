# The README's two set-up commands: `make demo` (install, run the main job) and
# `make test` (install everything, run the tests).
#
# Where it installs: into the active virtual environment when make runs inside one (or
# into the one PYTHON names: make PYTHON=/path/venv/bin/python); otherwise into .venv,
# made on first use. So a system Python that refuses pip (PEP 668, "externally managed":
# Debian 12, Ubuntu 23.04+) works, and nothing is installed outside the checkout. .venv
# sees the system's site-packages (--system-site-packages): what is installed there
# already (torch, say) is used, not downloaded again.
SYSTEM_PYTHON ?= python3
VENV ?= .venv
IN_VENV := $(shell $(SYSTEM_PYTHON) -c 'import sys; print(int(sys.prefix != sys.base_prefix))' 2>/dev/null)
ifeq ($(IN_VENV),1)
PYTHON ?= $(SYSTEM_PYTHON)
else
PYTHON ?= $(VENV)/bin/python
endif
# The venv is made only when PYTHON is the .venv's (not an active or named environment).
VENV_PYTHON := $(if $(filter $(VENV)/bin/python,$(PYTHON)),$(VENV)/bin/python)
PIP := $(PYTHON) -m pip
DEMO_OUT ?= lfd-demo

.PHONY: demo test install install-dev lint bench venv

venv: $(VENV_PYTHON)

$(VENV)/bin/python:
	@$(SYSTEM_PYTHON) -m venv --system-site-packages $(VENV) || { \
	    rm -rf $(VENV); \
	    echo "make: cannot create $(VENV) with $(SYSTEM_PYTHON) (on Debian/Ubuntu: sudo apt-get install python3-venv)" >&2; \
	    exit 1; }
	@echo "make: installing into $(VENV) (activate it with: . $(VENV)/bin/activate)"

install: $(VENV_PYTHON)
	$(PIP) install -q -e .

install-dev: $(VENV_PYTHON)
	./scripts/install-system-packages.sh
	$(PIP) install -q -e ".[ml,dev,audio,batch-test]"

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
