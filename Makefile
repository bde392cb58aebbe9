# The two commands a user needs: `make test` and `make demo`. Each creates .venv on first use.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: test demo install clean wheel-check

# the exact versions of constraints.txt within pyproject.toml's ranges: every make reproduces the measured results
$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[planner,ray,rerun,dev]'
	@touch $(STAMP)

install: $(STAMP)

# two phases: everything but the DDS tests on a worker per core, then the DDS tests alone (they keep real time over
# loopback and time what reaches the wire, so they get the machine to themselves)
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto -m "not serial and not wheel"
	$(BIN)/python -m pytest -q -m serial

# the headline scenario end to end: walk 2-4 m to a table where the planner points, then the
# vision pre-grasp reach; writes runs/demo/seed_0/{video.mp4,nav.png,reach.png,metrics.json}
# and runs/demo/report.md
demo: $(STAMP)
	$(BIN)/g1-stack validate scenarios/walk_then_reach.yaml --seeds 0:1 --out runs/demo --force --video --jobs 1
	$(BIN)/g1-stack report runs/demo

# the built wheel in a fresh venv on each supported Python (3.11, 3.12 from pyenv), pregrasp_table seed 0 from it
wheel-check: $(STAMP)
	G1_WHEEL_CHECK_OUT=$(CURDIR)/runs/wheel-check $(BIN)/python -m pytest -q -m wheel tests/test_wheel.py

clean:
	rm -rf runs
