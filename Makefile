# flexgust_ros developer entry points.  `make test` works from a fresh clone:
# it creates .venv (Python 3.12), installs the ROS 2 Jazzy PyPI wheels and this package.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: venv test test-fast demo bench validation clean distclean

venv: $(STAMP)

# Reinstalls whenever setup.py changes.
$(STAMP): setup.py
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' || { \
	  echo "error: '$(PYTHON)' is $$($(PYTHON) --version 2>&1); flexgust_ros needs Python 3.12" \
	       "(the ROS 2 Jazzy wheels are built for it). Install 3.12 or run: make PYTHON=python3.12" >&2; \
	  exit 1; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install 'ros-jazzy-rclpy[fastrtps]' ros-jazzy-common-interfaces
	$(PY) -m pip install -e '.[test]'
	touch $@

# Two pytest-xdist workers: the node tests (one work unit, tests/conftest.py) beside the numerics
# (docs/development.md#parallel-tests).  TEST_WORKERS=0 runs in one process.
TEST_WORKERS ?= 2
XDIST := -n $(TEST_WORKERS) --dist loadgroup

test: $(STAMP)
	$(PY) -m pytest tests $(XDIST)

# Skips the statistical/long tests and the ones that start real rclpy nodes.
test-fast: $(STAMP)
	$(PY) -m pytest tests -m "not slow and not ros" $(XDIST)

demo: $(STAMP)
	$(VENV)/bin/flexgust demo --quiet-children

bench: $(STAMP)
	$(PY) bench/run_all.py

validation: $(STAMP)
	$(PY) tools/make_validation.py

clean:
	rm -rf build install log .eggs *.egg-info .pytest_cache
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)
