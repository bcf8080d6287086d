# Two commands set up a fresh machine: `make demo` (the pipeline on the sample logs)
# and `make test` (the whole test suite). Both create or reuse .venv.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
DEMO_OUT ?= demo_out

.PHONY: demo test test-python test-cpp bench install clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	bash scripts/demo.sh $(DEMO_OUT)

test: test-python test-cpp

test-python: $(STAMP)
	$(PY) -m pytest -q

test-cpp: $(STAMP)
	@if [ -f runtime/CMakeLists.txt ]; then \
		PATH="$(abspath $(VENV))/bin:$$PATH" bash scripts/test_cpp.sh; \
	else echo "no C++ runtime yet"; fi

bench: $(STAMP)
	bash scripts/bench.sh

clean:
	rm -rf $(VENV) runtime/build $(DEMO_OUT)
