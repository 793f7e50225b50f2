# Two entry points for a fresh machine with Python 3.11: `make demo` and `make test`.
# Each creates .venv (pinned requirements) when it is missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv demo test bench clean

venv: $(STAMP)

$(STAMP): requirements.txt setup.py package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

demo: venv
	$(PY) -m rotor_bearing_sim.demo

test: venv
	$(PY) -m pytest -q test

bench: venv
	$(PY) benchmarks/bench_model.py

clean:
	rm -rf $(VENV) runs
