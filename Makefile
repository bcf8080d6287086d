# Two commands set up a fresh machine: `make demo` (the pipeline on the sample logs)
# and `make test` (the whole test suite). Both create or reuse .venv.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
DEMO_OUT ?= demo_out

.PHONY: demo test test-python test-python310 test-cpp lint bench install clean franka-sim

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,robot]'
	touch $(STAMP)

install: $(STAMP)

# The loopback test robot (tests/test_robot_loopback.py): franka-sim in its own venv (it pins numpy 1.26.4, mujoco<3.3).
SIM_VENV ?= .venv-franka-sim
SIM_STAMP := $(SIM_VENV)/.installed-stamp
$(SIM_STAMP):
	test -x $(SIM_VENV)/bin/python || $(PYTHON) -m venv $(SIM_VENV)
	$(SIM_VENV)/bin/python -m pip install --quiet 'franka-sim==1.1.7' && touch $(SIM_STAMP) || \
		echo "franka-sim could not be installed: tests/test_robot_loopback.py will fail with the reason"

franka-sim: $(SIM_STAMP)

demo: $(STAMP)
	bash scripts/demo.sh $(DEMO_OUT)

test: test-python test-python310 test-cpp lint

# Static checks, configured in pyproject.toml: ruff on the whole tree, mypy strict on the modules listed there
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

# Python 3.10 (ROS 2 Humble's Python): a representative subset of the tests in its own venv, re-made when
# pyproject.toml changes (identify on the sample logs, plan, a small table build and lookup, the CLI conventions;
# about 1 min plus the venv's first install). Skipped with a message when no 3.10 interpreter is found.
VENV310 ?= .venv310
STAMP310 := $(VENV310)/.installed-stamp
PY310_TESTS ?= tests/test_identify_samples.py tests/test_plan_cli.py tests/test_tables_cli.py tests/test_cli_conventions.py
$(STAMP310): pyproject.toml
	@if py=$$(bash scripts/python310.sh); then \
		rm -rf $(VENV310) && $$py -m venv $(VENV310) && \
		$(VENV310)/bin/python -m pip install --quiet --upgrade pip && \
		$(VENV310)/bin/python -m pip install --quiet -e '.[test]' && touch $(STAMP310); \
	else echo "no Python 3.10 interpreter found (python3.10, pyenv): the 3.10 tests are skipped"; fi

test-python310: $(STAMP310)
	@if [ -f $(STAMP310) ]; then $(VENV310)/bin/python -m pytest -q -p no:cacheprovider $(PY310_TESTS); \
	else echo "skipped: the Python 3.10 tests (no 3.10 venv)"; fi

test-python: $(STAMP) $(SIM_STAMP)
	$(PY) -m pytest -q

test-cpp: $(STAMP)
	@if [ -f runtime/CMakeLists.txt ]; then \
		PATH="$(abspath $(VENV))/bin:$$PATH" bash scripts/test_cpp.sh; \
	else echo "no C++ runtime yet"; fi

bench: $(STAMP)
	bash scripts/bench.sh

clean:
	rm -rf $(VENV) $(VENV310) runtime/build runtime/build-asan $(DEMO_OUT)
