# gapbench: `make demo` and `make test` each set up .venv from nothing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-all lint bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/gapbench demo

test: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m pytest -q

$(VENV)/.ray-installed: $(STAMP)
	$(PY) -m pip install --quiet -e '.[dev,ray]'
	touch $@

test-all: $(VENV)/.ray-installed
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m pytest -q -m ''

lint: $(STAMP)
	$(VENV)/bin/ruff check sim firmware_cpl calibration bench tests benchmarks
	$(VENV)/bin/mypy

clean:
	rm -rf $(VENV) demo-output build *.egg-info
