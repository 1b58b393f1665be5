# The two commands of the README: `make demo` and `make test` (the fast tier); `make test-all` runs
# every test (what CI runs). All create .venv on first use.
VENV    ?= .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.fo_control_ros-installed
OUT     ?= demo_output
# DDS never leaves this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
# Small matrices only: BLAS worker threads just compete with the nodes for the cores.
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1

.PHONY: demo fly test test-all bench venv clean sitl-ardupilot

$(STAMP): setup.py setup.cfg package.xml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	$(PY) -m fo_control_ros.paths  # editable installs skip data_files: link share/
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/fo-control demo --output $(OUT)

fly: $(STAMP)
	$(VENV)/bin/fo-control fly --sitl --output $(OUT)/fly

# The fast tier: every test not marked slow (test/conftest.py says which are).
test: $(STAMP)
	$(PY) -m pytest -q -p no:cacheprovider -m 'not slow' $(PYTEST_ARGS)

test-all: $(STAMP)
	$(PY) -m pytest -q -p no:cacheprovider $(PYTEST_ARGS)

# ArduCopter SITL from ARDUPILOT_SRC (see sim/ardupilot_sitl.sh), sending MAVLink to 127.0.0.1:$(SITL_PORT).
# Build options go through the environment, e.g. SITL_OPT=-O1 NICE=19 (see the script's header).
SITL_PORT ?= 14550
sitl-ardupilot:
	@test -n "$(ARDUPILOT_SRC)" || { echo "set ARDUPILOT_SRC=/path/to/ardupilot (tag Copter-4.5.7 tested)"; exit 2; }
	test -x $(ARDUPILOT_SRC)/build/sitl/bin/arducopter || sim/ardupilot_sitl.sh build
	sim/ardupilot_sitl.sh run $(SITL_PORT)

bench: $(STAMP)
	for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info
