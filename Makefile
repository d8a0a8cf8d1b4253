# Set-up is two commands on a fresh machine: `make demo` and `make test`.
# Both create .venv if it is missing, install torch==2.13.0 first when no torch is
# installed (the CPU build on these machines; a plain `torch` would pull a CUDA build of
# several GB), then this package with its dev and ray extras.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.reach-installed
export MUJOCO_GL ?= egl

.PHONY: install demo test lint bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	@$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install "torch==2.13.0"
	$(PY) -m pip install -e ".[dev,ray]"
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/reach demo --out demo

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check reach tests scripts
	$(VENV)/bin/ruff format --check reach tests scripts

bench: $(STAMP)
	$(VENV)/bin/reach bench env

clean:
	rm -rf $(VENV) demo .pytest_cache .ruff_cache
