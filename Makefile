# gapbench: `make demo` and `make test` each set up .venv from nothing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-load test-all lint fuzz bench clean browser pictures

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/gapbench demo

# Headless Chromium renders the HTML reports in the tests (Debian's package; skipped where absent).
browser:
	-@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  (command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ] && \
	   apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) || \
	  echo "no chromium: the report rendering checks will be skipped"

# Two lanes: the real-time tests, and beside them the tests marked `cpu` at the lowest priority
# (tests/lanes.py; `$(PY) -m pytest` runs the same tests one after another).
test: $(STAMP) browser
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m tests.lanes -- -q

# The default suite with two CPU-bound processes beside it (a busy 2-core host).
test-load: $(STAMP) browser
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m tests.load -n 2 -- $(PY) -m pytest -q

# 10,000 mutated inputs per kind at every reader and the board: crashes and hangs (docs/reliability.md).
fuzz: $(STAMP)
	$(PY) benchmarks/fuzz.py --cases 10000

$(VENV)/.ray-installed: $(STAMP)
	$(PY) -m pip install --quiet -e '.[dev,ray]'
	touch $@

test-all: $(VENV)/.ray-installed browser
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m pytest -q -m ''

# The pictures of docs/lab-setup.md, made by the lab-setup tools on the virtual bench.
pictures: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) docs/make_pictures.py

lint: $(STAMP)
	$(VENV)/bin/ruff check sim firmware_cpl calibration bench tests benchmarks docs
	$(VENV)/bin/mypy

clean:
	rm -rf $(VENV) demo-output build *.egg-info
