# The two commands a user needs: `make test` and `make demo`. Each creates .venv on first use.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: test demo install clean wheel-check peers

# CycloneDDS 0.10, the DDS the G1 and Unitree's SDKs speak (11.x does not interoperate with it): the C library from
# Debian's cyclonedds-dev, the Python binding built against it (PyPI has 0.10.2 wheels for Python 3.10 only)
DDS_HOME := $(CURDIR)/build/cyclonedds-home
export CYCLONEDDS_HOME := $(DDS_HOME)
MULTIARCH := $(shell gcc -dumpmachine 2>/dev/null || echo x86_64-linux-gnu)

$(DDS_HOME)/.linked:
	@test -f /usr/include/dds/dds.h -a -x /usr/bin/idlc || { \
	  if [ "$$(id -u)" = 0 ]; then \
	    apt-get install -y -qq --no-install-recommends cyclonedds-dev cyclonedds-tools >/dev/null || \
	    { apt-get update -qq && apt-get install -y -qq --no-install-recommends cyclonedds-dev cyclonedds-tools >/dev/null; }; \
	  else echo "CycloneDDS 0.10 is missing: sudo apt-get install cyclonedds-dev cyclonedds-tools"; exit 1; fi; }
	mkdir -p $(DDS_HOME)
	ln -sfn /usr/include $(DDS_HOME)/include
	ln -sfn /usr/bin $(DDS_HOME)/bin
	ln -sfn /usr/lib/$(MULTIARCH) $(DDS_HOME)/lib
	@touch $@

# the exact versions of constraints.txt within pyproject.toml's ranges: every make reproduces the measured results
$(STAMP): pyproject.toml constraints.txt $(DDS_HOME)/.linked
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[planner,ray,rerun,dev]'
	$(BIN)/python -c "import control.kalman"  # compiles the estimator's filter steps once (numba keeps them cached)
	@touch $(STAMP)

install: $(STAMP)

# two phases: everything but the DDS tests on a worker per core, then the DDS tests alone (they keep real time over
# loopback and time what reaches the wire, so they get the machine to themselves)
test: $(STAMP) peers
	$(BIN)/python -m pytest -q -n auto -m "not serial and not wheel"
	$(BIN)/python -m pytest -q -m serial

# the headline scenario end to end: walk 2-4 m to a table where the planner points, then the
# vision pre-grasp reach; writes runs/demo/seed_0/{video.mp4,nav.png,reach.png,metrics.json}
# and runs/demo/report.md
demo: $(STAMP)
	$(BIN)/g1-stack validate scenarios/walk_then_reach.yaml --seeds 0:1 --out runs/demo --force --video --jobs 1
	$(BIN)/g1-stack report runs/demo

# the built wheel in a fresh venv on each supported Python (3.10, 3.11, 3.12 from pyenv), pregrasp_table seed 0 from it
wheel-check: $(STAMP)
	G1_WHEEL_CHECK_OUT=$(CURDIR)/runs/wheel-check $(BIN)/python -m pytest -q -m wheel tests/test_wheel.py

# Unitree's own Python SDK (PyPI unitree-sdk2 1.0.1 on cyclonedds 0.10.2, Python 3.10) as a test peer of the bridge;
# without a Python 3.10 the peer's tests say so and skip
PEER := build/unitree-peer
PY310 := $(firstword $(wildcard $(HOME)/.pyenv/versions/3.10*/bin/python3.10) $(shell command -v python3.10))
peers: $(PEER)/.installed
$(PEER)/.installed:
	@if [ -n "$(PY310)" ]; then \
	  $(PY310) -m venv $(PEER) && $(PEER)/bin/pip install --quiet cyclonedds==0.10.2 && \
	  $(PEER)/bin/pip install --quiet --no-deps unitree-sdk2==1.0.1 && touch $@; \
	else echo "no Python 3.10: the unitree_sdk2py peer tests will skip"; fi

clean:
	rm -rf runs
