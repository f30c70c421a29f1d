# The two commands of the README: `make demo` (the main job) and `make test`.
# Both create and reuse .venv from the pinned requirements.txt.

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# numba's cache of the planner kernels (beside _kernels.py) filled after the install and
# whenever the kernels change: the first plan then loads them instead of compiling ~20 s.
KERNELS := $(VENV)/.kernels
PACKAGES := src/wind_ingest src/grey_quant src/interval_planner src/msgs_json src/ros_common src/pipeline_bringup

# Every ROS process this project starts stays on loopback, in a domain of its own.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= 42

.PHONY: demo test quick lint bench bags warm clean peer

$(STAMP): Makefile requirements.txt $(foreach p,$(PACKAGES),$(p)/setup.py)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q --no-deps $(foreach p,$(PACKAGES),-e $(p))
	touch $(STAMP)

$(KERNELS): $(STAMP) $(wildcard src/interval_planner/interval_planner/_*kernels*.py) src/interval_planner/interval_planner/aircraft/fuel.py
	$(PY) -m interval_planner.warm
	touch $(KERNELS)

demo: $(KERNELS)
	mkdir -p out
	$(PY) -m pipeline_bringup.demo --output out/plan.json --report out/report

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

test: lint $(KERNELS)
	$(PY) -m pytest

# The edit loop, about a minute: lint, then the unit tests only (no rclpy context, no child
# process). tests/conftest.py gives every test its kind, unit, ros or system; `make test`
# runs them all, `pytest -m ros` or `-m system` one kind.
quick: lint $(KERNELS)
	$(PY) -m pytest -q -m 'unit and not slow'

# Every benchmark; each prints its figures, targets and same-run baselines.
bench: $(KERNELS)
	$(PY) bench/bench_planner.py
	$(PY) bench/bench_msgs.py
	$(PY) bench/bench_base64.py
	$(PY) bench/bench_ingest.py
	$(PY) bench/bench_bag.py
	$(PY) bench/bench_load.py
	$(PY) bench/bench_accuracy.py
	$(PY) bench/bench_timed.py --quick
	$(PY) bench/bench_earth.py
	$(PY) bench/bench_first_run.py
	$(PY) bench/bench_aircraft.py
# Long ones, run by hand (minutes each): bench/bench_fleet.py, bench/bench_ingest_global.py

# Re-record the golden bags on purpose (the replay regression test compares against them).
bags: $(STAMP)
	$(PY) bags/record_bags.py

# Fill the kernel cache again by hand (make does it after installing and on kernel changes).
warm: $(STAMP)
	$(PY) -m interval_planner.warm
	touch $(KERNELS)

clean:
	rm -rf $(VENV) build install log out

# openap-top, the peer that bench/bench_openap_top.py compares with, in a venv of its own: it
# brings CasADi, scikit-learn, cartopy and pandas, which nothing else here needs.
PEER := .venv-peer
$(PEER)/.installed:
	test -x $(PEER)/bin/python || $(PYTHON) -m venv $(PEER)
	$(PEER)/bin/python -m pip install -q openap-top==1.11.0 openap==2.6.2
	touch $@

peer: $(PEER)/.installed $(KERNELS)
	$(PY) bench/bench_openap_top.py
