# Two-command quick start: `make run` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: run test test-vcan lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/acu summary --out $(OUT)

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q

# the SocketCAN tests against a real vcan0 (a VM where the host kernel has no CAN)
test-vcan: $(STAMP)
	bash .ci/vcan.sh

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(PY) bench/load_filter.py
	$(PY) bench/firmware_throughput.py
	$(PY) bench/replay_timing.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
