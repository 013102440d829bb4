# Two-command quick start: `make run` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: run test test-vcan reliability lint bench mutation clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# the main job: the default must-fire / must-not-fire matrix over the virtual CAN bus, then the
# belted matrix beside it; the exit status is non-zero when a case of either failed, the reports
# are written either way
run: $(STAMP)
	$(VENV)/bin/acu matrix --over-can --out $(OUT); status=$$?; \
	$(VENV)/bin/acu matrix acu/data/belted_matrix.toml --over-can --out $(OUT)/belted || status=1; \
	echo "open $(OUT)/matrix.html and $(OUT)/belted/matrix.html in a browser (also matrix.md, matrix.json, junit.xml)"; exit $$status

# the whole suite under coverage, then the gate: >= 95 % line AND branch coverage of each module
# of firmware_model/paths, firmware_model/engine.py, firmware_model/frontend.py,
# firmware_model/lateral/engine.py, can_replay/node.py, can_replay/lateral_rx.py
test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q --cov=firmware_model --cov=can_replay --cov-branch --cov-report=
	$(PY) tools/coverage_gate.py --min 95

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
	$(PY) bench/report_render.py

# mutation testing of firmware_model/paths judged by tests/paths ([tool.mutmut] in pyproject.toml);
# not in CI. Lists every surviving mutant (`mutmut show NAME` shows one); the explained ones are
# in tests/paths/MUTANTS.md
mutation: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,mutation]'
	rm -rf mutants
	$(VENV)/bin/mutmut run --max-children 2
	@echo "surviving mutants:"; $(VENV)/bin/mutmut results

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache mutants .coverage
