# Two-command quick start: `make run` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: run test test-vcan reliability lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# the main job: the default must-fire / must-not-fire matrix over the virtual CAN bus; the exit
# status is the matrix's (non-zero when a case failed), the report is written either way
run: $(STAMP)
	$(VENV)/bin/acu matrix --over-can --out $(OUT); status=$$?; \
	echo "open $(OUT)/matrix.html in a browser (also matrix.md, matrix.json, junit.xml)"; exit $$status

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q

# the SocketCAN tests against a real vcan0 (a VM where the host kernel has no CAN)
test-vcan: $(STAMP)
	bash .ci/vcan.sh

# the long reliability campaign (10 min soak, 200 kills): writes docs/reliability.md
reliability: $(STAMP)
	$(PY) tools/reliability.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(PY) bench/load_filter.py
	$(PY) bench/firmware_throughput.py
	$(PY) bench/replay_timing.py
	$(PY) bench/matrix_scale.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
